"""A certified lower bound on a fleet's makespan and t_sum (SPEC 9, issue 21 item 6).

Collisions are ignored and objects do not block (the static floor: only obstacles and
receptacles do), so every distance is at most the one any real plan drives and the bound holds
under ``avoid`` and ``ignore`` alike. Five relaxations, the bound is the largest:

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
  least ``sum(carry) / max capacity``: ``k * makespan >= carry / c_max * s_min + t_handling``;
- **routes** (an assignment LP, ``route_lp``): read every robot's walk as its picks in time order.
  Between two consecutive picks ``i -> j`` it drives either directly (at least the set-to-set
  distance) or via a receptacle (at least ``i``'s way to some receptacle plus that receptacle's way
  to ``j``: the way back that the terms above never count); after its last pick it stops (a toss
  only: a place object must still be delivered) or drives to a receptacle; its first pick comes
  from its start. So every object has one predecessor and one successor, each start at most one
  successor, and a run of direct steps holds at most ``c_max`` place picks (the basket), so at
  least ``ceil(n_place / c_max)`` steps go via a receptacle (with ``c_max = 1`` every step out of a
  place pick does, so the step in is priced through the cell the pick is made from). The LP's optimum (subtours allowed) is at most the cells of any plan's walks:
  ``k * makespan >= LP * s_min + t_handling``. Solved above ``ROUTE_LP_MAX_OBJECTS`` objects it
  would be large: the term is then left out (0). With baskets above one (up to
  ``CARRIED_LOAD_MAX_OBJECTS`` objects) the LP also carries the load: per receptacle a flow of its
  objects from their picks to its visits along the arcs, at most ``c_max`` times each arc's use
  (and each flow at most ``c_max`` on an arc, not 1: a walk may carry several objects of one
  receptacle along one arc), and (``tidyplan.fleet.bound_levels``, up to ``LEVELS_MAX_OBJECTS``)
  how full the basket is on every arc: a place pick raises the level by one, a visit lowers it by
  what it delivers, walks start and end empty, and the flows on an arc equal its level's load.
  Above that size, cuts (``tidyplan.fleet.bound_cuts``: connectivity,
  rounded capacity, delivery) are added for ``CUT_ROUNDS`` rounds instead;
- **two jobs** (``tidyplan.fleet.bound_pairs``): among any ``k + 1`` objects one robot does two,
  so the makespan is at least the least time one robot completes some pair of a chosen set.

For ``objective: sum`` the same work is not divided by ``k`` (the sum of the robots' finish times
is at least the work of all of them, and at least the longest job).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tidyplan.fleet.bound_pairs import two_jobs_bound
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
    routes: float = 0.0
    two_jobs: float = 0.0

    def for_objective(self, objective: str) -> float:
        """The bound on the record's ``t_total`` (``makespan`` or ``sum``)."""
        return self.t_sum if objective == "sum" else self.makespan

    @property
    def method(self) -> str:
        parts = {"longest job": self.longest_job, "path forest / k": self.forest, "capacity / k": self.capacity,
                 "route LP / k": self.routes, "two jobs of one robot": self.two_jobs}
        top = max(parts.values())  # ties (within the LP's tolerance) go to the first term named
        name = next(p for p, v in parts.items() if v >= top - 1e-5 * max(1.0, top))
        return "fleet bound (" + name + ", static floor, collisions relaxed)"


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


@dataclass(frozen=True)
class StaticFields:
    """The reach sets (cells, widest reach) of every object and receptacle, and one static Dijkstra
    field (cells) from each object's set (``obj``), receptacle's set (``rec``) and start (``start``)."""

    obj_sets: list
    rec_sets: list
    obj: list
    rec: list
    start: list


def static_fields(fw: FleetWorld) -> StaticFields:
    """The ``StaticFields`` of ``fw`` on the static floor (objects not blocking)."""
    world = fw.world
    w, h = world.width, world.height
    free = world.static_free
    wide = fw.robot_world(int(np.argmax(fw.reach)))
    obj_sets = [wide.reach_cells(int(c), free) for c in world.obj_cell]
    rec_sets = [wide.reach_cells(int(c), free) for c in world.rec_cell]

    def field(cells) -> np.ndarray:
        return distance_field(free, w, h, np.asarray(cells, dtype=np.int64))[0]

    return StaticFields(obj_sets, rec_sets, [field(s) for s in obj_sets], [field(s) for s in rec_sets],
                        [field([c]) for c in fw.starts])


