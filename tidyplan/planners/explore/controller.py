"""The controller behind ``frontier``, ``frontier_ordering`` and ``coverage`` (docs/observability.md).

It tidies the known objects with a fully observed planner (``greedy`` or ``ordering``) on the
*known* floor (known objects block, unseen cells are assumed free), and explores where more
must be seen: to the nearest frontier cell (a cell from which a wanted unseen cell is seen), or,
for ``coverage``, along a set of viewpoints that covers the floor. Every rule and tie is written
in docs/observability.md, so an episode is reproducible exactly.

Re-planning: the action queue is dropped when a new object becomes known, after a deviation
(noise), and when an exploration target no longer sees a wanted cell.

At scale (issue 25) nothing is recomputed per decision that a new observation did not change:
per stand cell the number of wanted cells its sight holds is kept (``SightCounts``, lowered for
the cells each view shows first), and the nearest frontier cell is found by a Dijkstra stopped as
soon as the tie rule is decided (``_nearest_frontier``), with the same target and path as one
full field and every stand cell scored.
"""

from __future__ import annotations

import time
from typing import Optional

import numba as nb
import numpy as np

from tidyplan.errors import PlannerRefusedError, StrandedError, TidyplanError
from tidyplan.model.belief import ParticleBelief
from tidyplan.model.actions import PICK0, PLACE
from tidyplan.model.mdp import CleanupMDP
from tidyplan.model.limits import human_bytes, memory_limit
from tidyplan.model.observe import LAZY_BYTES, Observe, SightCounts, SightTable, map_sight
from tidyplan.model.paths import (dial, distance_field, make_work, moves_along, nearest_reach_cell, octile, path_to,
                                  reachable_mask, reset)
from tidyplan.model.scenario import ObjectSpec, Scenario
from tidyplan.model.world import World
from tidyplan.planners.base import Budget
from tidyplan.planners.explore.ways import ways_between


#: Chebyshev distance around the robot where the frontier search looks for its first frontier
#: cell (an upper bound of the nearest one's travel; none there: every frontier cell is asked).
FRONTIER_PROBE = 16.0
#: Bytes per floor cell of one observing episode beyond its sight table: the judge's truth and map
#: Worlds and arrays (seen mask, order, first-seen step, observable, live grid) and the
#: controller's (sight counts, stand cells, masks, its Dijkstra workspace, the known floor and one
#: distance field with parents), plus a re-plan's World and fields on the known floor.
PO_BYTES_PER_CELL = 320
#: The tidy step lifts a place object only when the unseen objects cannot close every way to its
#: receptacle, or fill the smallest cut at most at this chance (``place_leg_sure``; pomcp's
#: ``strand_risk`` default): issue 23, the strandings of frontier and tour on small homes.
STRAND_RISK = 0.01


def po_memory_problem(map_world: World, table: SightTable) -> Optional[str]:
    """None if an observing episode on this floor fits the project's memory guard, else why not."""
    m = map_world
    sight = table.estimate_bytes if table.precomputed else LAZY_BYTES
    need, limit = m.n_cells * PO_BYTES_PER_CELL + sight, memory_limit()
    if need <= limit:
        return None
    side = int((max(1, limit - sight) / PO_BYTES_PER_CELL) ** 0.5)
    return (f"an observe: episode on a {m.width}x{m.height} floor needs about {human_bytes(need)} (its arrays, "
            f"{PO_BYTES_PER_CELL} bytes per cell, and the sight table), over the limit of {human_bytes(limit)} "
            f"(tidyplan.model.limits.MAX_MODEL_BYTES, or the memory available); use a smaller grid.size (at most "
            f"about {side}x{side})")


@nb.njit(cache=True)
def frontier_near(stand_mask, ent, count, w, h, p, d):
    """The frontier cells (stand cells enterable in ``ent`` whose sight count is positive) within
    octile distance ``d`` of cell ``p`` (a lower bound of travel), ascending; only the square of
    side ``2 d + 1`` around ``p`` is looked at (``d`` >= width + height: every one of them)."""
    r = int(d)
    px = p % w
    py = p // w
    x0, x1 = max(0, px - r), min(w - 1, px + r)
    y0, y1 = max(0, py - r), min(h - 1, py + r)
    out = np.empty((x1 - x0 + 1) * (y1 - y0 + 1), dtype=np.int64)
    k = 0
    for y in range(y0, y1 + 1):
        for x in range(x0, x1 + 1):
            c = y * w + x
            if stand_mask[c] and ent[c] and count[c] > 0 and octile(w, c, p) <= d:
                out[k] = c
                k += 1
    return out[:k]


