"""pomcp and its particle belief (docs/observability.md, SPEC section 8)."""

from dataclasses import replace

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.model.belief import ParticleBelief, reachable_support
from tidyplan.model.mdp import CleanupMDP
from tidyplan.model.observe import Observe
from tidyplan.model.simulate import simulate
from tidyplan.model.world import World
from tidyplan.planners.base import Budget, grace_seconds, make_planner
from tidyplan.planners.ordering import OrderingPlanner
from tidyplan.study.po_episode import Judge, clairvoyant, map_world, run_po_episode

IT = Budget(iterations=200)


def room(observe=Observe(radius=2), **kw) -> tp.Scenario:
    """A 12x8 room with a wall (door at y = 6..7), four objects, two behind it."""
    objs = (tp.ObjectSpec((9, 1), "toss", "bin"), tp.ObjectSpec((10, 5), "place", "box"),
            tp.ObjectSpec((2, 6), "place", "bin"), tp.ObjectSpec((7, 3), "toss", "box"))
    return tp.Scenario(width=12, height=8, start=(1, 1), receptacles=(("bin", (0, 7)), ("box", (11, 0))),
                       objects=objs, obstacles=tuple((5, y) for y in range(6)), observe=observe, **kw)


def controller(sc, budget=IT, **kw):
    return make_planner("pomcp", **kw).observing_controller(map_world(sc), sc.observe, budget)


def check_particles(judge: Judge, n_particles: int = 200) -> None:
    """Every particle is a layout the observations allow, and the truth has prior mass."""
    w = judge.world
    view = judge.view(0)
    prior = reachable_support(w.static_free, w.width, w.height, w.start, w.reach)
    belief = ParticleBelief.from_view(prior, view.seen, view.objects, view.n_objects, len(w.rec_cell))
    assert belief.n_unseen == w.n_objects - view.n_known
    rng = np.random.default_rng(0)
    pool = belief.pool
    for _ in range(n_particles):
        cells, toss, rec = belief.sample(rng, pool)
        assert len(cells) == belief.n_unseen and len(set(cells.tolist())) == len(cells)
        assert not view.seen[cells].any()                       # never on a seen cell
        assert w.static_free[cells].all() and (cells != w.start).all()  # never blocked, never the start
        assert not np.isin(cells, [o.cell for o in view.objects]).any()
        assert ((rec >= 0) & (rec < len(w.rec_cell))).all()
    unseen_truth = [int(c) for i, c in enumerate(w.obj_cell) if judge.know.id_of(i) is None]
    assert all(belief.support[c] for c in unseen_truth)        # the truth is a possible particle
    assert 0.0 < belief.p_toss < 1.0


def test_particles_consistent_at_the_start_and_mid_episode():
    sc = room()
    w = World.from_scenario(sc)
    j = Judge(w)
    check_particles(j)
    for cell in (w.cell(3, 6), w.cell(8, 6), w.cell(9, 3)):  # walk around the wall: more becomes seen
        j.cell = cell
        j.see()
        check_particles(j)
    assert j.know.n_known >= 2


