"""``lkh``: the job order from LKH-3 (through the ``elkai`` package), optional.

Default (``model="ports"``): the port-level generalized TSP of ``tidyplan.search.gtsp`` (the
approach-cell model ``ordering`` searches, ports part of the decision), turned into an ATSP by the
Noon-Bean transformation (``noon_bean``) and read back (``gtsp_order``); a timing run of
``first_trials`` trials, then one run with as many trials as the budget allows. When not even the
timing run fits, the job-level model below is used (named in the cuts).

``model="jobs"``: the same model ``ordering`` searches, reduced to one number per pair of jobs: the static port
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

Budget: elkai cannot be interrupted, so the planner sizes its calls from measurements, on both
models alike. It first makes a timing run of ``first_trials`` trials (skipped, with a cut, when a
guess from the node count says not even that fits); its measured time prices a trial, and further
calls each get the trials that fit half the time left (as ``RUNS`` of a full run's trials, or one
shorter run), each call re-pricing a trial from its own time, until too little is left. Every call
starts from the best order so far (``INITIAL_TOUR_FILE``; the first from the frame's start order,
the one ``ordering`` starts from), and orders are compared on the port model's cost
(``surrogate.tour_cost``), not on the ATSP's relaxation of it. Every call also gets LKH's own ``TIME_LIMIT`` as a backstop (LKH counts CPU
seconds, so it bounds the search but not the wall clock; the sizing does that). The ascent
(``SUBGRADIENT``) is off unless ``subgradient`` (seconds of preprocessing on large instances:
15 s of a 10 s budget on a 300-job ATSP before issue 20). With an iterations budget,
``iterations`` is the number of runs. Install: ``pip install elkai`` (``tidyplan[lkh]``).
"""

from __future__ import annotations

import os
import re
import tempfile
from dataclasses import dataclass
from typing import ClassVar, Optional

import numba as nb
import numpy as np

from tidyplan.errors import TidyplanError
import tidyplan.search.budgeted as budgeted
from tidyplan.search import gtsp
from tidyplan.search.bounds import job_matrix
from tidyplan.search.surrogate import tour_cost
from tidyplan.model.mdp import CleanupMDP
from tidyplan.planners.base import Budget, Plan, register_planner
import tidyplan.model.limits as L
import tidyplan.planners.params as P
from tidyplan.planners.peers.common import MODELS, PeerPlanner, port_nodes, searched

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
    return _solve(atsp_problem(M), runs, max_trials, seed)


def path_cost(M: np.ndarray, order) -> int:
    """ATSP cost of a job order (from node 0, open at the end)."""
    nodes = [0] + [j + 1 for j in order]
    return int(sum(M[a, b] for a, b in zip(nodes, nodes[1:])))


#: LKH's ATSP-to-TSP transformation adds INT_MAX / 2 / PRECISION (about 1e7): every arc must stay
#: below it, so the Noon-Bean constants (3 M, M > the model cost of a known path) are kept at 3e6.
NB_MAX = 3_000_000
#: Seconds of one LKH trial on the Noon-Bean ATSP, per node^2, and of a call's fixed part (reading,
#: candidate sets) in trials (measured at 472 nodes with ``SUBGRADIENT = NO``: 7 ms a trial, 0.1 s
#: fixed); the first run's measured time replaces the guess.
TRIAL_S_PER_NODE2 = 3.6e-8
FIXED_TRIALS = 14
#: Share of the time left one sized LKH call is priced to take (calls repeat while time is left).
CALL_SHARE = 0.5
#: Share of the time left that LKH's own ``TIME_LIMIT`` allows a call (it counts CPU seconds from
#: after reading the problem, so it bounds the search, not the wall clock: the sizing does that).
TIME_LIMIT_SHARE = 0.9


def lkh_time_limit(meter, reserve: float, runs: int = 1) -> str:
    """LKH's ``TIME_LIMIT`` parameter line for a call of ``runs`` runs under ``meter`` (nothing
    without a deadline): LKH counts CPU seconds, so the wall seconds left are scaled by the CPU
    share this process has had (``BudgetMeter.cpu_share``; at load 2+ on 2 cores a CPU second took
    1.5-3 wall seconds), and the limit holds for each run, so the call's share is split among them
    (a call of 4 runs sized on a cheap timing run took 18.4 s of a 10 s budget at 500x500/500)."""
    if meter.deadline is None:
        return ""
    secs = TIME_LIMIT_SHARE * meter.cpu_share() * (meter.remaining() - reserve) / max(1, int(runs))
    return f"TIME_LIMIT = {max(0.01, secs):.3f}\n"