def static_tables(fw: FleetWorld, fields: StaticFields | None = None) -> StaticTables:
    """The ``StaticTables`` of ``fw``: one Dijkstra field per start, object and receptacle on the
    static floor, reach sets of the widest reach (a superset of every robot's)."""
    world = fw.world
    n, k = fw.n_objects, fw.n_robots
    fl = fields if fields is not None else static_fields(fw)
    obj_sets, rec_sets = fl.obj_sets, fl.rec_sets

    def table(fields, sets) -> np.ndarray:
        return np.array([[float(np.min(f[s])) if len(s) else math.inf for s in sets] for f in fields]).reshape(
            len(fields), len(sets))

    of, rf, sf = fl.obj, fl.rec, fl.start
    job = np.zeros((k, n))
    for i in range(n):
        via = 0.0 if world.obj_toss[i] else rf[int(world.obj_rec[i])][obj_sets[i]]
        for r in range(k):
            job[r, i] = float(np.min(sf[r][obj_sets[i]] + via))
    return StaticTables(start_obj=table(sf, obj_sets), obj_obj=table(of, obj_sets), obj_rec=table(of, rec_sets),
                        rec_obj=table(rf, obj_sets), rec_rec=table(rf, rec_sets), start_rec=table(sf, rec_sets),
                        job=job)


#: The last bounds computed, by ``_key`` (the runner asks once per record: every planner's record
#: of one instance then shares one route LP, seconds at 60 objects with baskets).
_CACHE: dict = {}
_CACHE_SIZE = 16


def _key(fw: FleetWorld) -> bytes:
    """A digest of everything the bound reads (floor, objects, receptacles, robots, handling)."""
    import hashlib

    wd = fw.world
    h = hashlib.sha256()
    for a in (wd.static_free, wd.obj_cell, wd.obj_toss, wd.obj_rec, wd.rec_cell, fw.starts, fw.reach, fw.capacity,
              fw.s_per_cell):
        h.update(np.ascontiguousarray(a).tobytes())
        h.update(b"|")
    h.update(repr((wd.width, wd.height, float(wd.t_toss), float(wd.t_pick), float(wd.t_handling))).encode())
    return h.digest()


def fleet_lower_bound(fw: FleetWorld, tables: StaticTables | None = None, quick: bool = False) -> FleetBound:
    """The bound of this module's docstring on ``fw`` (static distances; valid for both collision
    modes). Remembered for the last instances (the same floor and fleet give the same bound).
    ``quick``: without the basket levels and the cuts (a weaker bound in a fraction of the time, for
    planners that ask inside their budget; the full bound, when remembered, is returned instead)."""
    key = _key(fw) if tables is None else None
    if key is not None and key in _CACHE:
        return _CACHE[key]
    if quick and key is not None and key + b"quick" in _CACHE:
        return _CACHE[key + b"quick"]
    got = _fleet_lower_bound(fw, tables, quick)
    if key is not None and quick:
        key += b"quick"
    if key is not None:
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = got
    return got


def _fleet_lower_bound(fw: FleetWorld, tables: StaticTables | None, quick: bool = False) -> FleetBound:
    world = fw.world
    n, k = fw.n_objects, fw.n_robots
    if n == 0:
        return FleetBound(0.0, 0.0, 0.0, 0.0, 0.0)
    fields = static_fields(fw) if tables is None or int(fw.capacity.max()) == 1 else None
    tab = tables if tables is not None else static_tables(fw, fields)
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
    lp = route_lp(fw, tab, cut_rounds=0 if quick else None, fields=fields, levels=not quick)
    routed = lp * s_min + world.t_handling if lp is not None else 0.0
    pairs = two_jobs_bound(fw, tab)
    return FleetBound(makespan=max(longest, forest, capacity, routed / k, pairs),
                      t_sum=max(longest, work, carried, routed, pairs), longest_job=longest, forest=forest,
                      capacity=capacity, routes=routed / k, two_jobs=pairs)