def test_particles_without_count_known_use_the_seen_density():
    sc = room(Observe(radius=2, count_known=False))
    w = World.from_scenario(sc)
    j = Judge(w)
    view = j.view(0)
    prior = reachable_support(w.static_free, w.width, w.height, w.start, w.reach)
    b = ParticleBelief.from_view(prior, view.seen, view.objects, None, 2)
    seen_support = int((prior & view.seen).sum())
    assert b.n_unseen == (round(view.n_known * int(b.support.sum()) / seen_support) if seen_support else 0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_episode_valid_and_not_below_a_proven_clairvoyant_optimum(seed):
    sc = room()
    r = run_po_episode(World.from_scenario(sc), controller(sc, seed=seed), np.random.default_rng(seed), planner="pomcp")
    c_t, proven, _ = clairvoyant(sc)
    assert proven  # four objects: ordering's exact DP
    assert r.t_total >= c_t - 1e-9
    assert r.seen_fraction > 0 and r.replans >= 1


def test_full_sight_equals_ordering():
    """With the whole floor in sight every object is known at the start: pomcp is ordering."""
    sc = room(Observe(radius=20, occlusion=False))
    w = World.from_scenario(sc)
    r = run_po_episode(w, controller(sc), np.random.default_rng(0), planner="pomcp")
    det = replace(sc, observe=None)
    plan = OrderingPlanner(seed=0, exact_max_s=0.02).plan(CleanupMDP(World.from_scenario(det)), IT)
    assert r.t_total == pytest.approx(simulate(World.from_scenario(det), plan.actions).t_total, abs=1e-9)


def test_noise_combines():
    sc = room(dynamics=tp.Dynamics(slip=0.1, grasp_fail=0.1, toss_miss=0.0))
    r = run_po_episode(World.from_scenario(sc), controller(sc), np.random.default_rng(3), planner="pomcp")
    assert r.t_total > 0 and r.deviations >= 0


class FakeClock:
    """A clock that advances 1 ms at every reading."""

    def __init__(self):
        self.t = 0.0

    def __call__(self):
        self.t += 1e-3
        return self.t


def test_budget_respected_under_an_injected_clock():
    sc = room()
    clock = FakeClock()
    budget = Budget(seconds=0.02, clock=clock)
    ctl = controller(sc, budget=budget)
    j = Judge(World.from_scenario(sc))
    t0 = clock.t
    ctl.act(j.view(0))
    assert clock.t - t0 <= 0.02 + grace_seconds(0.02)
    assert ctl.searches == 1 and ctl.iterations > 0


def test_iterations_budget_is_per_decision():
    sc = room()
    ctl = controller(sc, budget=Budget(iterations=40))
    j = Judge(World.from_scenario(sc))
    ctl.act(j.view(0))
    assert ctl.searches == 1 and ctl.iterations <= 40


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="pomcp.regions"):
        make_planner("pomcp", regions=0)
    with pytest.raises(ValueError, match="pomcp.leaf"):
        make_planner("pomcp", leaf="magic")
    with pytest.raises(ValueError, match="pomcp.c_uct"):
        make_planner("pomcp", c_uct=-1.0)
    with pytest.raises(ValueError, match="pomcp.c_explore"):
        make_planner("pomcp", c_explore=-1.0)
    with pytest.raises(ValueError, match="pomcp.cell_looks"):
        make_planner("pomcp", cell_looks=-1)


def test_fully_observed_plan_is_ordering():
    sc = replace(room(), observe=None)
    mdp = CleanupMDP(World.from_scenario(sc))
    p = make_planner("pomcp").plan(mdp, IT)
    q = OrderingPlanner(seed=0).plan(mdp, IT)
    assert p.actions.tolist() == q.actions.tolist()


@pytest.mark.parametrize("path_k", [0, 2])
def test_sight_along_a_macro_path_reveals_particle_objects(path_k):
    """Driving (1, 0) -> (1, 7) sees (1, 4) only when sight is simulated along the path; a
    particle object there then becomes a known job of the simulation."""
    from tidyplan.planners.pomcp.model import _walk

    sc = room()
    ctl = controller(sc, path_k=path_k)
    w = World.from_scenario(sc)
    view = Judge(w).view(0)
    wanted = ctl.base._wanted(view)
    M = ctl._model(view, wanted, np.full(ctl.B, -1, dtype=np.int64))
    mid = w.cell(1, 4)
    assert not view.seen[mid] and M.u >= 1
    M.seen[:] = M.root_seen
    M.st[:] = M.st0
    M.hfound[:] = False
    M.hat[:] = -1
    M.hcell[0], M.hat[mid], M.cur[1] = mid, 0, 0
    _walk(M, w.cell(1, 0), w.cell(1, 7))
    assert M.seen[w.cell(1, 6)]  # the end point's sight, always
    assert bool(M.seen[mid]) == (path_k > 0)
    assert M.cur[1] == (1 if path_k > 0 else 0) and bool(M.hfound[0]) == (path_k > 0)
    if path_k:
        assert M.st[M.nk] == 1 and M.scell[M.nk] == mid


def test_bad_path_and_tour_parameters_are_refused():
    with pytest.raises(ValueError, match="pomcp.path_k"):
        make_planner("pomcp", path_k=-1)
    with pytest.raises(ValueError, match="pomcp.c_tour"):
        make_planner("pomcp", c_tour=-0.5)
    with pytest.raises(ValueError, match="pomcp.looks"):
        make_planner("pomcp", looks="grid")