def noon_bean(g, sm, ub_cells: float) -> tuple[np.ndarray, float]:
    """(ATSP arc costs int64[N + 1, N + 1], cells -> units scale) of the port-level GTSP
    (``tidyplan.search.gtsp``) by the Noon-Bean transformation, node 0 the start (a cluster alone).

    Each cluster's nodes form a zero-cost cycle; an arc u -> w between clusters costs
    c(succ(u), w) + M, succ(u) u's successor on its cluster's cycle: a tour entering a cluster at v
    runs its cycle and leaves from v's predecessor at v's price. With M > ``ub_cells`` (the cost of a
    known path) every optimal tour visits each cluster in one run, and its cost is (clusters + 1) M
    + the GTSP path's cost. Arcs no plan uses cost 3 M."""
    start, C = gtsp.dense(g, sm)
    N = g.n_nodes
    scale = min(float(SCALE), NB_MAX / 3.0 / max(ub_cells, 1.0))
    M = int(scale * ub_cells) + 1
    F = 3 * M
    succ = np.empty(N, dtype=np.int64)
    for mem in g.members:
        succ[mem] = np.roll(mem, -1)
    cs = np.where(np.isfinite(C), np.round(np.where(np.isfinite(C), C, 0) * scale), -1).astype(np.int64)
    A = np.full((N + 1, N + 1), F, dtype=np.int64)
    inner = np.where(cs[succ] >= 0, cs[succ] + M, F)
    inner[g.cluster[:, None] == g.cluster[None, :]] = F
    inner[np.arange(N), succ] = 0
    A[1:, 1:] = inner
    A[0, 1:] = np.where(np.isfinite(start), np.round(np.where(np.isfinite(start), start, 0) * scale) + M, F)
    A[1:, 0] = M  # the path may end anywhere
    np.fill_diagonal(A, 0)
    return A, scale


def gtsp_path(g, tour) -> list[int]:
    """The GTSP path of a Noon-Bean tour (0-based ATSP nodes, node 0 the start): the first node of
    each run of a cluster, after the start."""
    tour = [int(t) for t in tour]
    k = tour.index(0)
    out: list[int] = []
    for t in tour[k + 1:] + tour[:k]:
        v = t - 1
        if not out or g.cluster[v] != g.cluster[out[-1]]:
            out.append(v)
    return out


def gtsp_order(g, sm, tour) -> tuple[list[int], list[int], bool]:
    """(job order, GTSP path, whether LKH's tour was a proper GTSP tour) of a Noon-Bean tour; a
    tour that splits a cluster still gives an order (jobs by their first visit, ports re-chosen)."""
    path = gtsp_path(g, tour)
    try:
        order, _, _ = gtsp.read_path(g, path)
        return order, path, True
    except ValueError:
        seen, order = set(), []
        for v in path:
            j = int(g.job[v])
            if g.kind[v] == 0 and j not in seen:
                seen.add(j)
                order.append(j)
        return order, gtsp.best_ports(g, sm, order)[1], False


def job_tour(order) -> list[int]:
    """The ATSP tour (0-based nodes, ``atsp_matrix``'s numbering) of a job order."""
    return [0] + [int(j) + 1 for j in order]


def noon_bean_tour(g, path) -> list[int]:
    """The Noon-Bean ATSP tour (0-based nodes, ``noon_bean``'s numbering) of a GTSP path: each
    cluster entered at its path node and run round its cycle (``gtsp_path`` reads it back)."""
    tour = [0]
    for v in path:
        mem = [int(u) for u in g.members[int(g.cluster[int(v)])]]
        k = mem.index(int(v))
        tour += [u + 1 for u in mem[k:] + mem[:k]]
    return tour