#: Objects above which ``route_lp`` is not solved (its LP has about 2 n^2 columns).
ROUTE_LP_MAX_OBJECTS = 300
#: Objects above which the carried load (baskets above one) is left out of ``route_lp``: its LP has
#: one flow per receptacle on every arc (at 60 objects, 4 receptacles: about 50,000 columns; HiGHS'
#: interior point took 14 s on a 2-core machine at load 12, its simplex 228 s).
CARRIED_LOAD_MAX_OBJECTS = 80
#: Objects up to which the carried load also tracks the basket's level on every arc
#: (``tidyplan.fleet.bound_levels``).
LEVELS_MAX_OBJECTS = 80
#: Rounds of cuts (``tidyplan.fleet.bound_cuts``) added to the route LP at most, by default only
#: where baskets above one meet more than ``CARRIED_LOAD_MAX_OBJECTS`` objects: there they recover
#: part of what the carried load would give (fleet.yaml's floor with 150 objects, baskets of 3:
#: 1880 -> 2195 s in 3 rounds, 2.3 s of CPU; 10 rounds 2542 s but 24 s). With the carried load
#: they add under 1% (fleet.yaml, baskets of 3: 6382 -> 6437 s) for several seconds of CPU a
#: round, and planners (pyvrp's bisection, fleet mcts) ask for the bound inside their budget.
CUT_ROUNDS = 3


