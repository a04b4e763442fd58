"""``rtdp``: labelled RTDP (Bonet and Geffner, 2003) on the primitive cleanup MDP.

Trials descend greedily from the start state, backing values up on the way and sampling outcomes
under the scenario's ``slip`` and ``grasp_fail`` (docs/dynamics.md); CheckSolved then labels states
whose greedy graph (every stochastic successor) has converged (residual <= ``epsilon``). With an
admissible heuristic the values stay lower bounds on the expected seconds to go, so ``V(s0)``
certifies a lower bound at any time.

Deterministic scenarios: once ``s0`` is labelled, the greedy policy's cost meets that bound and
the plan is reported ``optimal=True`` (cost within ``OPTIMAL_TOL`` of the bound). If the budget runs
out first, the plan is the greedy policy of the current values, finished by the SPEC baseline if
that policy loops (or the baseline itself when that is cheaper).

Noisy scenarios: ``controller(mdp, budget)`` is the closed-loop policy (greedy in the labelled
values; ``expected_t_total = V(s0)``, ``optimal`` = s0 labelled). ``plan`` solves the same model
and reports it in ``stats`` (``value`` = expected seconds, ``solved``), but its actions are only
the policy's trace along the intended outcomes, so the plan is never marked optimal.
``toss_miss > 0`` is refused (the state cannot express a moved object).

Example::

    plan = make_planner("rtdp", heuristic="relaxed").plan(mdp)
    plan.optimal, plan.stats["states_touched"], plan.stats["vi_states"]
    ctl = make_planner("rtdp").controller(noisy_mdp)    # closed loop: tidyplan.study.closed_loop.run_episode
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, ClassVar, Optional, Union

import numpy as np

import tidyplan.planners.params as P
from tidyplan.model.actions import PLACE
from tidyplan.model.dynamics import outcomes as noisy_outcomes
from tidyplan.errors import PlannerRefusedError, TidyplanError
import tidyplan.search.bounds.cost_to_go as H
from tidyplan.search.bounds.cost_to_go import HeuristicTables, heuristic_value, kind_name
from tidyplan.model.legs import plan_leg
from tidyplan.model.limits import available_memory, vi_states
from tidyplan.model.mdp import CleanupMDP, State
from tidyplan.model.observation import EpisodeView, as_state
import tidyplan.planners.rtdp.kernels as K
from tidyplan.planners.base import Budget, BudgetMeter, Plan, Planner, grace_seconds, register_planner
from tidyplan.search.baseline import baseline_actions

#: What ``heuristic`` accepts, in words (its declared range).
HEURISTIC_FORMS = (f"one of {', '.join(repr(k) for k in H.KINDS)}, a HeuristicTables built for the mdp, or a "
                   "function f(mdp, state) -> seconds")
#: A plan is reported optimal when its cost is within this many seconds of the certified lower bound.
OPTIMAL_TOL = 1e-6


#: States a full value iteration holds (``tidyplan.model.limits.vi_states``, the one state count).
vi_state_count = vi_states


def greedy_from(mdp: CleanupMDP, state: State) -> list[int]:
    """The SPEC baseline's actions from ``state`` to the goal: place the carried object at its
    receptacle's best cell, then the baseline (``tidyplan.search.baseline``) on the objects left."""
    world = mdp.world
    on_floor = mdp.on_floor(state)
    cell = state.cell
    actions: list[int] = []
    if state.carried >= 0:
        leg = plan_leg(mdp, on_floor, cell, int(world.rec_cell[world.obj_rec[state.carried]]))
        if leg is None:
            raise TidyplanError(f"rtdp: the carried object's receptacle cannot be reached from {world.xy(cell)}")
        actions += leg.moves + [PLACE]
        cell = leg.end
    return actions + baseline_actions(mdp, on_floor, cell, who="rtdp")[0]


#: Bytes a state of the numba value table takes, per slot of its power-of-two capacity: 55 in the
#: table, half that again while it doubles, and the trial/CheckSolved stacks (3 x 8 x 2).
TABLE_BYTES_PER_STATE = 55 * 1.5 + 48
#: Under slip the CheckSolved walks' states also get the sweeps' local graph (about 180 bytes each).
SWEEP_BYTES_PER_STATE = 180
#: The Python backend's dict, set and policy entries per state (measured about 300 bytes).
PY_BYTES_PER_STATE = 400
#: The smallest value table worth starting with (the table starts at 4096 states).
MIN_STATES = 1 << 12
_SUGGEST = "use 'greedy', 'ordering' or 'mcts' (they hold no per-cell fields per object), or raise max_memory"