def _tour_params(path: str, tour, dimension: int) -> str:
    """The initial-tour parameter lines of one LKH call, the tour file written at ``path``.

    elkai's LKH keeps ``INITIAL_TOUR_FILE`` and ``INITIAL_TOUR_FRACTION`` from one call to the next
    (its parameter reader does not reset them: a call after one with a tour file, since deleted,
    failed with "Cannot open tour file"), so every call sets both: ``tour`` (0-based nodes) as the
    initial tour, or without one a placeholder (the identity) whose edges are not used (fraction 0:
    LKH builds its own first tour, as without a file; at 500 jobs 50 trials ended 0.2% apart)."""
    nodes = [int(t) for t in tour] if tour is not None else list(range(dimension))
    with open(path, "w") as f:
        f.write("TOUR_SECTION\n" + "\n".join(str(t + 1) for t in nodes) + "\n-1\nEOF\n")
    return f"INITIAL_TOUR_FILE = {path}\nINITIAL_TOUR_FRACTION = {1 if tour is not None else 0}\n"


def _solve(problem: str, runs: int, trials: Optional[int], seed: int, extra: str = "", tour=None) -> list[int]:
    """LKH-3's tour (0-based nodes) of the TSPLIB ``problem``, starting from ``tour`` (0-based
    nodes) where given: with the ascent off, LKH's own first tours on the job-level ATSP of 500
    jobs were worse than nearest neighbour (50 trials: 118.0k model cells against the start
    order's 109.7k; from the start order, 108.1k)."""
    lib = _import_elkai()
    dimension = int(re.search(r"DIMENSION : (\d+)", problem[:200])[1])
    with tempfile.TemporaryDirectory(prefix="tidyplan-lkh-") as tmp:
        params = (f"RUNS = {int(runs)}\nSEED = {int(seed)}\nPROBLEM_FILE = :stdin:\n" + extra
                  + _tour_params(os.path.join(tmp, "initial.tour"), tour, dimension))
        if trials is not None:
            params += f"MAX_TRIALS = {int(trials)}\n"
        return [i - 1 for i in lib.solve_problem(params, problem)]


def atsp_problem(M: np.ndarray) -> str:
    """The TSPLIB text of an ATSP with arc costs ``M`` (non-negative integers)."""
    n = len(M)
    buf = np.empty(M.size * 21 + 16, dtype=np.uint8)
    k = _format(np.ascontiguousarray(M, dtype=np.int64), buf)
    return (f"TYPE : ATSP\nDIMENSION : {n}\nEDGE_WEIGHT_TYPE : EXPLICIT\nEDGE_WEIGHT_FORMAT : FULL_MATRIX\n"
            "EDGE_WEIGHT_SECTION\n" + buf[:k].tobytes().decode("ascii") + "EOF\n")


@nb.njit(cache=True)
def _format(M, out):
    """Write the rows of ``M`` as decimal text into ``out`` (a Python join of 3 million numbers
    takes about a second); returns the bytes written."""
    k = 0
    n, m = M.shape
    tmp = np.empty(24, dtype=np.uint8)
    for i in range(n):
        for j in range(m):
            x = M[i, j]
            t = 0
            while True:
                tmp[t] = 48 + x % 10
                x //= 10
                t += 1
                if x == 0:
                    break
            for s in range(t - 1, -1, -1):
                out[k] = tmp[s]
                k += 1
            out[k] = 32 if j < m - 1 else 10
            k += 1
    return k