def route_lp(fw: FleetWorld, tab: StaticTables, cut_rounds: int | None = None,
             fields: StaticFields | None = None, levels: bool = True) -> float | None:
    """The routes term's LP optimum in cells (see the module docstring); None above
    ``ROUTE_LP_MAX_OBJECTS`` objects or when the LP solver fails (the term is then left out).

    Nodes: a pick per object, and per place object a copy of its receptacle (a delivery visit:
    each delivers at least one object, so ``n_m`` copies of receptacle ``m`` suffice). Arcs: start
    -> pick; pick -> pick; pick -> visit; visit -> pick; visit -> visit (two receptacles); pick
    (a toss) or visit -> the end; costs the set-to-set static cells (a walk between two nodes is a
    path between their cell sets). Every pick has one arc in and one out; a visit as many in as
    out, at most one; each start at most one out. A visit delivers at most ``c_max`` objects, so
    receptacle ``m`` has at least ``ceil(n_m / c_max)`` visits; a run of picks holds at most
    ``c_max`` place objects, so at least ``ceil(n_place / c_max)`` arcs go pick -> visit; with
    ``c_max = 1`` a place pick's arc out goes to a visit of its own receptacle, so its arcs in are
    priced through the cell it picks from (``_through_place_costs``)."""
    from scipy.optimize import linprog
    from scipy.sparse import coo_matrix, vstack

    from tidyplan.fleet.bound_cuts import violated_cuts
    from tidyplan.fleet.bound_levels import with_basket_levels

    world = fw.world
    n, k = fw.n_objects, fw.n_robots
    if n == 0 or n > ROUTE_LP_MAX_OBJECTS:
        return None
    toss = np.asarray(world.obj_toss, dtype=bool)
    place = np.flatnonzero(~toss)
    c_max = int(fw.capacity.max())
    q_rec = np.asarray(world.obj_rec, dtype=np.int64)[place]  # visit q is a copy of receptacle q_rec[q]
    nq = len(place)
    big = 1e12

    def fin(a):
        return np.where(np.isfinite(a), a, big)

    # arc blocks: (tail kind, tail ids, head kind, head ids, costs [tails, heads], allowed mask)
    P, Q = np.arange(n), np.arange(nq)
    blocks = [("s", np.arange(k), "p", P, fin(tab.start_obj), None),
              ("p", P, "p", P, fin(tab.obj_obj), ~np.eye(n, dtype=bool)),
              ("p", P, "q", Q, fin(tab.obj_rec[:, q_rec]), None),
              ("q", Q, "p", P, fin(tab.rec_obj[q_rec, :]), None),
              ("q", Q, "q", Q, fin(tab.rec_rec[np.ix_(q_rec, q_rec)]), q_rec[:, None] != q_rec[None, :]),
              ("p", P, "e", np.zeros(1, dtype=np.int64), np.zeros((n, 1)), toss[:, None]),
              ("q", Q, "e", np.zeros(1, dtype=np.int64), np.zeros((nq, 1)), None)]
    if c_max == 1 and nq:
        fl = fields if fields is not None else static_fields(fw)
        into = _through_place_costs(fw, tab, fl)
        blocks[0] = blocks[0][:4] + (fin(into[0]),) + blocks[0][5:]
        blocks[1] = blocks[1][:4] + (fin(into[1]),) + blocks[1][5:]
        blocks[3] = blocks[3][:4] + (fin(into[2][q_rec, :]),) + blocks[3][5:]
        own = np.ones((n, nq), dtype=bool)
        own[place, :] = q_rec[None, :] == np.asarray(world.obj_rec)[place][:, None]
        blocks[2] = blocks[2][:5] + (own,)
        mask = np.ones((n, n), dtype=bool)
        mask[place, :] = False  # a full basket: a place pick is followed by a delivery visit
        blocks[1] = blocks[1][:5] + (~np.eye(n, dtype=bool) & mask,)
    tail_kind, tail_id, head_kind, head_id, cost = [], [], [], [], []
    for tk, ti, hk, hi, c, allowed in blocks:
        ok = (c < big) if allowed is None else (allowed & (c < big))
        a, b = np.nonzero(ok)
        tail_kind.append(np.full(len(a), tk)), tail_id.append(ti[a])
        head_kind.append(np.full(len(a), hk)), head_id.append(hi[b]), cost.append(c[a, b])
    tk, ti = np.concatenate(tail_kind), np.concatenate(tail_id)
    hk, hi = np.concatenate(head_kind), np.concatenate(head_id)
    cost = np.concatenate(cost)
    ncol = len(cost)
    cols = np.arange(ncol)
    # equalities: pick in = 1 (rows 0..n-1), pick out = 1 (n..2n-1), visit in - out = 0 (2n..2n+nq-1)
    r_eq = [hi[hk == "p"], n + ti[tk == "p"], 2 * n + hi[hk == "q"], 2 * n + ti[tk == "q"]]
    c_eq = [cols[hk == "p"], cols[tk == "p"], cols[hk == "q"], cols[tk == "q"]]
    v_eq = [np.ones(len(r_eq[0])), np.ones(len(r_eq[1])), np.ones(len(r_eq[2])), -np.ones(len(r_eq[3]))]
    A_eq = coo_matrix((np.concatenate(v_eq), (np.concatenate(r_eq), np.concatenate(c_eq))),
                      shape=(2 * n + nq, ncol)).tocsr()
    b_eq = np.concatenate([np.ones(2 * n), np.zeros(nq)])
    # at most: visit in <= 1 (rows 0..nq-1), start out <= 1 (nq..nq+k-1); at least (as -x <= -b):
    # visits of each receptacle (nq+k+m), pick -> visit arcs (last row)
    recs = sorted(set(q_rec.tolist()))
    r_ub = [hi[hk == "q"], nq + ti[tk == "s"], nq + k + np.searchsorted(recs, q_rec[hi[hk == "q"]]),
            np.full(int(np.sum((tk == "p") & (hk == "q"))), nq + k + len(recs))]
    c_ub = [cols[hk == "q"], cols[tk == "s"], cols[hk == "q"], cols[(tk == "p") & (hk == "q")]]
    v_ub = [np.ones(len(r_ub[0])), np.ones(len(r_ub[1])), -np.ones(len(r_ub[2])), -np.ones(len(r_ub[3]))]
    A_ub = coo_matrix((np.concatenate(v_ub), (np.concatenate(r_ub), np.concatenate(c_ub))),
                      shape=(nq + k + len(recs) + 1, ncol)).tocsr()
    n_m = [int(np.sum(q_rec == m)) for m in recs]
    b_ub = np.concatenate([np.ones(nq + k), [-math.ceil(x / c_max) for x in n_m], [-math.ceil(nq / c_max)]])
    method = "highs"
    if cut_rounds is None:  # cuts where the carried load is left out (baskets, many objects): see CUT_ROUNDS
        cut_rounds = CUT_ROUNDS if c_max > 1 and nq and n > CARRIED_LOAD_MAX_OBJECTS else 0
    node = {"p": 0, "q": n, "s": n + nq, "e": n + nq + k}
    tail = np.array([node[a] for a in tk]) + ti
    head = np.array([node[a] for a in hk]) + hi
    if c_max > 1 and nq and n <= CARRIED_LOAD_MAX_OBJECTS:
        method = "highs-ipm"
        A_eq, b_eq, A_ub, b_ub, cost = _with_carried_load(A_eq, b_eq, A_ub, b_ub, cost, tk, ti, hk, hi, n, nq,
                                                          c_max, q_rec, np.asarray(world.obj_rec), toss, recs)
        if levels and n <= LEVELS_MAX_OBJECTS:
            inner = np.flatnonzero((tail < n + nq) & (head < n + nq))
            A_eq, b_eq, A_ub, b_ub, cost = with_basket_levels(A_eq, b_eq, A_ub, b_ub, cost, tail, head, n, nq, k,
                                                              c_max, toss, q_rec, inner, len(recs))
    n_nodes = n + nq + k + 1
    place_rec = np.full(n_nodes, -1)
    place_rec[place] = np.asarray(world.obj_rec)[place]
    visit_rec = np.full(n_nodes, -1)
    visit_rec[n:n + nq] = q_rec
    # an arc is used at most once; a receptacle's flow on it is at most a basket (not 1: a walk may
    # carry several objects of one receptacle along one arc)
    bounds = np.column_stack([np.zeros(len(cost)), np.where(np.arange(len(cost)) < ncol, 1.0, float(c_max))])
    best = None
    for _ in range(cut_rounds + 1):
        res = linprog(cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=bounds, method=method)
        if res.status != 0:
            break
        best = float(res.fun)  # every round's LP is a relaxation: its optimum is a bound
        cuts = violated_cuts(res.x[:ncol], tail, head, n_nodes, np.arange(n), np.arange(n + nq, n + nq + k),
                             n + nq + k, place_rec, visit_rec, c_max)
        if not cuts:
            break
        rows = coo_matrix((-np.ones(sum(len(c) for c, _ in cuts)),
                           (np.concatenate([np.full(len(c), j) for j, (c, _) in enumerate(cuts)]),
                            np.concatenate([c for c, _ in cuts]))), shape=(len(cuts), A_ub.shape[1]))
        A_ub = vstack([A_ub, rows]).tocsr()
        b_ub = np.concatenate([b_ub, [-rhs for _, rhs in cuts]])
    if best is None:
        if levels and c_max > 1 and nq and n <= min(CARRIED_LOAD_MAX_OBJECTS, LEVELS_MAX_OBJECTS):
            return route_lp(fw, tab, cut_rounds, fields, levels=False)  # the solver failed on the levels
        return None
    return max(0.0, best * (1 - 1e-7) - 1e-6)  # the solver's tolerance: never above the optimum


