"""The controller behind ``frontier``, ``frontier_ordering`` and ``coverage`` (docs/observability.md).

It tidies the known objects with a fully observed planner (``greedy`` or ``ordering``) on the
*known* floor (known objects block, unseen cells are assumed free), and explores where more
must be seen: to the nearest frontier cell (a cell from which a wanted unseen cell is seen), or,
for ``coverage``, along a set of viewpoints that covers the floor. Every rule and tie is written
in docs/observability.md, so an episode is reproducible exactly.

Re-planning: the action queue is dropped when a new object becomes known, after a deviation
(noise), and when an exploration target no longer sees a wanted cell.
"""

from __future__ import annotations

import time
from typing import Optional

import numpy as np

from tidyplan.errors import PlannerRefusedError, StrandedError, TidyplanError
from tidyplan.model.actions import PICK0, PLACE
from tidyplan.model.mdp import CleanupMDP
from tidyplan.model.observe import Observe, SightTable, observable_cells
from tidyplan.model.paths import distance_field, moves_along, nearest_reach_cell, path_to, reachable_mask
from tidyplan.model.scenario import ObjectSpec, Scenario
from tidyplan.model.world import World
from tidyplan.planners.base import Budget


def _nearest(cands: np.ndarray, dist: np.ndarray, w: int, s_per_cell: float) -> int:
    """The candidate with least travel (seconds rounded to 1e-9); ties: smallest x, then y. -1 if none."""
    d = dist[cands]
    ok = np.isfinite(d)
    if not ok.any():
        return -1
    c = cands[ok]
    order = np.lexsort((c // w, c % w, np.round(d[ok] * s_per_cell, 9)))
    return int(c[order[0]])


def greedy_cover(table: SightTable, universe: np.ndarray, cands: np.ndarray, w: int) -> list[int]:
    """Greedy set cover: repeatedly the candidate seeing most uncovered cells (ties: smallest x,
    then y) until no candidate sees an uncovered one."""
    left = universe.copy()
    cands = np.asarray(cands, dtype=np.int64)
    key_x, key_y = cands % w, cands // w
    out: list[int] = []
    while left.any():
        g = table.gain(cands, left)
        best = int(g.max()) if len(g) else 0
        if best <= 0:
            break
        top = np.flatnonzero(g == best)
        j = top[np.lexsort((key_y[top], key_x[top]))[0]]
        c = int(cands[j])
        out.append(c)
        left[table.cells(c)] = False
    return out


def drop_stale(ctl, view, look_kind: str, explorer: "ExploreController") -> bool:
    """Clear the action queue of ``ctl`` (a controller with ``queue``, ``kind``, ``target`` and
    ``n_known``) where it went stale: ``view`` knows another number of objects (a new one may block
    the way; a carry is re-planned too), or the queue drives (kind ``look_kind``) to a target that
    no longer sees a cell ``explorer`` wants seen. True when something was seen since the last
    call (never on the first)."""
    news = False
    if view.n_known != ctl.n_known:
        news = ctl.n_known >= 0
        ctl.n_known = view.n_known
        ctl.queue.clear()
    if ctl.queue and ctl.kind == look_kind:
        if explorer.table.gain(np.array([ctl.target]), explorer._wanted(view))[0] == 0:
            ctl.queue.clear()
            news = True
    return news


def rest_budget(meter) -> Budget:
    """What is left of a decision's budget ``meter``, for the endgame ``ordering``: the seconds
    left (at least 1 ms, on the same clock), or the decision's iterations (1000 without any)."""
    bud = meter.budget
    if bud.seconds is not None:
        return Budget(seconds=max(1e-3, meter.remaining()), clock=bud.clock)
    return Budget(iterations=bud.iterations or 1000)


class ExploreController:
    """Tidy the known objects with ``tidy`` and explore by the frontier rule or a coverage sweep.

    ``explore_first``: sweep before tidying (``coverage``); otherwise tidy what is known and
    explore only when nothing known is left on the floor (``frontier``, ``frontier_ordering``)."""

    def __init__(self, map_world: World, observe: Observe, tidy, budget=None, *, coverage: bool = False,
                 name: str = ""):
        self.map = map_world
        self.observe = observe
        self.tidy = tidy
        self.budget = budget
        self.coverage = coverage
        self.name = name
        m = map_world
        self.table = SightTable(m.static_free, m.width, m.height, m.start, observe, reach=m.reach)
        self.observable = observable_cells(m.static_free, m.width, m.height, m.start, self.table)
        could = m.static_free.copy()
        could[m.start] = False
        self.could_hold = could  # SPEC 8 prior: an unseen object is never on a blocked cell or the start
        self.stand = np.flatnonzero(reachable_mask(m.static_free, m.width, m.height, m.start)).astype(np.int64)
        self.viewpoints: Optional[list[int]] = None
        self.queue: list[int] = []
        self.kind = ""
        self.target = -1
        self.n_known = -1
        self.replans = 0
        self.plan_s = 0.0
        self.explore_decisions = 0

    # -- the protocol ------------------------------------------------------------------------
    def notify(self, deviated: bool) -> None:
        if deviated:
            self.queue.clear()

    def act(self, view, budget=None) -> int:
        t0 = time.perf_counter()
        drop_stale(self, view, "explore", self)
        if not self.queue:
            self._decide(view, budget if budget is not None else self.budget)
        self.plan_s += time.perf_counter() - t0
        return self.queue.pop(0)

    # -- decisions ---------------------------------------------------------------------------
    def _wanted(self, view) -> np.ndarray:
        """Unseen cells still worth seeing: observable ones, and with count_known only those that
        could hold an object, and none once every object is known."""
        want = self.observable & ~view.seen
        if view.n_objects is not None:
            if view.n_known >= view.n_objects:
                return np.zeros_like(want)
            want &= self.could_hold
        return want

    def _enterable(self, view) -> np.ndarray:
        ent = self.map.static_free.copy()
        for o, st in zip(view.objects, view.status):
            if st == 0:
                ent[o.cell] = False
        return ent

    def _decide(self, view, budget) -> None:
        self.replans += 1
        if view.carried >= 0:
            self._carry(view)
            return
        wanted = self._wanted(view)
        need = bool(wanted.any())
        floor = [k for k in range(view.n_known) if view.status[k] == 0]
        if self.coverage and need and self._explore(view, wanted, sweep=True):
            return
        if floor and self._tidy(view, floor, budget):
            return
        if need and self._explore(view, wanted, sweep=self.coverage):
            return
        raise TidyplanError(f"{self.name}: nothing known can be tidied and nothing left to see is reachable "
                            f"(robot at {list(self.map.xy(view.cell))})")

    def place_leg_ok(self, view, k: int, ent: np.ndarray, dist: Optional[np.ndarray] = None) -> bool:
        """Can known object ``k`` be done once picked: a toss always; a place object when, lifted,
        it can be carried to its receptacle on the known floor (``ent``: the other known objects
        on the floor blocking, unseen cells free). ``dist``: the robot's field on ``ent``, if known
        (a receptacle already reached needs no flood: lifting only opens cells)."""
        o = view.objects[k]
        if o.toss:
            return True
        m = self.map
        rec = int(m.rec_cell[o.receptacle])
        if dist is not None and nearest_reach_cell(m, dist, rec, ent)[1] is not None:
            return True
        lifted = ent.copy()
        lifted[o.cell] = True
        comp = reachable_mask(lifted, m.width, m.height, view.cell)
        return bool(comp[m.reach_cells(rec, lifted)].any())

    def _carry(self, view) -> None:
        m = self.map
        ent = self._enterable(view)
        dist, parent = distance_field(ent, m.width, m.height, [view.cell])
        o = view.objects[view.carried]
        rec = int(m.rec_cell[o.receptacle])
        _, end = nearest_reach_cell(m, dist, rec, ent)
        if end is None:
            # the known floor only adds the unseen cells (as free) to the true one: no way here is none there
            raise StrandedError(
                f"{self.name}: stranded carrying known object {view.carried} (place, for "
                f"{m.scenario.receptacles[o.receptacle][0]!r}): objects seen after it was lifted block every way to "
                f"its receptacle (robot at {list(m.xy(view.cell))}), and it can only be put down there; "
                f"no policy can finish this episode")
        self.kind, self.queue = "carry", moves_along(path_to(parent, end), m.width) + [PLACE]

    def _tidy(self, view, floor: list[int], budget) -> bool:
        """Plan the known objects on the floor with the fully observed planner; False if it cannot."""
        m = self.map
        sc = m.scenario
        names = [r for r, _ in sc.receptacles]
        objs = tuple(ObjectSpec(m.xy(view.objects[k].cell), "toss" if view.objects[k].toss else "place",
                                names[view.objects[k].receptacle], f"known{k}") for k in floor)
        res = Scenario(width=sc.width, height=sc.height, start=m.xy(view.cell), receptacles=sc.receptacles,
                       objects=objs, obstacles=sc.obstacles, cell_m=sc.cell_m, v_peak=sc.v_peak, t_toss=sc.t_toss,
                       t_pick=sc.t_pick, reach=sc.reach, name=sc.name, episode=sc.episode, seed=sc.seed)
        try:
            plan = self.tidy.plan(CleanupMDP(World.from_scenario(res)), budget)
        except PlannerRefusedError:
            raise
        except TidyplanError:  # e.g. greedy: nothing known is reachable on the known floor yet
            return False
        self.kind = "tidy"
        self.queue = [a if a < PICK0 else PICK0 + floor[a - PICK0] for a in plan.actions.tolist()]
        return bool(self.queue)

    def _explore(self, view, wanted: np.ndarray, sweep: bool) -> bool:
        """Drive to the next viewpoint (``sweep``) or the nearest frontier cell; False if none is reachable."""
        m = self.map
        ent = self._enterable(view)
        dist, parent = distance_field(ent, m.width, m.height, [view.cell])
        target = -1
        if sweep:
            if self.viewpoints is None:
                self.viewpoints = greedy_cover(self.table, wanted, self.stand, m.width)
            gains = self.table.gain(np.array(self.viewpoints, dtype=np.int64), wanted)
            self.viewpoints = [c for c, g in zip(self.viewpoints, gains) if g > 0]
            cands = np.array([c for c in self.viewpoints if ent[c]], dtype=np.int64)
            target = _nearest(cands, dist, m.width, m.s_per_cell) if len(cands) else -1
        if target < 0:
            cands = self.stand[ent[self.stand]]
            cands = cands[self.table.gain(cands, wanted) > 0]
            target = _nearest(cands, dist, m.width, m.s_per_cell)
        if target < 0:
            return False
        self.explore_decisions += 1
        self.kind, self.target = "explore", target
        self.queue = moves_along(path_to(parent, target), m.width)
        return bool(self.queue)


__all__ = ["ExploreController", "drop_stale", "greedy_cover", "rest_budget"]