@register_planner("lkh")
@dataclass
class LkhPlanner(PeerPlanner):
    """LKH-3 (elkai) on the port-level GTSP of the static port model (Noon-Bean ATSP), or on the
    job-level ATSP (``model="jobs"``); the order is evaluated exactly.

    Parameters:
        model: "ports" (default: the approach-cell model ``ordering`` searches) or "jobs" (one
            set-to-set number per pair of jobs: smaller, a relaxation of the plan's cost).
        k_near: as for ``ordering`` (the static port model's exact neighbourhood).
        first_trials: LKH trials of the first, timing run (0: a full run first).
        max_runs: most LKH runs of the sized calls (either model).
        max_trials: most LKH trials a sized run (0: LKH's default, the dimension).
        seed: LKH's random seed.
        subgradient: LKH's subgradient ascent for the candidate sets, on either model (better
            candidates, seconds of preprocessing on large floors).
        from_start: every LKH call starts from the best order so far (``INITIAL_TOUR_FILE``),
            the first from the start order ``ordering`` starts from; off: LKH's own first tours.
        max_memory: as for ``ordering`` (bytes of per-cell arrays and the static port model).
    """

    model: str = P.choice("ports", *MODELS)
    k_near: int = P.integer(12, 0, L.MAX_OBJECTS)
    first_trials: int = P.integer(10, 0)
    max_runs: int = P.integer(100, 1)
    max_trials: int = P.integer(0, 0)
    seed: int = P.seed(1)
    subgradient: bool = P.flag(False)
    from_start: bool = P.flag(True)
    max_memory: float = P.number(2e9, 0, open_lo=True)

    default_budget: ClassVar[Budget] = Budget(seconds=2.0)
    iteration_means: ClassVar[str] = "one LKH-3 run (RUNS) on the port-level GTSP (or the job-level ATSP)"

    def plan(self, mdp: CleanupMDP, budget: Optional[Budget] = None) -> Plan:
        meter = self._start(budget, _import_elkai)
        runs = [0]

        def solve(sm, base, reserve, stats):
            if self._ports_fit(sm, mdp.world, meter, "LKH-3 on the job-level ATSP"):
                got = self._lkh_ports(sm, base, meter, reserve, stats)
                if got is not None:
                    stats["solver_model"] = "ports"
                    order, runs[0] = got
                    return searched(stats, sm, order)
            stats["solver_model"] = "jobs"
            order, runs[0] = self._lkh(sm, base, meter, reserve, stats)
            return searched(stats, sm, order)

        actions, stats = budgeted.peer_plan("lkh", mdp, meter, self.k_near, self.max_memory, solve)
        stats["runs"] = runs[0]
        return Plan(actions, planner=self.name, optimal=False, stats=stats)

    def _lkh_ports(self, sm, base: list[int], meter, reserve: float, stats: dict) -> Optional[tuple[list[int], int]]:
        """(LKH's best order on the port-level GTSP, runs) within the budget; None (and a cut) when
        not even a timing run of ``first_trials`` trials fits (then the job-level ATSP is tried)."""
        timed = meter.deadline is not None
        it_budget = meter.budget.iterations
        n_nodes = port_nodes(sm)
        trial_s = TRIAL_S_PER_NODE2 * (n_nodes + 1) ** 2
        first = self.first_trials if self.first_trials > 0 else n_nodes + 1
        if timed and meter.remaining() - reserve < 2.0 * (first + FIXED_TRIALS) * trial_s:
            meter.cut("LKH-3 on the port-level GTSP (no timing run fits the budget): the job-level ATSP")
            return None
        t = meter.clock()
        g = gtsp.build(sm)
        base_arr = np.asarray(base, dtype=np.int64)
        ub = float(tour_cost(base_arr, *sm.arrays))
        A, scale = noon_bean(g, sm, ub)
        problem = atsp_problem(A)
        stats["lkh_setup_s"] = meter.clock() - t
        # the ascent costs seconds at this size; without it the candidate sets are weaker
        extra = "" if self.subgradient else "SUBGRADIENT = NO\n"
        best, best_c, proper = base, ub, True
        best_path = gtsp.best_ports(g, sm, base)[1]

        def start():
            return noon_bean_tour(g, best_path) if self.from_start else None

        t = meter.clock()
        order, path, ok = gtsp_order(g, sm, _solve(problem, 1, first, self.seed, extra + lkh_time_limit(meter, reserve),
                                                   tour=start()))
        t_first = max(meter.clock() - t, 1e-6)
        runs, meter.iterations = 1, 1
        c = float(tour_cost(np.asarray(order, dtype=np.int64), *sm.arrays))
        if c < best_c:
            best, best_c, proper, best_path = order, c, ok, path
        per_trial = t_first / (first + FIXED_TRIALS)

        def call(k, trials, seed):
            nonlocal best, best_c, proper, best_path
            order, path, ok = gtsp_order(g, sm, _solve(problem, k, trials, seed, extra + lkh_time_limit(meter, reserve, k),
                                                       tour=start()))
            c = float(tour_cost(np.asarray(order, dtype=np.int64), *sm.arrays))
            if c < best_c:
                best, best_c, proper, best_path = order, c, ok, path

        if timed and it_budget is None:
            more, trials = self._timed_calls(call, per_trial, n_nodes + 1, first, meter, reserve, self.max_trials)
            runs += more
            if not more:
                meter.cut("LKH-3 sized run on the port-level GTSP (only the timing run fit the budget)")
        else:
            k, trials = (it_budget - 1 if it_budget is not None else 1), (self.max_trials or None)
            if k >= 1:
                call(k, trials, self.seed + 1)
                runs += k
                meter.tick(k)
        stats.update(lkh_first_s=t_first, lkh_runs=runs, lkh_trials=trials,
                     gtsp_nodes=n_nodes, gtsp_cost=best_c, gtsp_tour_proper=proper)
        return best, runs

    def _lkh(self, sm, base: list[int], meter, reserve: float, stats: dict) -> tuple[list[int], int]:
        """(LKH's best order, runs made) within the budget; ``base`` if no run fits.

        A timing run of ``first_trials`` trials prices a trial on this instance (as on the port
        level), then ``_timed_calls`` spends what is left. Orders are compared on the model's own
        cost (``tour_cost``: ports chosen jointly), not the ATSP's relaxation of it."""
        n = len(base)
        M = atsp_matrix(sm)
        A = sm.arrays

        def cost(o) -> float:
            return float(tour_cost(np.asarray(o, dtype=np.int64), *A))

        def start():
            return job_tour(best) if self.from_start else None

        best, best_c = base, cost(base)
        timed = meter.deadline is not None
        it_budget = meter.budget.iterations
        extra = "" if self.subgradient else "SUBGRADIENT = NO\n"
        runs = 0
        first = self.first_trials if self.first_trials > 0 else n + 1
        trial_s = TRIAL_S_PER_NODE2 * (n + 1) ** 2
        if timed and meter.remaining() - reserve < 2.0 * (first + FIXED_TRIALS) * trial_s:
            meter.cut("LKH-3 (no run fits the budget): the start order")
            return best, runs
        t = meter.clock()
        problem = atsp_problem(M)
        tour = _solve(problem, 1, first, self.seed, extra + lkh_time_limit(meter, reserve), tour=start())
        t_first = max(meter.clock() - t, 1e-6)
        runs, meter.iterations = 1, 1
        o = tour_order(tour)
        if cost(o) < best_c:
            best, best_c = o, cost(o)
        per_trial = t_first / (first + FIXED_TRIALS)

        def call(k, trials, seed):
            nonlocal best, best_c
            o = tour_order(_solve(problem, k, trials, seed, extra + lkh_time_limit(meter, reserve, k), tour=start()))
            c = cost(o)
            if c < best_c:
                best, best_c = o, c

        trials = None
        if timed and it_budget is None:
            more, trials = self._timed_calls(call, per_trial, n + 1, first, meter, reserve)
            runs += more
            if not more:
                meter.cut("LKH-3 sized run (only the timing run fit the budget)")
        else:
            k = min(self.max_runs, it_budget - 1 if it_budget is not None else 10)
            if k >= 1:
                call(k, None, self.seed + 1)
                runs += k
                meter.tick(k)
        stats.update(lkh_first_s=t_first, lkh_runs=runs, lkh_trials=trials, atsp_cost=path_cost(M, best) / SCALE)
        return best, runs

    def _timed_calls(self, call, per_trial: float, full: int, first: int, meter, reserve: float,
                     max_trials: int = 0) -> tuple[int, Optional[int]]:
        """(LKH runs made, trials of the last call) by calls ``call(runs, trials, seed)`` sized on
        ``meter``: each gets the trials that fit ``CALL_SHARE`` of the time left at ``per_trial``
        seconds a trial (as runs of ``full`` trials, at most ``max_runs`` in all, or one shorter
        run; at most ``max_trials`` a run where given), and its measured time re-prices a trial
        (the dearer price kept). So one misjudged call, or a machine that slows down, costs at most
        the share, and the calls stop when fewer than ``first`` trials would fit."""
        runs, seed, last = 0, self.seed + 1, None
        while runs < self.max_runs:
            total = int(CALL_SHARE * (meter.remaining() - reserve) / per_trial) - FIXED_TRIALS
            if max_trials:
                total = min(total, max_trials * (self.max_runs - runs))
            if total <= first:
                break
            k = max(1, min(self.max_runs - runs, total // full))
            trials = min(full, total, max_trials or total)
            t = meter.clock()
            call(k, trials, seed)
            per_trial = max(per_trial, (meter.clock() - t) / (k * trials + FIXED_TRIALS))
            runs, seed, last = runs + k, seed + 1, trials
            meter.tick(k)
        return runs, last
