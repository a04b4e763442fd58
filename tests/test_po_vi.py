"""po_vi, the Bayes-optimal policy under SPEC 8's prior (docs/observability.md, "The optimum")."""

from dataclasses import replace
from functools import lru_cache
from itertools import combinations

import pytest

import tidyplan as tp
from tidyplan.errors import PlannerRefusedError
from tidyplan.model.observe import Observe, sight_cells
from tidyplan.model.world import World, feasibility_report
from tidyplan.planners.base import make_planner
from tidyplan.planners.po_vi.dp import BeliefDP
from tidyplan.study.po_episode import map_world
from tidyplan.study.po_exact import expected_t_total, prior_layouts


def home(w, h, start, recs, obstacles=(), objects=(("toss", "bin"),), observe=Observe(radius=1, occlusion=False)):
    taken = {tuple(start), *(tuple(xy) for _, xy in recs), *(tuple(xy) for xy in obstacles)}
    spots = [(x, y) for y in range(h - 1, -1, -1) for x in range(w) if (x, y) not in taken]
    objs = tuple(tp.ObjectSpec(spots[k], p, r) for k, (p, r) in enumerate(objects))
    return tp.Scenario(width=w, height=h, start=start, receptacles=recs, objects=objs, obstacles=obstacles,
                       observe=observe)