def test_step_sight_marks_the_whole_path_sight():
    """``path_k = 1`` marks, step by step, exactly the sight of every cell of the static path
    (what each step adds, ``pomcp.sight.step_gains``), from a cell whose sight is seen."""
    from tidyplan.planners.pomcp.model import _descend, _walk

    sc = room(observe=Observe(radius=2, occlusion=True))
    ctl = controller(sc, path_k=1)
    w = World.from_scenario(sc)
    view = Judge(w).view(0)
    M = ctl._model(view, ctl.base._wanted(view), np.full(ctl.B, -1, dtype=np.int64))
    assert M.has_steps
    a, b = w.cell(1, 1), w.cell(10, 6)
    M.seen[:] = M.root_seen
    M.hat[:] = -1
    _walk(M, a, b)
    expect = np.array(view.seen, dtype=bool)
    p = a
    while p != b:
        p = int(_descend(M, p, M.row[b]))
        assert p >= 0
        expect[ctl.base.table.cells(p)] = True
    assert (M.seen == expect).all() and M.seen[b] and not view.seen[b]


def test_all_pairs_table_is_shared_by_the_layouts_of_one_map():
    """Episodes on one static map reuse its all-pairs table; another map gets its own."""
    from tidyplan.model.paths import all_pairs

    sc = room()
    a, b = controller(sc), controller(replace(sc, objects=sc.objects[:2]))
    assert a.D is b.D
    m = map_world(sc)
    assert np.array_equal(a.D, all_pairs(m.static_free, m.width, m.height, a.base.stand))
    c = controller(replace(sc, obstacles=sc.obstacles[:-1]))
    assert c.D is not a.D


def test_paired_particles_are_consistent_and_shared_by_the_root_children():
    """With ``paired`` the k-th simulation of every root child runs on particle k of one set,
    each an exact draw from the belief (the checks of ``check_particles``); with ``control`` each
    particle's root estimate is its baseline."""
    from tidyplan.planners.pomcp.model import _load
    from tidyplan.search.tree import run

    sc = room()
    w = World.from_scenario(sc)
    view = Judge(w).view(0)
    ctl = controller(sc, paired=8)
    b = ctl.base
    wanted = b._wanted(view)
    ent = b._enterable(view)
    from tidyplan.model.paths import distance_field

    dist, _ = distance_field(ent, w.width, w.height, [view.cell])
    M = ctl._model(view, wanted, ctl._regions(view, ent, dist, wanted))
    M = ctl._paired_set(M, Budget(iterations=1000).start())  # the set is drawn inside the decision's budget
    assert M.paired and M.pcell.shape == (8, M.u) and M.u == w.n_objects - view.n_known and M.pn[0] == 8
    for k in range(8):
        cells = M.pcell[k]
        assert len(set(cells.tolist())) == M.u and not view.seen[cells].any()
        assert w.static_free[cells].all() and (cells != w.start).all()
        _load(M, k)
        assert (M.hcell == cells).all() and (M.hat[cells] == np.arange(M.u)).all()
        assert (M.hat >= 0).sum() == M.u  # the last particle's marks are cleared
    ctl._root(M.n)
    new_children = 0
    for _ in range(12):  # one simulation at a time: each ran on a particle of the set
        before = len(ctl.tree.expanded(0))
        run(ctl.tree.T, M, 0, 1, 0.1, 1000.0, 6)
        assert any((M.hcell == M.pcell[k]).all() for k in range(8))
        if len(ctl.tree.expanded(0)) > before:  # a root child's first simulation: particle 0
            new_children += 1
            assert (M.hcell == M.pcell[0]).all()
    assert new_children >= 2
    # the control variate: each particle's root estimate, centred on the set's mean
    from tidyplan.planners.pomcp.model import _begin, leaf_estimate

    M = ctl._paired_set(M, Budget(iterations=5).start())  # an iterations budget caps the set in use
    assert M.control and M.pn[0] == 5 and len(M.pcell) == 5 and abs(M.pbase[:5].mean()) < 1e-6
    est = []
    for k in range(5):
        _begin(M, None)
        _load(M, k)
        est.append(leaf_estimate(M))
    assert M.pbase[:5] == pytest.approx(np.array(est) - np.mean(est))
    with pytest.raises(ValueError, match="pomcp.paired"):
        make_planner("pomcp", paired=-1)


