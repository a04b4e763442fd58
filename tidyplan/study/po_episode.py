"""The judge of partial observability (SPEC section 8): hold the truth, show only what is seen.

``run_po_episode`` is the closed-loop simulator of an ``observe:`` scenario. It keeps the true
objects, applies each action through ``tidyplan.model.dynamics.sample_step`` (so ``dynamics:``
noise combines, two uniforms per action as always), updates what the robot has seen after every
action, and gives the controller a ``POView``: the object-free map, the seen mask and the objects
seen so far (numbered in discovery order), never the true object list. A ``pick(k)`` names known
object ``k``; a pick of an id not yet known (an object not yet seen) is refused with
``InvalidPlanError``, as is every other illegal action. The episode ends when every object is
done, and with ``count_known: false`` also every observable cell has been seen.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Optional

import numpy as np

from tidyplan.errors import InvalidPlanError, StepLimitError
from tidyplan.model.actions import PICK0, action_name
from tidyplan.model.dynamics import sample_step
from tidyplan.model.observe import Knowledge, KnownObject, Observe, map_sight
from tidyplan.model.scenario import Scenario
from tidyplan.model.simulate import REASONS
from tidyplan.model.world import World
from tidyplan.study.closed_loop import EpisodeResult, StepTally
from tidyplan.study.failures import failed_record, raise_if_stranded
from tidyplan.study.records import Record, ci95, scenario_hash


def map_world(sc: Scenario) -> World:
    """The static map a controller may know: grid, obstacles, receptacles, start; no objects."""
    return World.from_scenario(replace(sc, objects=(), observe=None, dynamics=sc.dynamics, mc_episodes=1))


@dataclass
class POView:
    """What a controller sees under partial observability.

    ``objects[k]`` is known object ``k`` (``KnownObject``: cell, toss, receptacle index) and
    ``status[k]`` its state (0 floor, 1 carried, 2 done); ``carried`` is a known id or -1;
    ``seen`` is the seen mask (bool[C], read-only); ``n_objects`` the object count when
    ``count_known``, else None. ``map`` is the object-free World. ``seen_order`` (read-only) lists
    the seen cells in the order they were first seen, so a controller can take in only what is
    new since its last view (None: compare ``seen`` masks)."""

    map: World
    observe: Observe
    cell: int
    carried: int
    seen: np.ndarray
    objects: list
    status: np.ndarray
    n_objects: Optional[int]
    step: int = 0
    seen_order: Optional[np.ndarray] = None

    @property
    def n_known(self) -> int:
        return len(self.objects)


@dataclass
class POEpisodeResult(EpisodeResult):
    """One episode under partial observability (times replayed here, in seconds): the closed-loop
    result, the share of the observable floor seen, the longest decision and the replay."""

    seen_fraction: float = 1.0
    decide_s_max: float = 0.0
    #: the replay (for ``tidyplan animate``): the true action codes (picks by true index), and
    #: per cell the step after which it was first seen (0: at the start, k: after action k, -1:
    #: never), per true object the step after which it was known
    actions: list = field(repr=False, default_factory=list)
    seen_at: Optional[np.ndarray] = field(repr=False, default=None)
    known_at: Optional[np.ndarray] = field(repr=False, default=None)

    def seen_after(self, k: int) -> np.ndarray:
        """bool[C]: the seen mask after action ``k`` (k = 0: before the first action)."""
        return (self.seen_at >= 0) & (self.seen_at <= k)


class Judge:
    """The truth of one episode and the robot's knowledge of it (used by ``run_po_episode``)."""

    def __init__(self, world: World, observe: Optional[Observe] = None):
        sc = world.scenario
        self.world = world
        self.observe = observe or sc.observe
        if self.observe is None:
            raise ValueError("run_po_episode needs a scenario with observe: (or an Observe)")
        self.map = map_world(sc)
        self.table, self.observable = map_sight(world.static_free, world.width, world.height, world.start, self.observe,
                                                world.reach)  # shared with the controller: one per map
        self.know = Knowledge(world.n_cells)
        self.obj_at = world.obj_at.copy()
        self.obj_cell = world.obj_cell.copy()
        self.status = np.zeros(world.n_objects, dtype=np.int8)
        self.free = world.enterable()
        self.dyn = sc.dynamics.as_array()
        self.cell, self.carried = int(world.start), -1
        self.steps = 0
        self.seen_at = np.full(world.n_cells, -1, dtype=np.int32)
        self.known_at = np.full(world.n_objects, -1, dtype=np.int32)
        self.see()

    def see(self) -> int:
        w = self.world
        before = self.know.n_known
        cells = self.table.cells(self.cell)
        self.seen_at[cells[self.seen_at[cells] < 0]] = self.steps
        found = self.know.see(cells, self.obj_at, w.obj_toss, w.obj_rec)
        for i in self.know.truth_of[before:]:
            self.known_at[i] = self.steps
        return found

    def true_action(self, a: int) -> int:
        """The action on the truth: ``pick(k)`` of known object ``k`` becomes pick(its true index);
        -1 for a pick of an id not yet known."""
        if a < PICK0:
            return a
        kid = a - PICK0
        return PICK0 + self.know.truth_of[kid] if kid < self.know.n_known else -1

    def step(self, a_true: int, u1: float, u2: float):
        """Apply ``a_true`` (true indices) with uniforms ``u1, u2``, then look around; returns
        ``(new_cell, seconds, deviated, code)`` with ``code > 0`` an illegal action (nothing changed)."""
        w = self.world
        i = a_true - PICK0
        before = int(self.obj_cell[i]) if i >= 0 else -1
        new_cell, new_carried, sec, deviated, code = sample_step(
            self.free, self.obj_cell, w.obj_toss, w.obj_rec, w.rec_cell, self.status, w.width, w.height, w.reach,
            w.s_per_cell, w.t_toss, w.t_pick, self.dyn, self.cell, self.carried, a_true, u1, u2)
        if code > 0:
            return int(new_cell), float(sec), bool(deviated), int(code)
        if i >= 0:
            if self.status[i] != 0 or self.obj_cell[i] != before:
                self.obj_at[before] = -1
            if self.status[i] == 0 and self.obj_cell[i] != before:  # a missed toss: it landed elsewhere
                self.obj_at[int(self.obj_cell[i])] = i
                self.know.moved(i, int(self.obj_cell[i]))
        self.cell, self.carried = int(new_cell), int(new_carried)
        self.steps += 1
        self.see()
        return int(new_cell), float(sec), bool(deviated), 0

    def done(self) -> bool:
        if np.any(self.status != 2):
            return False
        return self.observe.count_known or not np.any(self.observable & ~self.know.seen)

    def view(self, step: int) -> POView:
        know = self.know
        seen = know.seen.view()
        seen.flags.writeable = False
        st = np.array([self.status[i] for i in know.truth_of], dtype=np.int8)
        carried = know.id_of(self.carried) if self.carried >= 0 else -1
        order = know.order[:know.n_seen]
        order.flags.writeable = False
        return POView(self.map, self.observe, self.cell, -1 if carried is None else carried, seen, list(know.objects),
                      st, self.world.n_objects if self.observe.count_known else None, step, order)


