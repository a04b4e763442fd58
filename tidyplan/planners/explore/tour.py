"""The controller behind ``tour``: tidy and look along one tour, re-planned on every sighting.

At each decision the known jobs on the floor and the episode's cover viewpoints that still see
a wanted cell (``coverage``'s greedy set cover, computed once) become the nodes of one open tour
from the robot (``tidyplan.planners.explore.tour_kernels``): a job is entered at its reach cell
nearest the robot and, for a place object, left from its receptacle's reach cell nearest that;
a viewpoint is its cell; legs are static (object-free) travel. The robot then does the tour's
first node: a job (drive, pick; a place object is carried on by the shared controller) or a look
(drive to the viewpoint). The queue is dropped as for the other baselines (a new object known,
a deviation, a look target that no longer sees a wanted cell). Once nothing is left to see, the
known objects are handed to ``ordering`` on the known floor.

Unlike ``coverage`` (sweep, then tidy) it interleaves, and unlike ``frontier`` it prices a place
object's trip to its receptacle and the looks still to come before taking the nearest job.
"""

from __future__ import annotations

import time
from typing import Optional

import numpy as np

from tidyplan.model.actions import PICK0
from tidyplan.model.paths import distance_field, moves_along, nearest_reach_cell, pairs_fit, path_to, static_pairs
from tidyplan.model.world import World
from tidyplan.planners.base import Budget
from tidyplan.planners.explore.controller import ExploreController, drop_stale, greedy_cover, rest_budget
from tidyplan.planners.explore.tour_kernels import FAR, improve_pass, nearest_order, tour_cost

#: Most static fields kept when the all-pairs table does not fit (float32, one per source cell) ...
FIELDS_KEPT = 2048
#: ... and at most this many bytes of them (2048 fields of a 1000x1000 floor would take 8 GB).
FIELDS_BYTES = 256 * 2**20
#: Improving moves per kernel call between budget checks.
CHUNK = 64