def test_reused_trees_stay_finite_with_paired_particles_and_the_control_variate():
    """A reused subtree's root children go on from particle ``N mod paired``: every value the
    search backs up stays finite (the control variate's reference is primed per decision)."""

    class Check:
        def __init__(self, inner):
            self.inner, self.plan_s, self.replans = inner, 0.0, 0

        def act(self, view, budget=None):
            a = self.inner.act(view, budget)
            tree = self.inner.tree
            if tree is not None:
                assert np.isfinite(tree.W[:tree.size]).all()
            return a

        def notify(self, deviated):
            self.inner.notify(deviated)

    from pathlib import Path

    from tidyplan.model.instances import load_instances

    sc = load_instances(Path(__file__).resolve().parent.parent / "scenarios" / "explore.yaml", episodes=1)[0]
    ctl = controller(sc, budget=Budget(iterations=40))
    res = run_po_episode(World.from_scenario(sc), Check(ctl), np.random.default_rng(0), planner="pomcp")
    assert res.t_total > 0 and ctl.reused > 0


def gap_room(lower_gap: bool) -> tp.Scenario:
    """A wall at x = 5 with a gap at y = 1 (a known toss object lies in it) and, with
    ``lower_gap``, one at y = 5..6; a place object beside the robot belongs behind the wall."""
    objs = (tp.ObjectSpec((2, 1), "place", "box"), tp.ObjectSpec((5, 1), "toss", "bin"),
            tp.ObjectSpec((9, 6), "toss", "bin"))
    wall = (0, 2, 3, 4) if lower_gap else (0, 2, 3, 4, 5, 6)
    return tp.Scenario(width=10, height=7, start=(3, 2), receptacles=(("box", (8, 1)), ("bin", (7, 6))),
                       objects=objs, obstacles=tuple((5, y) for y in wall), observe=Observe(radius=2))


def test_place_legs_are_priced_and_checked_on_the_known_floor():
    """pomcp's macro model carries a known place object on the known floor (the known toss object
    in the near gap forces the detour through the lower one), and a place object that could not
    be put down once lifted is no macro at all (issue 25: it priced the object-free map)."""
    from tidyplan.model.paths import distance_field
    from tidyplan.model.actions import PICK0
    from tidyplan.planners.pomcp.model import _go, _place

    sc = gap_room(lower_gap=True)
    w = World.from_scenario(sc)
    ctl = controller(sc)
    view = Judge(w).view(0)
    assert [o.cell for o in view.objects] == [w.cell(2, 1), w.cell(5, 1)]  # the far toss object is unseen
    M = ctl._model(view, ctl.base._wanted(view), np.full(ctl.B, -1, dtype=np.int64))
    assert M.st0[0] == 3  # the unseen object could lie at (6, 5), the lower way's one door: not sure yet
    seen = view.seen.copy()
    seen[:] = True
    seen[w.cell(9, 6)] = False  # every cell seen but the unseen object's: no unseen object can block the lower way
    view = replace(view, seen=seen)
    M = ctl._model(view, ctl.base._wanted(view), np.full(ctl.B, -1, dtype=np.int64))
    assert M.st0[0] == 1 and M.lrow[0] >= 0
    known = w.static_free.copy()
    known[w.cell(5, 1)] = False
    want = distance_field(known, w.width, w.height, w.reach_cells(int(w.rec_cell[0]), known))[0][w.start]
    sec, _ = _place(M, 0, w.start)
    static, _ = _go(M, w.start, w.rec_cell[0])
    assert sec == pytest.approx(want * w.s_per_cell, rel=1e-6) and sec > static + 10
    blocked = gap_room(lower_gap=False)
    ctl = controller(blocked)
    view = Judge(World.from_scenario(blocked)).view(0)
    M = ctl._model(view, ctl.base._wanted(view), np.full(ctl.B, -1, dtype=np.int64))
    assert M.st0[0] == 3  # lifted now it could never be put down
    for _ in range(5):
        a = ctl.act(view)
        assert a != PICK0 + 0
        ctl.queue.clear()
        ctl.fresh_obs = True