def run_po_episode(world: World, controller, rng: np.random.Generator, *, planner: str = "",
                   observe: Optional[Observe] = None, max_actions: Optional[int] = None) -> POEpisodeResult:
    """Run ``controller`` on ``world`` (the truth) under its ``observe:`` and ``dynamics:``; raises
    as ``run_episode`` does (``InvalidPlanError``, ``StepLimitError``, ``StrandedError``)."""
    w = world
    j = Judge(w, observe)
    n = w.n_objects
    cap = max_actions or 20 * w.n_cells * (n + 1) + 1000
    tally = StepTally(w, [j.cell])
    actions: list[int] = []
    k = 0
    t_plan0 = getattr(controller, "plan_s", 0.0)
    wall = worst = 0.0
    while not j.done():
        t0 = time.perf_counter()
        try:
            if k >= cap:
                raise StepLimitError.after(cap, planner, w.scenario.dynamics, tally.deviations)
            a = int(controller.act(j.view(k)))
        except Exception as exc:
            raise_if_stranded(exc, w, j.cell, j.carried, j.status, j.obj_cell, tally.deviations)
            raise
        dt = time.perf_counter() - t0
        wall += dt
        worst = max(worst, dt)
        a_true = j.true_action(a)
        if a >= PICK0 and a_true < 0:
            raise InvalidPlanError(k, action_name(a), f"pick of an object not yet seen (known ids: 0..{j.know.n_known - 1}; "
                                                      f"robot at {list(w.xy(j.cell))})", planner)
        u1, u2 = rng.random(2)
        cell0 = j.cell
        new_cell, sec, deviated, code = j.step(a_true, u1, u2)
        if code > 0:
            raise InvalidPlanError(k, action_name(a), REASONS.get(int(code), "illegal action")
                                   + f" (robot at {list(w.xy(j.cell))})", planner)
        actions.append(a_true)
        tally.add(a, cell0, int(new_cell), sec, bool(deviated))
        notify = getattr(controller, "notify", None)
        if notify:
            notify(bool(deviated))
        k += 1
    plan_s = getattr(controller, "plan_s", None)
    plan_s = (plan_s - t_plan0) if plan_s is not None else wall
    seen_frac = float(j.know.seen[j.observable].mean()) if j.observable.any() else 1.0
    return POEpisodeResult.tallied(tally, k, getattr(controller, "replans", 0), plan_s, seen_fraction=seen_frac,
                                   decide_s_max=worst, actions=actions, seen_at=j.seen_at.copy(),
                                   known_at=j.known_at.copy())