def brute_force_optimum(sc: tp.Scenario, depth: int) -> float:
    """The least expected t_total over every deterministic policy of at most ``depth`` primitive
    actions: a plain expectimax over decision trees, on the explicit set of feasible layouts (the
    belief is the set of layouts the observations so far allow; nothing of po_vi's DP is used)."""
    world = map_world(sc)
    w, hh, C = world.width, world.height, world.n_cells
    free = [bool(f) for f in world.static_free]
    recs = {name: int(world.cell(*xy)) for name, xy in sc.receptacles}
    kinds = [(o.primitive, o.receptacle) for o in sc.objects]
    bl = ~world.static_free
    sight = [frozenset(int(c) for c in sight_cells(bl, w, hh, p, sc.observe.radius, sc.observe.occlusion, world.reach))
             if free[p] else frozenset() for p in range(C)]
    layouts = []
    for lay in prior_layouts(sc):
        layouts.append(frozenset((world.cell(*o.cell), o.primitive, recs[o.receptacle]) for o in lay.objects))
    spc, t_toss, t_pick, reach = world.s_per_cell, world.t_toss, world.t_pick, world.reach

    def near(a, b):
        return max(abs(a % w - b % w), abs(a // w - b // w)) <= reach

    def observe(B, p):
        parts = {}
        for lay in B:
            key = frozenset(o for o in lay if o[0] in sight[p])
            parts.setdefault(key, []).append(lay)
        return [frozenset(v) for v in parts.values()]

    @lru_cache(maxsize=None)
    def V(p, B, done, carried, d):
        # objects are named by their cell: done is the frozenset of done cells, carried a cell or -1
        if len(done) == len(kinds):
            return 0.0
        if d == 0:
            return float("inf")
        lay0 = next(iter(B))
        known = [o for o in lay0 if all(o in lay for lay in B)]
        on_floor = {o[0] for o in lay0 if o[0] not in done and o[0] != carried}  # cells near p: every layout agrees
        ok = lambda c: free[c] and c not in on_floor
        best = float("inf")
        x, y = p % w, p // w
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                nx, ny = x + dx, y + dy
                if (dx == dy == 0) or not (0 <= nx < w and 0 <= ny < hh):
                    continue
                q = ny * w + nx
                if not ok(q) or (dx and dy and not (ok(y * w + nx) and ok(ny * w + x))):
                    continue
                cost = spc * (2 ** 0.5 if dx and dy else 1.0)
                if cost < best:
                    exp = sum(len(B2) / len(B) * V(q, B2, done, carried, d - 1) for B2 in observe(B, q))
                    best = min(best, cost + exp)
        if carried >= 0:
            rec = next(o[2] for o in lay0 if o[0] == carried)
            if near(p, rec):
                best = min(best, t_pick + V(p, B, done | {carried}, -1, d - 1))
        else:
            for cell, prim, _rec in known:
                if cell not in done and near(p, cell):
                    if prim == "toss":
                        best = min(best, t_toss + V(p, B, done | {cell}, -1, d - 1))
                    else:
                        best = min(best, t_pick + V(p, B, done, cell, d - 1))
        return best

    start = int(world.start)
    return sum(len(B) / len(layouts) * V(start, B, frozenset(), -1, depth) for B in observe(frozenset(layouts), start))


@pytest.mark.parametrize("sc,depth", [
    (home(3, 3, (0, 0), (("bin", (2, 2)),), objects=(("toss", "bin"), ("toss", "bin"))), 12),
    (home(4, 3, (0, 0), (("bin", (3, 0)),), obstacles=((2, 0), (2, 1)), objects=(("toss", "bin"), ("place", "bin")),
          observe=Observe(radius=1, occlusion=True)), 14),
], ids=["3x3-two-toss", "4x3-wall-toss-place"])
def test_po_vi_is_the_optimum_over_every_policy(sc, depth):
    """The DP's optimum equals the best expected t_total over all deterministic policies (brute
    force), and po_vi's policy, judged on every layout, attains it."""
    dp = BeliefDP(map_world(sc), sc.observe, len(sc.objects), sum(o.primitive == "toss" for o in sc.objects))
    opt = dp.root_value()
    assert opt == pytest.approx(brute_force_optimum(sc, depth), abs=1e-9)
    toss = sum(o.primitive == "toss" for o in sc.objects)
    e = expected_t_total(make_planner("po_vi", toss=toss), prior_layouts(sc))
    assert e.mean == pytest.approx(opt, abs=1e-9)


def _heap_quiet_field(dp: BeliefDP, c: int, seen: int, known: tuple):
    """The quiet field by a plain heap Dijkstra over ``dp.adj`` (the pure-Python field the numba
    kernel replaced): dicts of the reached cells' distance and parent, and of the cells that
    first show an unseen candidate cell (least cost, entered from)."""
    import heapq

    blocked = {o[0] for o in known if o[3] == 0}
    hunting = dp.n - len(known) > 0
    dist, parent, edge, heap, done = {c: 0.0}, {c: -1}, {}, [(0.0, c)], set()
    while heap:
        d, u = heapq.heappop(heap)
        if u in done:
            continue
        done.add(u)
        for v, ln, need in dp.adj[u]:
            if blocked & set(need):
                continue
            nd = d + ln
            if hunting and dp.sight[v] & ~seen:
                if v not in edge or nd < edge[v][0] - 1e-12:
                    edge[v] = (nd, u)
                continue
            if v not in dist or nd < dist[v] - 1e-12:
                dist[v], parent[v] = nd, u
                heapq.heappush(heap, (nd, v))
    return dist, parent, edge


def test_quiet_field_kernel_equals_a_heap_dijkstra_on_every_state():
    """The kernel's field (distances, parents, looks in ascending cells) is the heap Dijkstra's
    at every state the DP solves, on a 5x4 home with a table (diagonals cut) and two objects."""
    sc = home(5, 4, (0, 0), (("bin", (4, 3)),), obstacles=((2, 1), (2, 2)),
              objects=(("toss", "bin"), ("place", "bin")), observe=Observe(radius=1, occlusion=True))
    dp = BeliefDP(map_world(sc), sc.observe, 2, 1)
    dp.root_value()
    states = [k for k, v in dp.memo.items() if v[1] is not None]
    assert len(states) > 100 and any(k[2] for k in states)  # known objects block some fields
    inf = float("inf")
    for c, seen, known in states:
        dist, parent, edge = dp.quiet_field(c, seen, known)
        d_ref, p_ref, e_ref = _heap_quiet_field(dp, c, seen, known)
        assert {v: d for v, d in enumerate(dist) if d < inf} == d_ref
        assert {v: parent[v] for v in d_ref} == p_ref
        assert edge == e_ref and list(edge) == sorted(edge)


def test_outcomes_are_a_distribution_over_feasible_layouts():
    """Each look's outcome probabilities sum to 1, and the infeasible layouts (a place object
    walled in by the toss object behind the door) are conditioned away."""
    sc = home(4, 3, (0, 0), (("bin", (3, 0)),), obstacles=((2, 0), (2, 1)), objects=(("toss", "bin"), ("place", "bin")),
              observe=Observe(radius=1, occlusion=True))
    dp = BeliefDP(map_world(sc), sc.observe, 2, 1)
    assert dp.infeasible  # the conditioning matters on this home
    dp.root_value()
    assert dp.looks
    for (e, seen, known) in list(dp.looks)[:500]:
        outs = dp.outcomes(e, seen, known)
        assert sum(p for p, _, _ in outs) == pytest.approx(1.0, abs=1e-12)
    assert len(prior_layouts(sc)) == dp.consistent(0, ())


def test_refuses_a_home_too_big_naming_the_size():
    sc = home(8, 8, (0, 0), (("bin", (7, 7)),), objects=(("toss", "bin"),) * 3)
    with pytest.raises(PlannerRefusedError,
                       match=r"po_vi: the belief DP needs about [\d,]+ states \(62 candidate cells, 3 objects"):
        BeliefDP(map_world(sc), sc.observe, 3, 3)
    ctl = make_planner("po_vi").observing_controller(map_world(sc), sc.observe)
    with pytest.raises(PlannerRefusedError, match="max_states=2,000,000"):
        tp.study.po_episode.run_po_episode(World.from_scenario(sc), ctl, __import__("numpy").random.default_rng(0))


def test_refuses_count_unknown():
    sc = home(3, 3, (0, 0), (("bin", (2, 2)),), observe=Observe(radius=1, count_known=False))
    with pytest.raises(PlannerRefusedError, match="count_known: true"):
        BeliefDP(map_world(sc), sc.observe, 1, 1)


def test_a_prior_that_the_floor_contradicts_is_refused_naming_the_parameter():
    """po_vi told that every object is a toss object refuses (one line, naming toss) when it finds
    a place object, instead of acting on a belief that gives the floor probability 0."""
    import numpy as np

    sc = home(4, 3, (0, 0), (("bin", (3, 0)),), objects=(("place", "bin"),), observe=Observe(radius=3, occlusion=False))
    ctl = make_planner("po_vi").observing_controller(map_world(sc), sc.observe)
    with pytest.raises(PlannerRefusedError, match=r"found more place objects than its prior holds \(0 of 1: toss=1\); "
                                                  r"set po_vi's toss"):
        tp.study.po_episode.run_po_episode(World.from_scenario(sc), ctl, np.random.default_rng(0))
    ok = make_planner("po_vi", toss=0).observing_controller(map_world(sc), sc.observe)
    assert tp.study.po_episode.run_po_episode(World.from_scenario(sc), ok, np.random.default_rng(0)).t_total > 0