def _through_place_costs(fw: FleetWorld, tab: StaticTables, fl: StaticFields) -> tuple:
    """Baskets of one: the costs of the arcs into each place pick ``i`` (from each start, object
    and receptacle; ``[k, n]``, ``[n, n]``, ``[M, n]``) counting the way through the one cell ``c``
    it picks from: a walk from the tail's set reaches ``c`` in ``R_i`` and drives on from ``c`` to
    its own receptacle (the pick's only arc out), so the two arcs cost at least
    ``min over c in R_i of (d(tail, c) + d(c, own))``; the arc in is priced that minus the arc
    out's ``obj_rec[i, own]`` (never below the set-to-set cost; set-to-set alone lets the walk
    arrive at one cell of ``R_i`` and leave from another). Toss picks keep the set-to-set costs."""
    world = fw.world
    into_s, into_o, into_r = tab.start_obj.copy(), tab.obj_obj.copy(), tab.rec_obj.copy()
    for i in np.flatnonzero(~np.asarray(world.obj_toss, dtype=bool)):
        cells = fl.obj_sets[i]
        if not len(cells):
            continue
        m = int(world.obj_rec[i])
        on = fl.rec[m][cells]
        out = tab.obj_rec[i, m]

        def via(f):
            return float(np.min(f[cells] + on)) - out

        into_s[:, i] = np.maximum(into_s[:, i], [via(f) for f in fl.start])
        into_o[:, i] = np.maximum(into_o[:, i], [via(f) for f in fl.obj])
        into_r[:, i] = np.maximum(into_r[:, i], [via(f) for f in fl.rec])
    return into_s, into_o, into_r


