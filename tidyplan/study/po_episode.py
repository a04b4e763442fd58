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

from tidyplan.errors import InvalidPlanError
from tidyplan.model.actions import PICK0, action_name
from tidyplan.model.dynamics import sample_step
from tidyplan.model.observe import Knowledge, KnownObject, Observe, SightTable, observable_cells
from tidyplan.model.paths import SQRT2
from tidyplan.model.scenario import Scenario
from tidyplan.model.simulate import _REASONS
from tidyplan.model.world import World


def map_world(sc: Scenario) -> World:
    """The static map a controller may know: grid, obstacles, receptacles, start; no objects."""
    return World.from_scenario(replace(sc, objects=(), observe=None, dynamics=sc.dynamics, mc_episodes=1))


@dataclass
class POView:
    """What a controller sees under partial observability.

    ``objects[k]`` is known object ``k`` (``KnownObject``: cell, toss, receptacle index) and
    ``status[k]`` its state (0 floor, 1 carried, 2 done); ``carried`` is a known id or -1;
    ``seen`` is the seen mask (bool[C], read-only); ``n_objects`` the object count when
    ``count_known``, else None. ``map`` is the object-free World."""

    map: World
    observe: Observe
    cell: int
    carried: int
    seen: np.ndarray
    objects: list
    status: np.ndarray
    n_objects: Optional[int]
    step: int = 0

    @property
    def n_known(self) -> int:
        return len(self.objects)


@dataclass
class POEpisodeResult:
    """One episode under partial observability (times replayed here, in seconds)."""

    t_total: float
    t_travel: float
    t_handling: float
    n_actions: int
    deviations: int
    replans: int
    plan_s: float
    seen_fraction: float
    decide_s_max: float
    path: list = field(repr=False, default_factory=list)


class Judge:
    """The truth of one episode and the robot's knowledge of it (used by ``run_po_episode``)."""

    def __init__(self, world: World, observe: Optional[Observe] = None):
        sc = world.scenario
        self.world = world
        self.observe = observe or sc.observe
        if self.observe is None:
            raise ValueError("run_po_episode needs a scenario with observe: (or an Observe)")
        self.map = map_world(sc)
        self.table = SightTable(world.static_free, world.width, world.height, world.start, self.observe)
        self.observable = observable_cells(world.static_free, world.width, world.height, world.start, self.table)
        self.know = Knowledge(world.n_cells)
        self.obj_at = world.obj_at.copy()
        self.obj_cell = world.obj_cell.copy()
        self.status = np.zeros(world.n_objects, dtype=np.int8)
        self.free = world.enterable()
        self.cell, self.carried = int(world.start), -1
        self.see()

    def see(self) -> int:
        w = self.world
        return self.know.see(self.table.cells(self.cell), self.obj_at, w.obj_toss, w.obj_rec)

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
        return POView(self.map, self.observe, self.cell, -1 if carried is None else carried, seen, list(know.objects),
                      st, self.world.n_objects if self.observe.count_known else None, step)


def run_po_episode(world: World, controller, rng: np.random.Generator, *, planner: str = "",
                   observe: Optional[Observe] = None, max_actions: Optional[int] = None) -> POEpisodeResult:
    """Run ``controller`` on ``world`` (the truth) under its ``observe:`` and ``dynamics:``."""
    w = world
    dyn = w.scenario.dynamics.as_array()
    j = Judge(w, observe)
    n = w.n_objects
    cap = max_actions or 20 * w.n_cells * (n + 1) + 1000
    orth = diag = deviations = 0
    handling = 0.0
    path = [j.cell]
    k = 0
    t_plan0 = getattr(controller, "plan_s", 0.0)
    wall = worst = 0.0
    while not j.done():
        if k >= cap:
            raise InvalidPlanError(k, "-", f"episode not finished after {cap} actions", planner)
        t0 = time.perf_counter()
        a = int(controller.act(j.view(k)))
        dt = time.perf_counter() - t0
        wall += dt
        worst = max(worst, dt)
        a_true = a
        if a >= PICK0:
            kid = a - PICK0
            if kid >= j.know.n_known:
                raise InvalidPlanError(k, action_name(a), f"pick of an object not yet seen (known ids: 0..{j.know.n_known - 1}; "
                                                          f"robot at {list(w.xy(j.cell))})", planner)
            a_true = PICK0 + j.know.truth_of[kid]
        u1, u2 = rng.random(2)
        i = a_true - PICK0
        before = int(j.obj_cell[i]) if i >= 0 else -1
        new_cell, new_carried, sec, deviated, code = sample_step(
            j.free, j.obj_cell, w.obj_toss, w.obj_rec, w.rec_cell, j.status, w.width, w.height, w.reach,
            w.s_per_cell, w.t_toss, w.t_pick, dyn, j.cell, j.carried, a_true, u1, u2)
        if code > 0:
            raise InvalidPlanError(k, action_name(a), _REASONS.get(int(code), "illegal action")
                                   + f" (robot at {list(w.xy(j.cell))})", planner)
        if a < 8:
            dx = abs(new_cell % w.width - j.cell % w.width)
            dy = abs(new_cell // w.width - j.cell // w.width)
            if dx and dy:
                diag += 1
            else:
                orth += 1
            path.append(int(new_cell))
        else:
            handling += sec
        if i >= 0:
            if j.status[i] != 0 or j.obj_cell[i] != before:
                j.obj_at[before] = -1
            if j.status[i] == 0 and j.obj_cell[i] != before:  # a missed toss: it landed elsewhere
                j.obj_at[int(j.obj_cell[i])] = i
                j.know.moved(i, int(j.obj_cell[i]))
        j.cell, j.carried = int(new_cell), int(new_carried)
        j.see()
        deviations += bool(deviated)
        notify = getattr(controller, "notify", None)
        if notify:
            notify(bool(deviated))
        k += 1
    t_travel = w.s_per_cell * (orth + diag * SQRT2)
    plan_s = getattr(controller, "plan_s", None)
    plan_s = (plan_s - t_plan0) if plan_s is not None else wall
    seen_frac = float(j.know.seen[j.observable].mean()) if j.observable.any() else 1.0
    return POEpisodeResult(t_travel + handling, t_travel, handling, k, deviations, getattr(controller, "replans", 0),
                           plan_s, seen_frac, worst, path)


__all__ = ["POView", "POEpisodeResult", "Judge", "run_po_episode", "map_world", "KnownObject"]