__all__ = ["POView", "POEpisodeResult", "Judge", "run_po_episode", "map_world", "KnownObject"]


# ----------------------------------------------------------------------------- the yardstick
from tidyplan.planners.base import Budget  # noqa: E402

#: The clairvoyant ordering run: an iterations budget, so the figure is the same on every machine.
CLAIRVOYANT_BUDGET = Budget(iterations=20000)
#: vi is tried for a proven optimum when ordering did not prove one and the instance is this small.
CLAIRVOYANT_VI_OBJECTS, CLAIRVOYANT_VI_CELLS = 6, 900
_CLAIRVOYANT: dict[str, tuple[float, bool, str]] = {}
_CLAIRVOYANT_LB: dict[str, Optional[float]] = {}


from tidyplan.model.dynamics import DETERMINISTIC as DETERMINISTIC_  # noqa: E402


def clairvoyant(sc: Scenario) -> tuple[float, bool, str]:
    """(t_total, proven optimal, method) of the true instance with every object known from the
    start and no noise: ordering (exact DP where it fits, else LNS at ``CLAIRVOYANT_BUDGET``), and
    vi on small instances where ordering proved nothing. Cached per instance in this process."""
    from tidyplan.errors import PlannerRefusedError
    from tidyplan.model.dynamics import DETERMINISTIC
    from tidyplan.model.mdp import CleanupMDP
    from tidyplan.model.simulate import simulate
    from tidyplan.planners.base import make_planner

    det = replace(sc, observe=None, dynamics=DETERMINISTIC, mc_episodes=1, mc_seed=0)
    key = scenario_hash(det)
    if key in _CLAIRVOYANT:
        return _CLAIRVOYANT[key]
    world = World.from_scenario(det)
    mdp = CleanupMDP(world)
    plan = make_planner("ordering").plan(mdp, CLAIRVOYANT_BUDGET)
    best = (simulate(world, plan.actions).t_total, bool(plan.optimal), "ordering")
    lb = plan.stats.get("lower_bound") if isinstance(plan.stats, dict) else None
    if not best[1] and world.n_objects <= CLAIRVOYANT_VI_OBJECTS and world.n_cells <= CLAIRVOYANT_VI_CELLS:
        try:
            p = make_planner("vi").plan(mdp, None)
            t = simulate(world, p.actions).t_total
            if p.optimal or t < best[0]:
                best = (min(t, best[0]), bool(p.optimal), "vi")
        except PlannerRefusedError:
            pass
    _CLAIRVOYANT[key] = best
    _CLAIRVOYANT_LB[key] = best[0] if best[1] else (None if lb is None else float(lb))
    return best