def _with_carried_load(A_eq, b_eq, A_ub, b_ub, cost, tk, ti, hk, hi, n, nq, c_max, q_rec, obj_rec, toss, recs):
    """``route_lp``'s LP with the carried load (baskets above one): per receptacle ``m`` a flow of
    its objects, one unit leaving each of their picks, carried along the arcs between picks and
    visits and absorbed only at visits of ``m``; on every arc the flows together are at most
    ``c_max`` times the arc's use (a basket). Robots start and end empty: no flow on start or end
    arcs. A real walk carries each object from its pick to its delivery visit, so it is a solution."""
    from scipy.sparse import coo_matrix, hstack, vstack

    inner = np.flatnonzero(np.isin(tk, ("p", "q")) & np.isin(hk, ("p", "q")))
    a_n = len(inner)
    tail = np.where(tk[inner] == "p", ti[inner], n + ti[inner])
    head = np.where(hk[inner] == "p", hi[inner], n + hi[inner])
    nodes = n + nq
    B = coo_matrix((np.concatenate([np.ones(a_n), -np.ones(a_n)]),
                    (np.concatenate([head, tail]), np.concatenate([np.arange(a_n), np.arange(a_n)]))),
                   shape=(nodes, a_n)).tocsr()  # (B f)[v] = flow in - flow out
    M = len(recs)
    eq_blocks, eq_rhs, ub_blocks = [], [], []
    for mi, m in enumerate(recs):
        sink = np.zeros(nodes, dtype=bool)
        sink[n + np.flatnonzero(q_rec == m)] = True
        supply = np.zeros(nodes)
        supply[np.flatnonzero(~toss & (obj_rec == m))] = 1.0
        keep, absorb = np.flatnonzero(~sink), np.flatnonzero(sink)
        place_m = [coo_matrix((a_n, a_n)) if j != mi else None for j in range(M)]
        eq_blocks.append((B[keep], mi))
        eq_rhs.append(-supply[keep])
        ub_blocks.append((-B[absorb], mi))
        del place_m

    def spread(block, mi):
        parts = [coo_matrix((block.shape[0], a_n)) if j != mi else block for j in range(M)]
        return hstack(parts)

    n_x = len(cost)
    eq_f = vstack([spread(b, mi) for b, mi in eq_blocks])
    ub_f = vstack([spread(b, mi) for b, mi in ub_blocks])
    x_cols = coo_matrix((-c_max * np.ones(a_n), (np.arange(a_n), inner)), shape=(a_n, n_x))
    couple_f = hstack([coo_matrix((np.ones(a_n), (np.arange(a_n), np.arange(a_n))), shape=(a_n, a_n))] * M)
    A_eq2 = vstack([hstack([A_eq, coo_matrix((A_eq.shape[0], M * a_n))]),
                    hstack([coo_matrix((eq_f.shape[0], n_x)), eq_f])]).tocsr()
    A_ub2 = vstack([hstack([A_ub, coo_matrix((A_ub.shape[0], M * a_n))]),
                    hstack([coo_matrix((ub_f.shape[0], n_x)), ub_f]),
                    hstack([x_cols, couple_f])]).tocsr()
    b_eq2 = np.concatenate([b_eq, *eq_rhs])
    b_ub2 = np.concatenate([b_ub, np.zeros(ub_f.shape[0]), np.zeros(a_n)])
    return A_eq2, b_eq2, A_ub2, b_ub2, np.concatenate([cost, np.zeros(M * a_n)])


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