@register_planner("rtdp")
@dataclass
class RTDPPlanner(Planner):
    """Labelled RTDP with an admissible heuristic, on the scenario's (possibly noisy) dynamics.

    Parameters:
        heuristic: ``"relaxed"`` (exact no-blocking optimum, default), ``"max_leg"``, ``"zero"``; a
            ``HeuristicTables`` built for this mdp; or a callable ``f(mdp, state) -> seconds`` (runs on
            the Python backend). It must be admissible for ``optimal`` to mean anything.
        epsilon: residual (seconds) below which a state counts as converged for labelling.
        seed: seeds the outcome sampling of trials (the table's own splitmix64 stream).
        max_states: guard on the value table; planning stops (non-optimal plan) past it. Lowered
            to what fits in ``max_memory`` (``stats["memory"]``).
        backend: ``"auto"`` (numba unless the heuristic is a Python callable), ``"numba"``, ``"python"``.
        max_memory: bytes; the heuristic's fields, the baseline's fields and a minimal value table
            are estimated before anything is allocated, and an instance they do not fit (nor the
            memory available now) is refused with ``PlannerRefusedError``; the rest bounds
            ``max_states``.

    A seconds budget covers everything ``plan`` does (setup, baseline, search, plan extraction);
    work is checked against it every few milliseconds, inside trials too, and what had to be cut
    is listed in ``stats["budget"]["cut"]``.
    """

    heuristic: Any = P.custom("relaxed", lambda h: (h in H.KINDS) if isinstance(h, str) else (
        isinstance(h, HeuristicTables) or callable(h)), HEURISTIC_FORMS)
    epsilon: float = P.number(1e-6, 0)
    seed: int = P.seed()
    max_states: int = P.integer(20_000_000, 1)
    backend: str = P.choice("auto", "auto", "numba", "python")
    max_memory: float = P.number(2e9, 0, open_lo=True)

    default_budget: ClassVar[Budget] = Budget(seconds=300.0)
    iteration_means: ClassVar[str] = "one LRTDP trial (a greedy descent from the start and its CheckSolved labelling)"

    # ------------------------------------------------------------------------- public
    def plan(self, mdp: CleanupMDP, budget: Optional[Budget] = None) -> Plan:
        budget = self.resolve_budget(budget)
        meter = budget.start()
        noisy = not mdp.dynamics.deterministic
        self._refuse_model(mdp)
        memory = self._memory_plan(mdp)
        base = None
        if not noisy and budget.seconds is not None:  # the answer at worst, ready before the search
            base = self._baseline(mdp, meter)
        solver, stats = self._solve(mdp, meter, memory)
        actions, fallback, plan_cost = self._extract(mdp, solver, meter, base)
        solved = stats["solved"]
        source = "policy" if fallback == 0 else "policy+greedy"
        if actions is None:
            source = "greedy"
        if not solved and not noisy:  # anytime answer: never worse than the baseline
            base = base if base is not None else self._baseline(mdp, meter)
            if actions is None or base[1] < plan_cost:
                fallback = len(base[0]) if actions is None else fallback
                actions, plan_cost, source = base[0], base[1], "greedy"
        elif actions is None:  # noisy and no time left to finish the policy's trace: the baseline's
            base = base if base is not None else self._baseline(mdp, meter)
            actions, plan_cost, fallback = base[0], base[1], len(base[0])
        # the certificate: lower_bound <= optimum <= plan_cost (labelling closes the gap). Under
        # noise the bound is on expected time and the actions are one trace: no certificate. Work
        # cut by the deadline means the search did not finish: never reported optimal.
        cut = bool(meter.cuts)
        optimal = (not noisy) and not cut and bool(plan_cost - stats["lower_bound"] <= OPTIMAL_TOL)
        vi = vi_state_count(mdp.world)
        stats.update({
            "touched_fraction": stats["states_touched"] / vi,
            "plan_cost": plan_cost,
            "gap": None if noisy else plan_cost - stats["lower_bound"],
            "plan_source": source + (" (intended outcomes)" if noisy else ""),
            "fallback_actions": fallback,
            "wall_s": meter.elapsed,
        })
        if not noisy:  # the admissible value of the start certifies the plan (0 when labelled solved)
            stats["gap_to_lower_bound"] = 0.0 if optimal else (
                (plan_cost - stats["lower_bound"]) / plan_cost if plan_cost > 0 else 0.0)
            stats["lower_bound_method"] = "proven optimal (RTDP, start labelled)" if optimal else \
                "RTDP value of the start (admissible)"
        stats["budget"] = meter.report()
        return Plan(np.array(actions, dtype=np.int64), planner=self.name, optimal=optimal, stats=stats)

    def controller(self, mdp: CleanupMDP, budget: Optional[Budget] = None) -> "RTDPController":
        """Closed-loop policy under the scenario's dynamics: labelled RTDP from the start state under
        ``budget`` (once per mdp: the solver is cached on ``mdp.cache``, so the Monte Carlo runner's
        controller per episode reuses it), then greedy actions of the current values; a state not
        yet labelled gets more trials (at least one, else under ``budget``) when it is met."""
        budget = self.resolve_budget(budget)
        key = ("rtdp", self.heuristic if isinstance(self.heuristic, str) else id(self.heuristic), float(self.epsilon),
               int(self.seed), int(self.max_states), self.backend, float(self.max_memory))
        entry = mdp.cache.get(key)
        if entry is None:
            meter = budget.start()
            self._refuse_model(mdp)
            solver, stats = self._solve(mdp, meter, self._memory_plan(mdp))
            if solver is None:
                raise PlannerRefusedError("rtdp: the budget ended before the heuristic was built, so there is no "
                                          "policy to act on; give it more seconds or use heuristic='zero'")
            stats["wall_s"] = meter.elapsed
            stats["budget"] = meter.report()
            entry = mdp.cache[key] = (solver, stats, self.heuristic)  # the heuristic pins its id
        return RTDPController(mdp, entry[0], budget, entry[1])

    # ------------------------------------------------------------------------- setup
    def _refuse_model(self, mdp: CleanupMDP) -> None:
        """The up-front refusals of models the (cell, done, carried) key cannot hold."""
        world = mdp.world
        if mdp.dynamics.toss_miss > 0:
            raise PlannerRefusedError(
                "rtdp: toss_miss relocates objects, which the (cell, done, carried) state cannot express, so no "
                "exact solution is computed; use 'mcts', 'ordering' or 'greedy' (they re-plan in closed loop)")
        n = world.n_objects
        cb = max(1, int(world.n_cells - 1).bit_length())
        if n + cb + K.CARRY_BITS > 63:
            raise PlannerRefusedError(
                f"rtdp: {n} objects on {world.n_cells} cells do not pack into a 63-bit state key "
                f"(needs {n + cb + K.CARRY_BITS} bits); use a job-level planner such as greedy or ordering"
            )

    def _memory_plan(self, mdp: CleanupMDP) -> dict:
        """Estimate, before allocating, what the run holds: the heuristic's fields (``relaxed``
        falls back to ``max_leg`` when its table does not fit), the baseline's distance fields, the
        dead-end check's scratch and the value table; refuse (``PlannerRefusedError``) when even a
        minimal table does not fit ``max_memory`` (or the memory available now), else bound
        ``max_states`` to fit. Returns ``stats["memory"]``."""
        world = mdp.world
        n, C = world.n_objects, world.n_cells
        limit, why = float(self.max_memory), f"max_memory={self.max_memory:.3g} bytes"
        avail = available_memory()
        if avail is not None and avail < limit:
            limit, why = float(avail), f"the {avail / 1e9:.2f} GB of memory available now"
        h_name, h_bytes, notes = None, 0, []
        backend = self._backend()
        if isinstance(self.heuristic, str):
            if self.heuristic not in H.KINDS:
                raise ValueError(f"unknown heuristic {self.heuristic!r}; expected one of: {', '.join(H.KINDS)}")
            lay = H.layout(mdp)
            kind = H.built_kind(lay, self.heuristic)
            h_bytes = H.estimate_bytes(lay, kind)
            if kind == H.KIND_RELAXED and h_bytes > limit / 2:
                kind = H.KIND_MAX_LEG
                h_bytes = H.estimate_bytes(lay, kind)
                notes.append("relaxed table does not fit: max_leg")
            h_name = {v: k for k, v in H.KINDS.items()}[kind]
        baseline = (2 * n + 2) * C * 16  # greedy's distance fields (distances and parents), per leg
        scratch = 10 * C  # place_reachable's flood fill and its free mask
        if backend == "python":
            per_state = PY_BYTES_PER_STATE
        else:
            per_state = TABLE_BYTES_PER_STATE + (SWEEP_BYTES_PER_STATE if mdp.dynamics.slip > 0 else 0)
        fixed = h_bytes + baseline + scratch
        need = fixed + MIN_STATES * per_state
        if need > limit:
            parts = (f"heuristic {h_name} fields {h_bytes / 1e9:.2f} GB, " if h_name else "") + \
                f"baseline fields {baseline / 1e9:.2f} GB, value table {MIN_STATES * per_state / 1e9:.3f} GB"
            raise PlannerRefusedError(
                f"rtdp: a {world.width}x{world.height} floor with {n} objects needs about {need / 1e9:.2f} GB before "
                f"it can search ({parts}), over {why}; {_SUGGEST}")
        room = n + 9
        if backend == "python":
            fit = int((limit - fixed) // per_state)
        else:
            cap = MIN_STATES
            while 2 * cap * per_state <= limit - fixed:
                cap *= 2
            fit = cap - room - 1
        max_states = min(int(self.max_states), fit)
        return {"limit_bytes": limit, "limit": why, "heuristic": h_name, "heuristic_bytes": h_bytes,
                "baseline_bytes": baseline, "bytes_per_state": per_state, "max_states": max_states,
                "bounded": max_states < int(self.max_states), "estimate_bytes": int(fixed + max_states * per_state),
                "notes": notes}

    def _baseline(self, mdp: CleanupMDP, meter) -> tuple[list[int], float, float]:
        """The SPEC baseline from the start: (actions, seconds, wall seconds it took)."""
        t = meter.clock()
        acts = baseline_actions(mdp, who="rtdp")[0]
        return acts, _cost(mdp, acts), meter.clock() - t

    def _solve(self, mdp: CleanupMDP, meter, memory: dict):
        """LRTDP from the start state under ``meter``: (solver or None when the heuristic setup was
        cut, stats)."""
        solver, h_name, t_h = self._new_solver(mdp, meter, memory)
        s0 = mdp.initial_state
        if solver is None:
            stats = {"solved": False, "stop": "budget", "trials": 0, "states_touched": 0, "states_solved": 0,
                     "backups": 0, "value": 0.0, "lower_bound": 0.0, "h0": 0.0}
        else:
            h0 = solver.value(s0)
            trials, stop = solver.run(s0, meter)
            stats = solver.stats(s0, trials, stop, h0)
            if not np.isfinite(stats["lower_bound"]):
                raise TidyplanError("rtdp: the goal cannot be reached from the start state (infeasible scenario)")
        stats.update({
            "heuristic": h_name,
            "backend": self._backend(),
            "dynamics": {"slip": float(mdp.dynamics.slip), "grasp_fail": float(mdp.dynamics.grasp_fail)},
            "vi_states": vi_state_count(mdp.world),
            "heuristic_s": t_h,
            "memory": memory,
        })
        return solver, stats

    def _new_solver(self, mdp: CleanupMDP, meter, memory: dict):
        """(solver or None, heuristic name, heuristic seconds); the heuristic's build stops at the
        deadline (``relaxed`` then falls back to ``max_leg``; cut before its fields are complete,
        there is no solver)."""
        t0 = meter.clock()
        world = mdp.world
        cb = max(1, int(world.n_cells - 1).bit_length())
        backend = self._backend()
        try:
            tables, h_fn, h_name = self._heuristic(mdp, meter, memory)
        except H.HeuristicCut as exc:
            meter.cut(f"heuristic setup ({exc}): no search, the baseline's plan")
            return None, "none (setup cut)", meter.clock() - t0
        t_h = meter.clock() - t0
        max_states = int(memory["max_states"])
        if backend == "numba":
            solver = _NumbaLRTDP(mdp, tables, cb, float(self.epsilon), max_states, int(self.seed))
        else:
            solver = _DictLRTDP(mdp, h_fn, float(self.epsilon), max_states, int(self.seed))
        return solver, h_name, t_h

    def _backend(self) -> str:
        if self.backend not in ("auto", "numba", "python"):
            raise ValueError(f"rtdp: backend must be 'auto', 'numba' or 'python', got {self.backend!r}")
        py_h = callable(self.heuristic) and not isinstance(self.heuristic, (str, HeuristicTables))
        if self.backend == "numba" and py_h:
            raise ValueError("rtdp: a Python callable heuristic needs backend='python' (or 'auto')")
        if self.backend == "auto":
            return "python" if py_h else "numba"
        return self.backend

    def _heuristic(self, mdp, meter, memory: dict) -> tuple[Optional[HeuristicTables], Callable, str]:
        h = self.heuristic
        if isinstance(h, str):
            want = memory["heuristic"] or h
            tables = H.build_heuristic(mdp, want, stop=meter.time_up)
            name = kind_name(tables)
            if name != want:
                meter.cut(f"heuristic: the {want} table (deadline), built {name}")
            if name != h:
                name = f"{name} (fallback from {h})"
        elif isinstance(h, HeuristicTables):
            tables, name = h, kind_name(h)
        else:
            return None, (lambda s: float(h(mdp, s))), getattr(h, "__name__", type(h).__name__)
        return tables, (lambda s: heuristic_value(tables, s)), name

    # ------------------------------------------------------------------------- the plan
    def _extract(self, mdp, solver, meter, base) -> tuple[Optional[list[int]], int, float]:
        """Follow the greedy policy from the start (intended outcomes); on a loop (or no action) cut
        back to the first visit of the repeated state and finish with the baseline. Returns
        (actions, fallback count, seconds); actions None when there is no solver, or when the
        deadline leaves no time to finish a looping policy (the baseline is returned then)."""
        if solver is None:
            return None, 0, np.inf
        s = mdp.initial_state
        actions, secs, s, reached = solver.walk(s)
        if reached:
            return actions, 0, _sum(secs)
        if base is not None and meter.remaining() + grace_seconds(meter.budget.seconds) < 2 * base[2] + 0.01:
            meter.cut("policy completion (the greedy policy loops; no time to finish it: the baseline's plan)")
            return None, 0, np.inf
        tail = greedy_from(mdp, s)
        return actions + tail, len(tail), _sum(secs) + _cost_from(mdp, s, tail)


class RTDPController:
    """Closed-loop controller (``tidyplan.study.closed_loop``) over a shared LRTDP solver: in each state
    the greedy action of the current values (a labelled state's stored action). A state not yet
    labelled solved first gets LRTDP trials rooted at it: at least one, more under ``budget`` until
    it is labelled. ``expected_t_total`` = V(s0) and ``optimal`` = s0 labelled, as solved."""

    def __init__(self, mdp: CleanupMDP, solver, budget: Budget, stats: dict):
        self.mdp, self.solver, self.budget, self.stats = mdp, solver, budget, stats
        s0 = mdp.initial_state
        self.expected_t_total = solver.value(s0)
        self.optimal = solver.is_solved(s0)
        self.replans = 0  # act() calls that had to run trials
        self.plan_s = 0.0  # seconds spent in act() (trials and greedy choices)

    def act(self, view: Union[EpisodeView, State], budget: Optional[Budget] = None) -> int:
        """The greedy action in ``view``'s state, after trials under ``budget`` (default: the
        controller's) when the state is not labelled solved yet."""
        t0 = time.perf_counter()
        s = as_state(view)
        if not self.solver.is_solved(s):
            self.replans += 1
            self.solver.run(s, (self.budget if budget is None else budget).start(), min_trials=1)
        a = self.solver.action(s)
        self.plan_s += time.perf_counter() - t0
        if a < 0 or not np.isfinite(self.solver.value(s)):
            raise TidyplanError(f"rtdp: no action finishes from state {s}")
        return int(a)

    def notify(self, deviated: bool) -> None:
        """Nothing to do: the next ``act`` looks the actual state up."""


def _cost(mdp: CleanupMDP, actions) -> float:
    """Seconds of an action sequence by the MDP's own steps (the simulator judges the final plan)."""
    return _cost_from(mdp, mdp.initial_state, actions)


def _cost_from(mdp: CleanupMDP, s: State, actions) -> float:
    """Seconds of an action sequence from state ``s`` by the MDP's own steps."""
    total = 0.0
    for a in actions:
        s, sec = mdp.step(s, int(a))
        total += sec
    return total


def _sum(secs) -> float:
    """Seconds summed in order (as ``_cost`` sums them)."""
    total = 0.0
    for sec in secs:
        total += float(sec)
    return total


class _LRTDPBase:
    """What both backends share: the budgeted LRTDP loop's bookkeeping and the statistics."""

    backend = ""

    def stats(self, s0: State, trials: int, stop: str, h0: float) -> dict:
        solved = self.is_solved(s0)
        v0 = self.value(s0)
        return {
            "solved": solved,
            "stop": "solved" if solved else stop,
            "trials": trials,
            "states_touched": self.touched,
            "states_solved": self.n_solved,
            "backups": self.backups,
            "value": v0,
            "lower_bound": v0,
            "h0": h0,
        }


class _NumbaLRTDP(_LRTDPBase):
    """LRTDP on the numba value table (``rtdp_kernels``); the table persists across ``run`` calls."""

    backend = "numba"

    def __init__(self, mdp: CleanupMDP, tables: HeuristicTables, cb: int, eps: float, max_states: int, seed: int):
        self.M, self.Hh, self.P = mdp.kernel_args, tuple(tables), K.model_params(mdp, cb)
        self.eps, self.max_states = eps, max_states
        self.T = K.new_table(1 << 12)
        self.W = K.new_job()
        K.seed_rng(self.T, np.int64(seed))

    def _sid(self, s: State) -> int:
        self.T, sid = K.root(self.T, self.M, self.Hh, self.P, np.int64(s.cell), np.int64(s.done), np.int64(s.carried))
        return int(sid)

    def value(self, s: State) -> float:
        return float(self.T[2][self._sid(s)])

    def is_solved(self, s: State) -> bool:
        return bool(self.T[3][self._sid(s)])

    def action(self, s: State) -> int:
        return int(K.peek_action(self.T, self.M, self.Hh, self.P, np.int64(s.cell), np.int64(s.done),
                                 np.int64(s.carried)))

    @property
    def touched(self) -> int:
        return int(self.T[6][K.M_COUNT])

    @property
    def n_solved(self) -> int:
        return int(self.T[3][: self.touched].sum())

    @property
    def backups(self) -> int:
        return int(self.T[6][K.M_BACKUPS])

    def run(self, s: State, meter: BudgetMeter, min_trials: int = 0) -> tuple[int, str]:
        """LRTDP from ``s`` until it is labelled or ``meter``'s budget ends (at least ``min_trials``
        trials). ``rtdp_kernels.advance`` returns after a bounded amount of work, sized to run a few
        milliseconds, so the clock is read inside long trials and checks too; a trial under way at
        the deadline is left unfinished (values stay lower bounds) and noted as a cut. Returns
        (trials, stop reason)."""
        sid = self._sid(s)
        budget = meter.budget
        trials, stop, work = 0, "budget", 256
        while True:
            idle = K.job_idle(self.W)
            if idle and self.T[3][sid]:  # a trial under way is finished even when s0 got labelled in it
                break
            if meter.exhausted() and trials >= min_trials:
                if not idle:
                    meter.cut("the trial under way (stopped at the deadline)")
                break
            left = budget.iterations - meter.iterations if budget.iterations is not None else 1 << 62
            t = meter.clock()
            self.T, self.W, ran, status = K.advance(self.T, self.W, self.M, self.Hh, self.P, self.eps, np.int64(sid),
                                                    np.int64(max(1, left)), np.int64(self.max_states), np.int64(work))
            meter.tick(int(ran))
            trials += int(ran)
            if status == K.ST_GUARD:
                stop = "max_states"
                break
            # size the next call to a few milliseconds, and to a fraction of what is left
            dt = meter.clock() - t
            target = min(0.01, max(0.001, meter.remaining() / 8))
            work = work * 2 if dt < target / 2 and work < (1 << 24) else (max(16, work // 2) if dt > target else work)
        return trials, ("solved" if self.T[3][sid] else stop)

    def walk(self, s: State) -> tuple[list[int], np.ndarray, State, bool]:
        """The greedy policy's actions from ``s`` (``rtdp_kernels.policy_walk``): (actions, seconds
        of each, the state it ends in, reached the goal?)."""
        acts, secs, c, d, k, ok = K.policy_walk(self.T, self.M, self.Hh, self.P, np.int64(s.cell), np.int64(s.done),
                                                np.int64(s.carried), np.int64(self.P[1]))
        return [int(a) for a in acts], secs, State(int(c), int(d), int(k)), bool(ok)


_MASK64 = (1 << 64) - 1


class _DictLRTDP(_LRTDPBase):
    """The same LRTDP on a Python dict keyed by ``State``, for Python-callable heuristics and as the
    reference the numba kernels are measured (and tested) against: same outcome order, same sums,
    same splitmix64 outcome stream, hence the same values and counts."""

    backend = "python"

    def __init__(self, mdp: CleanupMDP, h: Callable[[State], float], eps: float, max_states: int, seed: int):
        self.mdp, self.h, self.eps, self.max_states = mdp, h, eps, max_states
        self.rng_state = int(seed) & _MASK64
        self.V: dict[State, float] = {}
        self.pol: dict[State, int] = {}
        self.solved: set[State] = set()
        self.backups = 0
        self._M = mdp.kernel_args
        self._hold = 1.0 - float(mdp.dynamics.grasp_fail)
        self._stop: Optional[Callable[[], bool]] = None  # the deadline check, asked every 256 greedy steps
        self._steps = 0

    @property
    def touched(self) -> int:
        return len(self.V)

    @property
    def n_solved(self) -> int:
        return len(self.solved)

    def uniform(self) -> float:
        """splitmix64, as ``rtdp_kernels.uniform``."""
        self.rng_state = x = (self.rng_state + 0x9E3779B97F4A7C15) & _MASK64
        x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
        x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK64
        x ^= x >> 31
        return float(x >> 11) * (1.0 / 9007199254740992.0)

    def outcomes(self, s: State, a: int) -> list[tuple[float, State, float]]:
        """[(probability, state, seconds)] of ``a`` under slip and grasp_fail: a move's by
        ``tidyplan.model.dynamics.outcomes``; a pick's failure loop folded into one outcome of expected
        cost ``t / (1 - grasp_fail)``."""
        if a < 8:
            return noisy_outcomes(self.mdp, s, a)
        s2, sec = self.mdp.step(s, a)
        return [(1.0, s2, sec / self._hold if a >= 9 else sec)]

    def value(self, s: State, a: int = -2, touch: bool = True) -> float:
        """V(s); a state met first (as the outcome of ``a``) gets its initial value, stored if ``touch``.
        ``a = -2``: a root (a carried root gets the dead-end check of a state entered by a pick)."""
        v = self.V.get(s)
        if v is not None:
            return v
        if a == -2:
            a = 9 if s.carried >= 0 else -1
        if self.mdp.is_terminal(s):
            v = 0.0
        elif a >= 9 and s.carried >= 0 and not K.place_reachable(self._M, np.int64(s.cell), np.int64(s.done),
                                                                  np.int64(s.carried)):
            v = np.inf  # a place object picked where its receptacle cannot be reached: a dead end
        else:
            v = float(self.h(s))
        if touch:
            self.V[s] = v
            if self.mdp.is_terminal(s) or v == np.inf:
                self.solved.add(s)
        return v

    def is_solved(self, s: State) -> bool:
        self.value(s)
        return s in self.solved

    def greedy(self, s: State) -> tuple[float, int]:
        self._steps += 1
        if self._stop is not None and self._steps % 256 == 0 and self._stop():
            raise _Interrupted
        best_q, best_a = np.inf, -1
        for a in self.mdp.legal_actions(s):
            a = int(a)
            q = sum(p * (sec + self.value(s2, a)) for p, s2, sec in self.outcomes(s, a))
            if q < best_q or best_a < 0:
                best_q, best_a = q, a
        return best_q, best_a

    def backup(self, s: State) -> float:
        """Bellman update of ``s``; returns the residual."""
        q, a = self.greedy(s)
        self.backups += 1
        old = self.V[s]
        self.V[s], self.pol[s] = q, a
        return 0.0 if q == old else abs(q - old)

    def layered_sweeps(self, states: list[State]) -> None:
        """As ``rtdp_kernels._layered_sweeps``: layers in reverse topological order, each swept
        forward/backward until no value moves by more than eps (at most SWEEPS_PER_LAYER)."""
        rank = [-(2 * bin(s.done).count("1") + (1 if s.carried >= 0 else 0)) for s in states]
        order = sorted(range(len(states)), key=rank.__getitem__)
        i = 0
        while i < len(order):
            j = i
            while j < len(order) and rank[order[j]] == rank[order[i]]:
                j += 1
            layer = [states[k] for k in order[i:j]]
            for _ in range(K.SWEEPS_PER_LAYER):
                worst = max(self.backup(s) for s in layer + layer[::-1])
                if worst <= self.eps:
                    break
            i = j

    def action(self, s: State) -> int:
        """Greedy action without touching the table: a solved state's labelled action, else argmin Q."""
        if s in self.solved and s in self.pol:
            return self.pol[s]
        best_q, best_a = np.inf, -1
        for a in self.mdp.legal_actions(s):
            a = int(a)
            q = sum(p * (sec + self.value(s2, a, touch=False)) for p, s2, sec in self.outcomes(s, a))
            if q < best_q or best_a < 0:
                best_q, best_a = q, a
        return best_a

    def sample(self, s: State, a: int) -> State:
        outs = self.outcomes(s, a)
        if len(outs) == 1:
            return outs[0][1]
        u, acc, o = self.uniform(), 0.0, 0
        for o, (p, _, _) in enumerate(outs):
            acc += p
            if u < acc:
                break
        return outs[o][1]

    def check_solved(self, s: State) -> bool:
        """As ``rtdp_kernels.check_solved`` (same walk, same order)."""
        cyclic = self.mdp.dynamics.slip > 0
        rv, open_, closed, seen = True, [], [], set()
        if s not in self.solved:
            open_.append(s)
            seen.add(s)
        while open_:
            if len(self.V) > self.max_states:
                raise _Guard
            s = open_.pop()
            closed.append(s)
            q, a = self.greedy(s)
            self.pol[s] = a
            if abs(q - self.V[s]) > self.eps:
                rv = False
                if not cyclic:
                    continue
            if a < 0:
                continue
            for _, s2, _ in self.outcomes(s, a):
                if s2 not in self.solved and s2 not in seen:
                    seen.add(s2)
                    open_.append(s2)
        if rv:
            self.solved.update(closed)
        elif cyclic:
            self.layered_sweeps(closed)
        else:
            for s in reversed(closed):
                self.backup(s)
        return rv

    def trial(self, s0: State) -> bool:
        """One trial; True when the max_states guard stopped it."""
        visited = []
        s = s0
        while s not in self.solved:
            visited.append(s)
            self.backup(s)
            if self.pol[s] < 0:
                self.V[s] = np.inf
                self.solved.add(s)
                break
            if len(self.V) > self.max_states or len(visited) > self.max_states:
                return True
            s = self.sample(s, self.pol[s])
        while visited:
            if not self.check_solved(visited.pop()):
                break
            if len(self.V) > self.max_states:
                return True
        return False

    def run(self, s: State, meter: BudgetMeter, min_trials: int = 0) -> tuple[int, str]:
        """LRTDP from ``s`` until it is labelled or ``meter``'s budget ends (at least ``min_trials``
        trials); the deadline is also checked inside trials (every 256 greedy steps), and a trial
        cut there is abandoned. Returns (trials, stop reason)."""
        self.value(s)
        trials = 0
        try:
            while s not in self.solved:
                if meter.exhausted() and trials >= min_trials:
                    break
                self._stop = meter.time_up if trials >= min_trials else None
                guard = self.trial(s)
                trials += 1
                meter.tick()
                if guard:
                    return trials, "max_states"
        except _Interrupted:
            meter.cut("the trial under way (stopped at the deadline)")
        except _Guard:
            return trials, "max_states"
        finally:
            self._stop = None
        return trials, ("solved" if s in self.solved else "budget")

    def walk(self, s: State) -> tuple[list[int], list[float], State, bool]:
        """The greedy policy's actions from ``s`` (intended outcomes) to the goal; on a loop (or no
        action) cut back to the first visit of the repeated state. (actions, seconds of each, the
        state it ends in, reached the goal?), as ``rtdp_kernels.policy_walk``."""
        mdp = self.mdp
        actions: list[int] = []
        secs: list[float] = []
        seen = {s: 0}
        while not mdp.is_terminal(s):
            a = self.action(s)
            if a < 0:
                return actions, secs, s, False
            s2, sec = mdp.step(s, a)
            if s2 in seen:
                n = seen[s2]
                return actions[:n], secs[:n], s2, False
            actions.append(a)
            secs.append(sec)
            seen[s2] = len(actions)
            s = s2
        return actions, secs, s, True


class _Interrupted(Exception):
    """The deadline came inside a trial (Python backend)."""


class _Guard(Exception):
    """The max_states guard stopped a CheckSolved walk (Python backend)."""