def _nearest(cands: np.ndarray, dist: np.ndarray, w: int, s_per_cell: float) -> int:
    """The candidate with least travel (seconds rounded to 1e-9); ties: smallest x, then y. -1 if none."""
    return _nearest_of(cands, dist[cands], w, s_per_cell)


def _nearest_of(cands: np.ndarray, d: np.ndarray, w: int, s_per_cell: float) -> int:
    """``_nearest`` with ``d[i]`` the travel to ``cands[i]`` (inf: not reached)."""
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
        if not explorer.sees_wanted(view, np.array([ctl.target], dtype=np.int64))[0]:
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
                 name: str = "", strand_risk: float = STRAND_RISK):
        self.map = map_world
        self.strand_risk = strand_risk
        self.observe = observe
        self.tidy = tidy
        self.budget = budget
        self.coverage = coverage
        self.name = name
        m = map_world
        self.table, self.observable = map_sight(m.static_free, m.width, m.height, m.start, observe, m.reach)
        problem = po_memory_problem(m, self.table)
        if problem:
            raise PlannerRefusedError(f"{name or 'planner'}: {problem}")
        could = m.static_free.copy()
        could[m.start] = False
        self.could_hold = could  # SPEC 8 prior: an unseen object is never on a blocked cell or the start
        self.stand_mask = reachable_mask(m.static_free, m.width, m.height, m.start)
        self.stand = np.flatnonzero(self.stand_mask).astype(np.int64)
        # the wanted cells before anything is seen (``_wanted`` less the seen mask), and their sight
        # counts, kept as cells get seen (``_sync``)
        self.want_base = self.observable & could if observe.count_known else self.observable.copy()
        self.counts: Optional[SightCounts] = None
        self._synced = 0
        self._seen = np.zeros(m.n_cells, dtype=np.bool_)
        self._work = None  # the Dijkstra workspace of the frontier search
        self.n_wanted = 0
        self._ent_key, self._ent = None, None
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

    def _sync(self, view) -> SightCounts:
        """The sight counts of the wanted cells as of ``view``: only the cells seen since the last
        call leave the wanted set (taken from ``view.seen_order``, else from the seen mask)."""
        if self.counts is None:
            wanted = self.want_base & ~view.seen
            self.counts = SightCounts(self.table, wanted)
            self.n_wanted = int(wanted.sum())
            self._seen[:] = view.seen
            self._synced = len(view.seen_order) if view.seen_order is not None else -1
            return self.counts
        if view.seen_order is not None and self._synced >= 0:
            new = view.seen_order[self._synced:]
            self._synced = len(view.seen_order)
        else:
            new = np.flatnonzero(view.seen & ~self._seen)
            self._synced = -1
        self._seen[new] = True
        drop = new[self.want_base[new]]
        self.counts.drop(drop)
        self.n_wanted -= len(drop)
        return self.counts

    def sees_wanted(self, view, cells: np.ndarray) -> np.ndarray:
        """bool[len(cells)]: does each stand cell's sight hold a wanted cell (``_wanted``)? The same
        as ``table.gain(cells, self._wanted(view)) > 0``, from the kept counts."""
        counts = self._sync(view)
        if view.n_objects is not None and view.n_known >= view.n_objects:
            return np.zeros(len(cells), dtype=np.bool_)
        return counts.count[cells] > 0

    def _nearest_frontier(self, view, ent: np.ndarray) -> tuple[int, list]:
        """The nearest frontier cell on the known floor ``ent`` and the path there (the one the
        field of ``distance_field`` gives, searched only as far as needed), or (-1, []). Frontier
        cells: stand cells enterable on ``ent`` whose sight holds a wanted cell. The search is the one Dijkstra kernel (``paths.dial``, whose settled cells and their
        parents are final, so a search stopped early holds the full field's parents there): first
        to the first frontier cell settled (distance d1, at least the nearest one's), then on until
        every frontier cell within octile distance d1 of the robot (a lower bound of travel, so the
        nearest and its ties are among them) is settled; they are ranked by ``_nearest``."""
        m = self.map
        counts = self._sync(view)
        if view.n_objects is not None and view.n_known >= view.n_objects:
            return -1, []  # nothing is wanted
        if self._work is None:
            self._work = make_work(m.n_cells)
        dist, settled, is_port, parent, lastb, touched, buckets = self._work
        src, zero = np.array([view.cell], dtype=np.int64), np.zeros(1)
        d1 = np.inf
        # a first frontier cell, to bound the search: among those near the robot, else among all
        # (one kernel for both, so the rare second search compiles nothing new inside a timed decision)
        for probe in (FRONTIER_PROBE, float(m.width + m.height)):
            cands = frontier_near(self.stand_mask, ent, counts.count, m.width, m.height, view.cell, probe)
            if not len(cands):
                continue
            out = np.empty(len(cands))
            nt = dial(ent, m.width, m.height, src, zero, 1, cands, len(cands), out, dist, settled, is_port, parent,
                      lastb, touched, buckets, None, True)
            reset(dist, settled, parent, lastb, touched, nt)
            if np.isfinite(out).any():
                d1 = float(out[np.isfinite(out)].min())
                break
        if d1 == np.inf:
            return -1, []
        near = frontier_near(self.stand_mask, ent, counts.count, m.width, m.height, view.cell, d1 + 1e-3)
        out = np.empty(len(near))
        nt = dial(ent, m.width, m.height, src, zero, 1, near, len(near), out, dist, settled, is_port, parent, lastb,
                  touched, buckets, None, False)
        best = _nearest_of(near, out, m.width, m.s_per_cell)  # out: inf where a port was not settled
        path = path_to(parent, best) if best >= 0 else []
        reset(dist, settled, parent, lastb, touched, nt)
        return best, path

    def _enterable(self, view) -> np.ndarray:
        """The known floor: the map with the known objects on the floor blocking; kept while they
        stay where they are (shared: callers copy before changing it; a read-only flag would make
        every kernel taking it compile a second time)."""
        key = tuple(o.cell for o, st in zip(view.objects, view.status) if st == 0)
        if key != self._ent_key:
            ent = self.map.static_free.copy()
            ent[list(key)] = False
            self._ent_key, self._ent = key, ent
        return self._ent

    def wants_any(self, view) -> bool:
        """``self._wanted(view).any()``, from the kept counts."""
        self._sync(view)
        if view.n_objects is not None and view.n_known >= view.n_objects:
            return False
        return self.n_wanted > 0

    def _decide(self, view, budget) -> None:
        self.replans += 1
        if view.carried >= 0:
            self._carry(view)
            return
        need = self.wants_any(view)
        floor = [k for k in range(view.n_known) if view.status[k] == 0]
        if self.coverage and need and self._explore(view, None, sweep=True):
            return
        if floor and self._tidy(view, floor, budget):
            return
        if need and self._explore(view, None, sweep=self.coverage):
            return
        if floor and self._tidy(view, floor, budget, safe=False):  # nothing safe is left: lift at the risk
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

    def place_leg_sure(self, view, k: int, ent: np.ndarray, n_unseen: int, risk: float = 0.0) -> bool:
        """May known object ``k`` be lifted: can it then be carried to its receptacle whatever the
        ``n_unseen`` objects not seen yet turn out to be (or nearly so)? A toss always. A place
        object when its cell has ``n_unseen + 1`` ways on the known floor ``ent`` to the
        receptacle's reach cells that share no unseen cell that could hold an object
        (``ways.disjoint_ways``): each unseen object closes at most one, so nothing seen later can
        strand it. With fewer, ``f`` such ways (the smallest cut of unseen cells has ``f`` cells),
        the chance that the unseen objects, uniform on the ``N`` unseen cells that could hold one,
        fill one such cut is ``prod_i<f (n_unseen - i) / (N - i)``; the lift is allowed where that
        is at most ``risk`` (0: never; one cut's chance, so an estimate, not a bound). Lifting
        without either may strand the episode: it can only be put down at its receptacle."""
        o = view.objects[k]
        if o.toss:
            return True
        m = self.map
        floor = ent.copy()
        floor[o.cell] = True
        sinks = m.reach_cells(int(m.rec_cell[o.receptacle]), floor)
        if not len(sinks):
            return False
        risky = self.could_hold & ~view.seen  # where an unseen object may lie
        f = ways_between(floor, risky, m.width, m.height, int(o.cell), sinks, int(n_unseen) + 1)
        if f > n_unseen:
            return True
        if f == 0 or risk <= 0:
            return False
        n, chance = int(risky.sum()), 1.0
        for i in range(f):
            chance *= (n_unseen - i) / max(n - i, 1)
        return chance <= risk

    def n_unseen(self, view) -> int:
        """Objects not seen yet that a later sighting could still show: none when nothing is
        wanted, else the known count's rest (``view.n_objects``) or the belief's estimate."""
        if not self.wants_any(view):
            return 0
        return ParticleBelief.from_view(self.could_hold, view.seen, view.objects, view.n_objects, 1).n_unseen

    def safe_jobs(self, view, floor: list[int], ent: Optional[np.ndarray] = None) -> list[int]:
        """The known objects of ``floor`` that may be lifted now (``place_leg_sure`` at
        ``strand_risk``, on the known floor ``ent``) that the robot can reach now: every toss, and
        the place objects whose way to the receptacle the unseen objects cannot close (or only at
        a small chance). With nothing left unseen, all of ``floor``: the fully observed planner
        orders them (one lift may open another's way), as it would on the full floor."""
        u = self.n_unseen(view)
        if u == 0:
            return list(floor)
        m = self.map
        ent = self._enterable(view) if ent is None else ent
        here = reachable_mask(ent, m.width, m.height, view.cell)
        return [k for k in floor if here[m.reach_cells(int(view.objects[k].cell), ent)].any()
                and self.place_leg_sure(view, k, ent, u, self.strand_risk)]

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

    def _tidy(self, view, floor: list[int], budget, safe: bool = True) -> bool:
        """Plan the known objects on the floor with the fully observed planner; False if it cannot.
        ``safe``: only those ``safe_jobs`` allows (the others stay on the floor as obstacles), so a
        place object that the unseen objects could strand waits until more is seen."""
        m = self.map
        sc = m.scenario
        held: list[int] = []
        if safe:
            ok = set(self.safe_jobs(view, floor))
            held = [k for k in floor if k not in ok]
            floor = [k for k in floor if k in ok]
            if not floor:
                return False
        names = [r for r, _ in sc.receptacles]
        objs = tuple(ObjectSpec(m.xy(view.objects[k].cell), "toss" if view.objects[k].toss else "place",
                                names[view.objects[k].receptacle], f"known{k}") for k in floor)
        res = Scenario(width=sc.width, height=sc.height, start=m.xy(view.cell), receptacles=sc.receptacles,
                       objects=objs, obstacles=tuple(sc.obstacles) + tuple(m.xy(view.objects[k].cell) for k in held),
                       cell_m=sc.cell_m, v_peak=sc.v_peak, t_toss=sc.t_toss,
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

    def _explore(self, view, wanted: Optional[np.ndarray], sweep: bool) -> bool:
        """Drive to the next viewpoint (``sweep``; ``wanted``: ``_wanted(view)``, computed if None)
        or the nearest frontier cell; False if none is reachable."""
        m = self.map
        ent = self._enterable(view)
        target = -1
        if sweep:
            wanted = self._wanted(view) if wanted is None else wanted
            dist, parent = distance_field(ent, m.width, m.height, [view.cell])
            if self.viewpoints is None:
                self.viewpoints = greedy_cover(self.table, wanted, self.stand, m.width)
            gains = self.table.gain(np.array(self.viewpoints, dtype=np.int64), wanted)
            self.viewpoints = [c for c, g in zip(self.viewpoints, gains) if g > 0]
            cands = np.array([c for c in self.viewpoints if ent[c]], dtype=np.int64)
            target = _nearest(cands, dist, m.width, m.s_per_cell) if len(cands) else -1
            path = path_to(parent, target) if target >= 0 else []
        if target < 0:
            target, path = self._nearest_frontier(view, ent)
        if target < 0:
            return False
        self.explore_decisions += 1
        self.kind, self.target = "explore", target
        self.queue = moves_along(path, m.width)
        return bool(self.queue)


__all__ = ["ExploreController", "drop_stale", "greedy_cover", "rest_budget", "po_memory_problem", "PO_BYTES_PER_CELL",
           "STRAND_RISK"]