def clairvoyant_lower_bound(sc: Scenario) -> Optional[float]:
    """A certified lower bound of the clairvoyant optimum of ``sc`` (the optimum itself where it is
    proven, else ordering's certified bound; None without one): no policy that looks beats it."""
    clairvoyant(sc)
    det = replace(sc, observe=None, dynamics=DETERMINISTIC_, mc_episodes=1, mc_seed=0)
    return _CLAIRVOYANT_LB.get(scenario_hash(det))


def execute_observe(task, planner, budget, world: World, base: dict) -> Record:
    """The record of one planner on one ``observe:`` instance: ``mc_episodes`` PO episodes (one
    without noise; episode m draws from ``default_rng(mc_seed + m)``), with the clairvoyant
    figure and the regret. The first episode that fails (any ``Exception`` but a refusal) makes
    the record a failed one naming it; a refusal propagates to the runner."""
    from tidyplan.errors import PlannerRefusedError
    from tidyplan.planners.explore import observing_planners

    sc = world.scenario
    t0 = time.perf_counter()
    make = getattr(planner, "observing_controller", None)
    if not callable(make):
        return Record(**base, t_total=None, t_travel=None, t_handling=None, plan_s=0.0, optimal=False, valid=False,
                      refused=f"{task.label} cannot act under partial observability (observe:); use one of: "
                              f"{', '.join(observing_planners())}")
    eps, setup = [], []
    for m in range(sc.mc_episodes):
        try:
            t1 = time.perf_counter()
            ctl = make(map_world(sc), sc.observe, budget)  # the controller's setup (sight table) is planning
            setup.append(time.perf_counter() - t1)
            eps.append(run_po_episode(world, ctl, np.random.default_rng(sc.mc_seed + m), planner=task.label))
        except PlannerRefusedError:
            raise
        except Exception as exc:  # noqa: BLE001 - a failed episode is a record, never the end of a study
            return failed_record(base, exc, time.perf_counter() - t0, episode=m, episodes=sc.mc_episodes)
    c_t, c_opt, c_method = clairvoyant(sc)
    from tidyplan.model.po_bound import sweep_bound
    totals = [e.t_total for e in eps]
    mean = float(np.mean(totals))
    stats = {"po": {"episodes": len(eps), "t_totals": totals, "seen_fraction": float(np.mean([e.seen_fraction for e in eps])),
                    "replans": float(np.mean([e.replans for e in eps])), "n_actions": float(np.mean([e.n_actions for e in eps])),
                    "decide_s_max": float(max(e.decide_s_max for e in eps)), "setup_s": float(np.mean(setup)),
                    "clairvoyant_method": c_method, "clairvoyant_lb": clairvoyant_lower_bound(sc),
                    "observe": {"radius": sc.observe.radius, "occlusion": sc.observe.occlusion,
                                "count_known": sc.observe.count_known}}}
    if not sc.dynamics.deterministic:
        import dataclasses

        stats["mc"] = {"episodes": len(eps), "seed": sc.mc_seed, "t_totals": totals, "ci95": ci95(np.array(totals)),
                       "mean_deviations": float(np.mean([e.deviations for e in eps])),
                       "dynamics": dataclasses.asdict(sc.dynamics)}
    return Record(**base, t_total=mean, t_travel=float(np.mean([e.t_travel for e in eps])),
                  t_handling=float(np.mean([e.t_handling for e in eps])), plan_s=float(np.mean([e.plan_s + s for e, s in zip(eps, setup)])),
                  optimal=False, valid=True, n_actions=int(round(stats["po"]["n_actions"])), stats=stats,
                  clairvoyant=c_t, clairvoyant_optimal=c_opt and sc.dynamics.deterministic,
                  regret=mean / c_t - 1.0 if c_t > 0 else None, sweep_bound=sweep_bound(sc).t_total)


__all__ += ["clairvoyant", "clairvoyant_lower_bound", "execute_observe", "CLAIRVOYANT_BUDGET"]
