"""A certified lower bound on a fleet's makespan and t_sum (SPEC 9, issue 21 item 6).

Collisions are ignored and objects do not block (the static floor: only obstacles and
receptacles do), so every distance is at most the one any real plan drives and the bound holds
under ``avoid`` and ``ignore`` alike. Three relaxations, the bound is the largest:

- **longest job**: object ``i`` is done no sooner than the quickest robot's drive from its start
  to a cell reaching ``i`` (+ the carry on to a cell reaching its receptacle, for a place object)
  plus ``i``'s own handling;
- **rooted path forest**: the robots' walks together visit a cell reaching every object and every
  receptacle that takes a place object; the union is a forest rooted at the starts, so its length
  is at least the minimum spanning tree over {starts (one root)} + those terminals, with edges the
  set-to-set static distances. Every robot's work up to its last completion is its travel plus its
  handling, so ``k * makespan >= MST * s_min + t_handling``;
- **capacity**: place object ``i`` is carried at least the distance between its reaching cells
  and its receptacle's; a step carries at most ``capacity`` objects at once, so the travel is at
  least ``sum(carry) / max capacity``: ``k * makespan >= carry / c_max * s_min + t_handling``.

For ``objective: sum`` the same work is not divided by ``k`` (the sum of the robots' finish times
is at least the work of all of them, and at least the longest job).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tidyplan.fleet.world import FleetWorld
from tidyplan.model.paths import distance_field


@dataclass(frozen=True)
class FleetBound:
    """Lower bounds (s) on the makespan and on t_sum, and each relaxation's value for the makespan."""

    makespan: float
    t_sum: float
    longest_job: float
    forest: float
    capacity: float

    def for_objective(self, objective: str) -> float:
        """The bound on the record's ``t_total`` (``makespan`` or ``sum``)."""
        return self.t_sum if objective == "sum" else self.makespan

    @property
    def method(self) -> str:
        parts = {"longest job": self.longest_job, "path forest / k": self.forest, "capacity / k": self.capacity}
        return "fleet bound (" + max(parts, key=parts.get) + ", static floor, collisions relaxed)"


@dataclass(frozen=True)
class StaticTables:
    """Set-to-set static distances (cells) between the robots' starts, the cells reaching each
    object (``o``) and the cells reaching each receptacle (``m``): ``start_obj[k, n]``,
    ``obj_obj[n, n]``, ``obj_rec[n, M]``, ``rec_obj[M, n]``, ``rec_rec[M, M]``, ``start_rec[k, M]``;
    ``job[k, n]`` the cells of robot r's drive to reach object i and on to reach its receptacle."""

    start_obj: np.ndarray
    obj_obj: np.ndarray
    obj_rec: np.ndarray
    rec_obj: np.ndarray
    rec_rec: np.ndarray
    start_rec: np.ndarray
    job: np.ndarray


def static_tables(fw: FleetWorld) -> StaticTables:
    """The ``StaticTables`` of ``fw``: one Dijkstra field per start, object and receptacle on the
    static floor, reach sets of the widest reach (a superset of every robot's)."""
    world = fw.world
    w, h, n, k = world.width, world.height, fw.n_objects, fw.n_robots
    free = world.static_free
    wide = fw.robot_world(int(np.argmax(fw.reach)))
    obj_sets = [wide.reach_cells(int(c), free) for c in world.obj_cell]
    rec_sets = [wide.reach_cells(int(c), free) for c in world.rec_cell]

    def field(cells) -> np.ndarray:
        return distance_field(free, w, h, np.asarray(cells, dtype=np.int64))[0]

    def table(fields, sets) -> np.ndarray:
        return np.array([[float(np.min(f[s])) if len(s) else math.inf for s in sets] for f in fields]).reshape(
            len(fields), len(sets))

    of, rf, sf = [field(s) for s in obj_sets], [field(s) for s in rec_sets], [field([c]) for c in fw.starts]
    job = np.zeros((k, n))
    for i in range(n):
        via = 0.0 if world.obj_toss[i] else rf[int(world.obj_rec[i])][obj_sets[i]]
        for r in range(k):
            job[r, i] = float(np.min(sf[r][obj_sets[i]] + via))
    return StaticTables(start_obj=table(sf, obj_sets), obj_obj=table(of, obj_sets), obj_rec=table(of, rec_sets),
                        rec_obj=table(rf, obj_sets), rec_rec=table(rf, rec_sets), start_rec=table(sf, rec_sets),
                        job=job)


def fleet_lower_bound(fw: FleetWorld, tables: StaticTables | None = None) -> FleetBound:
    """The bound of this module's docstring on ``fw`` (static distances; valid for both collision modes)."""
    world = fw.world
    n, k = fw.n_objects, fw.n_robots
    if n == 0:
        return FleetBound(0.0, 0.0, 0.0, 0.0, 0.0)
    tab = tables if tables is not None else static_tables(fw)
    place = np.flatnonzero(~world.obj_toss)
    recs = sorted({int(world.obj_rec[i]) for i in place})
    handling = np.where(world.obj_toss, world.t_toss, 2 * world.t_pick)
    s_min = float(fw.s_per_cell.min())
    longest = float(np.max(np.min(tab.job * fw.s_per_cell[:, None], axis=0) + handling))
    carry = np.array([tab.obj_rec[i, int(world.obj_rec[i])] for i in place])

    # terminals: every object, then every receptacle that takes a place object
    root = np.concatenate([tab.start_obj.min(axis=0), tab.start_rec[:, recs].min(axis=0)])
    edges = np.block([[tab.obj_obj, tab.obj_rec[:, recs]], [tab.rec_obj[recs, :], tab.rec_rec[np.ix_(recs, recs)]]])
    mst = _prim(root, edges)
    work = mst * s_min + world.t_handling
    carried = float(carry.sum()) / int(fw.capacity.max()) * s_min + world.t_handling
    forest, capacity = work / k, carried / k
    return FleetBound(makespan=max(longest, forest, capacity), t_sum=max(longest, work, carried),
                      longest_job=longest, forest=forest, capacity=capacity)


def _prim(root: np.ndarray, edges: np.ndarray) -> float:
    """The minimum spanning tree's length over a root (edges ``root``) and terminals (``edges``)."""
    best = root.astype(float).copy()
    todo = np.ones(len(best), dtype=bool)
    total = 0.0
    for _ in range(len(best)):
        j = int(np.argmin(np.where(todo, best, np.inf)))
        total += float(best[j])
        todo[j] = False
        best = np.minimum(best, edges[j])
    return total