def test_the_paired_set_is_drawn_inside_the_decision_budget():
    """Issue 25: the whole ``paired`` set was drawn before the budget started (3,000,000 particles:
    1.32 s per decision on a 0.05 s budget, 1.0 GB). Now a seconds budget draws the set in pieces
    while it lasts, and an iterations budget draws at most one particle per simulation."""
    sc = room()
    j = Judge(World.from_scenario(sc))
    for control in (True, False):
        clock = FakeClock()
        ctl = controller(sc, budget=Budget(seconds=0.02, clock=clock), paired=100_000, control=control)
        t0 = clock.t
        ctl.act(j.view(0))
        assert clock.t - t0 <= 0.02 + grace_seconds(0.02)
        assert ctl.searches == 1 and 0 < ctl.particles_drawn <= 1024  # not 100,000 (the declared maximum)
    ctl = controller(sc, budget=Budget(iterations=40), paired=100_000)
    ctl.act(j.view(0))
    assert ctl.particles_drawn == 40 and ctl.iterations <= 40


def test_a_paired_set_past_the_memory_guard_is_refused_in_one_line(monkeypatch):
    """A paired set that would not fit the memory guard is refused with the estimate before anything
    is drawn (``paired: 1000000000`` was a MemoryError; the declared range now stops it at the file,
    so the guard is shrunk here to 1 MiB for the largest allowed set, 100,000 particles); under an
    iterations budget the set is the particles the search can use, and the episode runs."""
    import tidyplan.planners.pomcp.controller as pc
    from tidyplan.errors import PlannerRefusedError

    sc = room()
    j = Judge(World.from_scenario(sc))
    monkeypatch.setattr(pc, "memory_limit", lambda: 2 ** 20)
    ctl = controller(sc, budget=Budget(seconds=0.05), paired=100_000)
    with pytest.raises(PlannerRefusedError, match=r"^pomcp: paired 100000 particles of 4 unseen objects need about "
                                                  r"[0-9.]+ MiB per decision, over the limit of 1 MiB "
                                                  r"\(tidyplan\.model\.limits\.MAX_MODEL_BYTES") as e:
        ctl.act(j.view(0))
    assert "\n" not in str(e.value) and ctl.particles_drawn == 0
    monkeypatch.undo()
    ctl = controller(sc, budget=Budget(iterations=300), paired=100_000)
    res = run_po_episode(World.from_scenario(sc), ctl, np.random.default_rng(0), planner="pomcp")
    assert res.t_total > 0 and ctl.particles_drawn <= 300 * ctl.searches


def test_tidyplan_planners_pomcp_says_what_the_control_variate_centres_on():
    """The control variate subtracts the set's mean root estimate (``_paired_set``), not
    particle 0's, as ``tidyplan planners pomcp`` used to say."""
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "tidyplan", "planners", "pomcp"], capture_output=True, text=True,
                         check=True, env={**__import__("os").environ, "COLUMNS": "200"}).stdout
    text = " ".join(out.split())
    assert "particle 0" not in text and "less the mean root estimate over the set in use" in text


SMALL_HOMES = __import__("pathlib").Path(__file__).parents[1] / "scenarios" / "small-homes"


def test_small_floor_looks_are_per_cell_and_the_explore_weight_scales_with_the_floor():
    """On a floor of at most ``cell_looks`` stand cells every stand cell is a look region (a
    5x5 home had 4 tiles of 3x3), ``cell_regions`` of them listed per node; ``c_explore``'s default is 0.36 x the longer side's travel:
    80 s on explore.yaml's 50x50 floor (as before), 8 s on a 5x5 home."""
    from tidyplan.planners.pomcp.controller import explore_seconds

    sc = tp.load_instances(SMALL_HOMES / "h1-5x5-r1.yaml")[0]
    ctl = controller(sc)
    assert ctl.B == len(ctl.base.stand) == 24  # the bin takes a cell
    assert ctl.rmax == 12 and controller(sc, cell_regions=2).rmax == 3  # at least regions
    assert controller(sc, cell_looks=0).B == 4 and controller(sc, cell_looks=0).rmax == 3
    assert explore_seconds(None, map_world(sc)) == pytest.approx(8.0)
    big = tp.load_instances(SMALL_HOMES.parent / "explore.yaml", episodes=1)[0]
    assert explore_seconds(None, map_world(big)) == 80.0
    assert explore_seconds(5.0, map_world(big)) == 5.0