class StaticLegs:
    """Static (object-free) travel in cells between stand cells: the map's all-pairs table
    (``tidyplan.model.paths.static_pairs``) where it fits, else one Dijkstra field per source cell,
    the last ``FIELDS_KEPT`` kept (fewer where they would take more than ``FIELDS_BYTES``)."""

    def __init__(self, map_world: World, stand: np.ndarray):
        m = self.map = map_world
        self.row = np.full(m.n_cells, -1, dtype=np.int64)
        self.row[stand] = np.arange(len(stand))
        self.D = static_pairs(m.static_free, m.width, m.height, stand) if pairs_fit(len(stand)) else None
        self._fields: dict[int, np.ndarray] = {}
        self.kept = max(1, min(FIELDS_KEPT, FIELDS_BYTES // (4 * m.n_cells)))

    def matrix(self, sources: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """float64[len(sources), len(targets)] travel cells (``FAR`` where unreachable)."""
        if self.D is not None:
            out = self.D[np.ix_(self.row[sources], self.row[targets])].astype(np.float64)
        else:
            out = np.stack([self._field(int(s))[targets] for s in sources]).astype(np.float64)
        out[~np.isfinite(out)] = FAR
        return out

    def _field(self, cell: int) -> np.ndarray:
        hit = self._fields.get(cell)
        if hit is None:
            m = self.map
            if len(self._fields) >= self.kept:
                self._fields.pop(next(iter(self._fields)))
            hit = self._fields[cell] = distance_field(m.static_free, m.width, m.height, [cell])[0].astype(np.float32)
        return hit


class TourController:
    """One episode of ``tour`` (see the module docstring); ``tidy`` plans the endgame."""

    def __init__(self, map_world: World, observe, tidy, budget: Budget, name: str = "tour"):
        self.map = m = map_world
        self.budget = budget
        self.base = ExploreController(map_world, observe, tidy, budget, name=name)
        b = self.base
        self.legs = StaticLegs(m, b.stand)
        self.views = np.array(greedy_cover(b.table, b.observable & b.could_hold, b.stand, m.width), dtype=np.int64)
        self.rec_reach = [self._reach_cells(int(c)) for c in m.rec_cell]
        self.queue: list[int] = []
        self.kind = ""
        self.target = -1
        self.n_known = -1
        self.last: list[int] = []  # the last tour, as node keys (job id k >= 0, viewpoint -1 - cell)
        self.replans = 0
        self.tours = 0
        self.moves = 0
        self.plan_s = 0.0

    # -- the protocol ------------------------------------------------------------------------
    def notify(self, deviated: bool) -> None:
        if deviated:
            self.queue.clear()

    def act(self, view, budget: Optional[Budget] = None) -> int:
        t0 = time.perf_counter()
        meter = (budget if budget is not None else self.budget).start()
        drop_stale(self, view, "look", self.base)
        if not self.queue:
            self._decide(view, meter)
        self.plan_s += time.perf_counter() - t0
        return self.queue.pop(0)

    # -- decisions ---------------------------------------------------------------------------
    def _reach_cells(self, cell: int) -> np.ndarray:
        """Stand cells that reach ``cell`` (Chebyshev distance 1..reach)."""
        m = self.map
        x, y, r = cell % m.width, cell // m.width, m.reach
        xs, ys = np.meshgrid(np.arange(max(0, x - r), min(m.width, x + r + 1)),
                             np.arange(max(0, y - r), min(m.height, y + r + 1)))
        c = (ys * m.width + xs).ravel()
        return c[(c != cell) & (self.legs.row[c] >= 0)]

    def _decide(self, view, meter) -> None:
        b = self.base
        self.replans += 1
        if view.carried >= 0:
            b._carry(view)
            self.kind, self.queue = "carry", b.queue
            return
        wanted = b._wanted(view)
        floor = [k for k in range(view.n_known) if view.status[k] == 0]
        if wanted.any() and self._tour(view, wanted, floor, meter):
            return
        self.last = []
        rest = rest_budget(meter)
        if floor and b._tidy(view, floor, rest):
            self.kind, self.queue = "tidy", b.queue
            return
        b._decide(view, rest)  # the frontier rule (or its error when nothing can be done)
        self.kind = "look" if b.kind == "explore" else b.kind
        self.queue, self.target = b.queue, b.target

    def _nodes(self, view, wanted, floor, ent):
        """(keys, entry cells, exit cells) of the jobs on the floor and the live viewpoints
        (``ent``: the known floor's enterable cells)."""
        views = self.views[ent[self.views]]
        views = views[self.base.sees_wanted(view, views)] if len(views) else views
        keys, entry, exit_ = [], [], []
        here = np.array([view.cell], dtype=np.int64)
        for k in floor:
            o = view.objects[k]
            rc = self._reach_cells(int(o.cell))
            if not len(rc):
                continue
            e = int(rc[np.argmin(self.legs.matrix(here, rc)[0])])
            x = e
            if not o.toss:
                rr = self.rec_reach[o.receptacle]
                if not len(rr):
                    continue
                x = int(rr[np.argmin(self.legs.matrix(np.array([e]), rr)[0])])
            keys.append(k)
            entry.append(e)
            exit_.append(x)
        for v in views.tolist():
            keys.append(-1 - v)
            entry.append(v)
            exit_.append(v)
        return keys, np.array(entry, dtype=np.int64), np.array(exit_, dtype=np.int64)

    def _tour(self, view, wanted, floor, meter) -> bool:
        """Plan the tour and queue its first node; False when it has no node it can follow."""
        m = self.map
        ent = self.base._enterable(view)
        keys, entry, exit_ = self._nodes(view, wanted, floor, ent)
        n = len(keys)
        if n == 0:
            return False
        cost = np.empty((n + 1, n))  # row n: from the robot
        cost[:n] = self.legs.matrix(exit_, entry)
        cost[n] = self.legs.matrix(np.array([view.cell], dtype=np.int64), entry)[0]
        where = {key: i for i, key in enumerate(keys)}
        kept = [where[key] for key in self.last if key in where]
        old = set(kept)
        warm = np.array(kept + [i for i in range(n) if i not in old], dtype=np.int64)
        best, best_c = None, np.inf
        for order in (warm, nearest_order(cost, n)):
            while True:
                done = int(improve_pass(cost, order, n, CHUNK))
                meter.tick(max(done, 1))
                self.moves += done
                if done < CHUNK or meter.exhausted():
                    break
            c = tour_cost(cost, order, n)
            if c < best_c - 1e-9:
                best, best_c = order, c
            if meter.exhausted():
                break
        self.tours += 1
        self.last = [keys[i] for i in best]
        dist, parent = distance_field(ent, m.width, m.height, [view.cell])
        safe = set(self.base.safe_jobs(view, floor, ent))  # a place object the unseen objects could strand waits
        for i in best:  # the first node the known floor lets the robot do now (a place job: and finish)
            key = keys[i]
            if key >= 0:
                _, end = nearest_reach_cell(m, dist, int(view.objects[key].cell), ent)
                if end is not None and key in safe and self.base.place_leg_ok(view, key, ent, dist):
                    self.kind, self.queue = "job", moves_along(path_to(parent, end), m.width) + [PICK0 + key]
                    return True
            elif np.isfinite(dist[-1 - key]) and -1 - key != view.cell:
                self.kind, self.target = "look", -1 - key
                self.queue = moves_along(path_to(parent, -1 - key), m.width)
                return True
        return False


__all__ = ["StaticLegs", "TourController"]
