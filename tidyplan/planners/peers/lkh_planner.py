"""``lkh``: the job order from LKH-3 (through the ``elkai`` package) on the job-level matrix (optional).

The same model ``ordering`` searches, reduced to one number per pair of jobs: the static port
model's set-to-set distances (``tidyplan.search.bounds.job_matrix``; octile distances when the
port model does not fit the budget). A job sequence is then an asymmetric TSP (ATSP) tour:

* node 0 is the robot's start, node j + 1 is job j;
* arc 0 -> j + 1 costs the drive from the start to object j's nearest port; arc i + 1 -> j + 1
  the drive from where job i ends (object i's ports for a toss, its receptacle's ports for a
  place) to object j's ports; arc j + 1 -> 0 is free, so the closed tour is an open path;
* the carry leg of a place job (object to receptacle) is the same in every order, so it is left
  out of the arcs (it does not change which tour is shortest).

Costs are integers (hundredths of a cell). LKH-3 returns a tour; rotated to start at node 0 it is
the job order, which is then evaluated exactly on the real floor (``OrderEvaluator``: objects
block, approach cells chosen jointly, a self-blocking order repaired) and backtracked into
primitive actions that the simulator replays like any other plan.

Budget: elkai cannot be interrupted, so the planner sizes its calls from measurements. It first
makes one LKH run (a full one when a guess from n says it fits a third of the time left, else one
with ``MAX_TRIALS = first_trials``); its measured time prices a run, and one more call gets
``RUNS = time left / time of a run`` (later runs share the first's preprocessing, so this is
conservative). With an iterations budget, ``iterations`` is the number of runs. Install: ``pip install elkai``
(``tidyplan[lkh]``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Optional

import numpy as np

from tidyplan.errors import TidyplanError
import tidyplan.search.budgeted as budgeted
from tidyplan.search.bounds import job_matrix
from tidyplan.model.mdp import CleanupMDP
from tidyplan.planners.base import Budget, Plan, Planner, register_planner

SCALE = 100  # hundredths of a cell: LKH wants integer arc costs
BIG = 10**7  # an arc no order may use (unreachable on the static floor)


def _import_elkai():
    try:
        from elkai import _elkai
    except ImportError:
        raise TidyplanError("the lkh planner needs elkai (LKH-3): pip install elkai (or tidyplan[lkh])") from None
    return _elkai


def atsp_matrix(sm) -> np.ndarray:
    """int64[n + 1, n + 1]: the ATSP arc costs of a job sequence (node 0 the start; see the module)."""
    start, d, _ = job_matrix(sm)
    n = len(start)
    M = np.zeros((n + 1, n + 1), dtype=np.int64)
    M[0, 1:] = np.where(np.isfinite(start), np.round(start * SCALE), BIG)
    M[1:, 1:] = np.where(np.isfinite(d), np.round(np.where(np.isfinite(d), d, 0) * SCALE), BIG)
    np.fill_diagonal(M, 0)
    M[1:, 0] = 0
    return M


def tour_order(tour) -> list[int]:
    """The job order of an ATSP tour over nodes 0..n (rotated to start at node 0)."""
    tour = [int(t) for t in tour]
    k = tour.index(0)
    return [t - 1 for t in tour[k + 1:] + tour[:k]]


def solve_atsp(M: np.ndarray, runs: int, max_trials: Optional[int] = None, seed: int = 1) -> list[int]:
    """LKH-3's tour (0-based node indices) of the ATSP with arc costs ``M``."""
    lib = _import_elkai()
    n = len(M)
    params = f"RUNS = {int(runs)}\nSEED = {int(seed)}\nPROBLEM_FILE = :stdin:\n"
    if max_trials is not None:
        params += f"MAX_TRIALS = {int(max_trials)}\n"
    problem = (f"TYPE : ATSP\nDIMENSION : {n}\nEDGE_WEIGHT_TYPE : EXPLICIT\nEDGE_WEIGHT_FORMAT : FULL_MATRIX\n"
               "EDGE_WEIGHT_SECTION\n" + "\n".join(" ".join(map(str, row)) for row in M.tolist()) + "\nEOF\n")
    return [i - 1 for i in lib.solve_problem(params, problem)]