@pytest.mark.slow
def test_pomcp_is_near_the_bayes_optimum_on_the_5x5_home():
    """Issue 23: on h1 (5x5, radius 1, two toss objects) pomcp was 27% above the Bayes optimum,
    its four 3x3 look tiles and an 80 s explore weight (tuned on a 50x50 floor) leaving cells
    behind that it later drove back for. On every 12th layout (22) it is now within 8% of po_vi
    (2.1% measured); with the old settings (cell_looks 0, c_explore 80) it is 21% above. Slow: the
    exact DP and 66 episodes take some 8 CPU seconds."""
    from tidyplan.study.po_exact import expected_t_total, prior_layouts

    sc = tp.load_instances(SMALL_HOMES / "h1-5x5-r1.yaml")[0]
    lays = prior_layouts(sc)[::12]
    best = expected_t_total(make_planner("po_vi", toss=2), lays).mean
    got = expected_t_total(make_planner("pomcp"), lays).mean
    assert got <= 1.08 * best
    old = expected_t_total(make_planner("pomcp", cell_looks=0, c_explore=80.0), lays).mean
    assert old > 1.15 * best


def _h2_layout(toss_xy, place_xy) -> tp.Scenario:
    """h2 (6x4, a wall at x = 3 with the only way past it at (3, 3), radius 2) with its toss and
    place object at the given cells."""
    sc = tp.load_instances(SMALL_HOMES / "h2-6x4-wall-r2.yaml")[0]
    return replace(sc, objects=(tp.ObjectSpec(toss_xy, "toss", "drawer", "t"), tp.ObjectSpec(place_xy, "place", "drawer", "p")))


@pytest.mark.parametrize("toss_xy,place_xy", [((3, 3), (2, 0)), ((4, 3), (2, 2)), ((2, 3), (1, 1))])
def test_pomcp_never_lifts_a_place_object_an_unseen_one_may_strand(toss_xy, place_xy):
    """Issue 23: on h2 pomcp stranded on 8 of its 150 layouts: it lifted the place object while the
    toss object, not yet seen, lay on the one way past the wall, and then could neither reach the
    drawer nor put the object down. A place object is now a job only when ``n_unseen + 1`` ways
    to its receptacle share no unseen cell that could hold an object (``place_leg_sure``), so it
    finishes these layouts (main's pomcp raises StrandedError on each)."""
    sc = _h2_layout(toss_xy, place_xy)
    ctl = controller(sc, budget=Budget(iterations=300))
    r = run_po_episode(World.from_scenario(sc), ctl, np.random.default_rng(0), planner="pomcp")
    replay = simulate(World.from_scenario(sc), r.actions)
    assert replay.valid and replay.t_total == pytest.approx(r.t_total, abs=1e-9)


def test_place_leg_sure_counts_the_unseen_objects_against_the_ways():
    """The guarantee behind the stranding fix: past h2's wall there is one way (through (3, 3)),
    so with one object unseen and (3, 3) unseen a place object is not sure, with it seen it is,
    and a toss object always is."""
    sc = _h2_layout((4, 3), (2, 0))
    w = World.from_scenario(sc)
    j = Judge(w)
    ctl = controller(sc)
    b = ctl.base
    j.cell = w.cell(2, 1)  # sees the place object (2, 0), not (3, 3) behind the wall's end
    view = j.view(0)
    k = next(i for i, o in enumerate(view.objects) if not o.toss)
    ent = b._enterable(view)
    seen = view.seen.copy()
    seen[w.cell(3, 3)] = False
    blind = replace(view, seen=seen)
    assert not b.place_leg_sure(blind, k, ent, 1)
    assert b.place_leg_sure(blind, k, ent, 0)  # nothing left unseen: no object can block
    seen[:] = True
    assert b.place_leg_sure(replace(view, seen=seen), k, ent, 1)