def path_cost(M: np.ndarray, order) -> int:
    """ATSP cost of a job order (from node 0, open at the end)."""
    nodes = [0] + [j + 1 for j in order]
    return int(sum(M[a, b] for a, b in zip(nodes, nodes[1:])))


@register_planner("lkh")
@dataclass
class LkhPlanner(Planner):
    """LKH-3 (elkai) on the job-level ATSP of the static port model; the order is evaluated exactly.

    Parameters:
        k_near: as for ``ordering`` (the static port model's exact neighbourhood).
        first_trials: LKH trials of the first, timing run (0: a full run first).
        max_runs: most LKH runs of the sized call.
        seed: LKH's random seed.
        max_memory: as for ``ordering`` (bytes of per-cell arrays and the static port model).
    """

    k_near: int = 12
    first_trials: int = 10
    max_runs: int = 100
    seed: int = 1
    max_memory: float = 2e9

    default_budget: ClassVar[Budget] = Budget(seconds=2.0)
    spends_budget: ClassVar[bool] = True
    iteration_means: ClassVar[str] = "one LKH-3 run (RUNS) on the job-level ATSP"

    def plan(self, mdp: CleanupMDP, budget: Optional[Budget] = None) -> Plan:
        budget = self.resolve_budget(budget)
        _import_elkai()  # fail early and clearly without elkai
        meter = budget.start()
        runs = [0]

        def solve(sm, base, reserve, stats):
            order, runs[0] = self._lkh(sm, base, meter, reserve, stats)
            return order

        actions, stats = budgeted.peer_plan("lkh", mdp, meter, self.k_near, self.max_memory, solve)
        stats["runs"] = runs[0]
        return Plan(actions, planner=self.name, optimal=False, stats=stats)

    def _lkh(self, sm, base: list[int], meter, reserve: float, stats: dict) -> tuple[list[int], int]:
        """(LKH's best order, runs made) within the budget; ``base`` if no run fits."""
        n = len(base)
        M = atsp_matrix(sm)
        best, best_c = base, path_cost(M, base)
        timed = meter.deadline is not None
        it_budget = meter.budget.iterations
        runs = 0
        # 1. one run, full if a guess from n says it fits a third of the time left (about
        #    1.5e-5 n^2 s on the dev machine; with few trials about a quarter of that): it prices a
        #    run on this instance
        full = 1.5e-5 * (n + 1) ** 2
        left = meter.remaining() - reserve
        trials = None if (not timed or 3 * full < left or not 0 < self.first_trials < n) else self.first_trials
        if timed and left < 2 * (full if trials is None else full / 4):
            meter.cut("LKH-3 (no run fits the budget): the model's nearest-neighbour order")
            return best, runs
        t = meter.clock()
        tour = solve_atsp(M, 1, trials, self.seed)
        t_first = max(meter.clock() - t, 1e-6)
        runs, meter.iterations = 1, 1
        o = tour_order(tour)
        if path_cost(M, o) < best_c:
            best, best_c = o, path_cost(M, o)
        # 2. one call with RUNS sized to what is left: each further run costs at most a full first
        #    run (they share its preprocessing); a few-trials run prices a full one at 4x (measured
        #    at n = 150: 0.10 s against 0.35 s)
        per_run = t_first * (1.0 if trials is None else 4.0)
        if it_budget is not None:
            k = min(self.max_runs, it_budget - 1)
        elif timed:
            k = min(self.max_runs, int(0.8 * (meter.remaining() - reserve) / per_run))  # 20% for noise
        else:
            k = min(self.max_runs, 10)
        if k >= 1:
            tour = solve_atsp(M, k, None, self.seed + 1)
            runs += k
            meter.tick(k)
            o = tour_order(tour)
            c = path_cost(M, o)
            if c < best_c:
                best, best_c = o, c
        elif timed:
            meter.cut("LKH-3 full runs (only the timing run fit the budget)")
        stats.update(lkh_first_s=t_first, lkh_runs=runs, atsp_cost=best_c / SCALE)
        return best, runs
