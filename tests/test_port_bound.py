"""The port-level bound (search.port_bound, port_bound_exact) never exceeds the exact optimum, and
the exact mode's ``optimal`` means the bound meets the replayed plan."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

import tidyplan as tp
from conftest import GOLDEN, golden_ids
from strategies import feasible, tiny_scenarios
from tidyplan.search.evaluate import OrderEvaluator
from tidyplan.search.heldkarp import solve_exact
from tidyplan.search.port_bound import PortLP, certify, lp_bound, port_graph
from tidyplan.search.port_model import build_static

TOL = 1e-7


def _setup(world):
    ev = OrderEvaluator(world)
    sm = build_static(world, ev.comp)
    opt, order = solve_exact(world, ev)
    return ev, sm, opt, order


def _check(world, exact: bool):
    ev, sm, opt, order = _setup(world)
    res = certify(sm, order, exact=exact)
    assert res.lower_bound <= opt * (1 + TOL) + TOL, (res.lower_bound, opt, res.method)
    if exact and res.proven and res.order is not None:
        # the static model's optimum is below every plan; where its order's exact cost meets it,
        # the bound equals the exact optimum
        assert res.static_optimum <= opt * (1 + TOL) + TOL
        if abs(ev.cost(res.order) - res.static_optimum) <= 1e-9 * max(1.0, opt):
            assert res.lower_bound == pytest.approx(opt, rel=1e-6, abs=1e-9)
    return res, opt


def _check_real(world):
    """The exact stage with exact evaluations bounds the real plans: never above the optimum, and
    once it finishes (``proven``) it is the optimum, attained by its order or by the ``ub`` plan."""
    ev, sm, opt, order = _setup(world)
    start = [int(j) for j in np.argsort(-np.asarray(world.obj_cell))]  # some other order
    c0, start = ev.repaired(start)
    res = certify(sm, [int(j) for j in start], exact=True, evaluate=ev.cost, ub=c0)
    assert res.lower_bound <= opt * (1 + TOL) + TOL, (res.lower_bound, opt, res.method)
    if res.proven:
        assert res.lower_bound == pytest.approx(opt, rel=1e-6, abs=1e-9), res.method
        if res.order is not None:
            assert res.order_travel == pytest.approx(ev.cost(res.order), abs=1e-9)
            assert res.order_travel == pytest.approx(opt, rel=1e-6, abs=1e-9)
        else:  # nothing better than the ub plan: it is optimal
            assert c0 == pytest.approx(opt, rel=1e-6, abs=1e-9)
    return res


@pytest.mark.parametrize("name", golden_ids())
def test_golden_bound_below_optimum_and_exact_meets_it(name):
    (sc,) = tp.load_instances(GOLDEN / name)
    world = tp.World.from_scenario(sc)
    lp_res, opt = _check(world, exact=False)
    assert lp_res.converged
    ex_res, _ = _check(world, exact=True)
    assert ex_res.proven and ex_res.lower_bound >= lp_res.lower_bound - 1e-9
    assert _check_real(world).proven


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(tiny_scenarios(max_objects=4, max_obstacles=8, reach=(1, 2)))
def test_random_bound_below_optimum(sc):
    if not feasible(sc):
        return
    world = tp.World.from_scenario(sc)
    _check(world, exact=True)


@settings(max_examples=20, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(tiny_scenarios(max_objects=4, max_obstacles=8, reach=(1, 2)))
def test_random_real_bound_below_optimum_and_proven_is_the_optimum(sc):
    if not feasible(sc):
        return
    _check_real(tp.World.from_scenario(sc))


def test_any_duals_give_a_valid_bound():
    """The Lagrangian value is a bound for *any* duals (that is what makes an unfinished loop safe)."""
    (sc,) = tp.load_instances(GOLDEN / golden_ids()[3])
    world = tp.World.from_scenario(sc)
    ev, sm, opt, order = _setup(world)
    lp = PortLP(port_graph(sm))
    lp.seed_arcs(4, order)
    lp.add_cuts([np.arange(world.n_objects) % 2 == 0])
    rng = np.random.default_rng(0)
    n_rows = lp.n_base + len(lp.cut_sets)
    for _ in range(200):
        duals = rng.normal(0, 20, n_rows)
        assert lp.lagrangian(lp.reduced_costs(duals)) <= opt + 1e-9


@pytest.mark.parametrize("name", golden_ids()[:6])
def test_assignment_lagrangian_valid_for_any_duals(name):
    """The assignment Lagrangian (more rows kept) is a bound for any duals, and never below the
    plain Lagrangian of the same duals."""
    (sc,) = tp.load_instances(GOLDEN / name)
    world = tp.World.from_scenario(sc)
    ev, sm, opt, order = _setup(world)
    lp = PortLP(port_graph(sm))
    lp.seed_arcs(4, order)
    if world.n_objects > 1:
        lp.add_cuts([np.arange(world.n_objects) % 2 == 0])
    rng = np.random.default_rng(1)
    n_rows = lp.n_base + len(lp.cut_sets)
    for scale in (0.0, 5.0, 20.0):
        for _ in range(30):
            parts = lp.reduced_costs(rng.normal(0, scale, n_rows))
            la = lp.lagrangian_assignment(parts)
            assert la <= opt + 1e-9
            assert la >= lp.lagrangian(parts) - 1e-9


def _blocking_world():
    """A corridor whose objects block each other: the static model (objects do not block) is below."""
    objs = (tp.ObjectSpec((3, 1), "toss", "bin"), tp.ObjectSpec((5, 1), "place", "box"),
            tp.ObjectSpec((7, 1), "toss", "bin"), tp.ObjectSpec((2, 3), "place", "box"))
    walls = tuple((x, 0) for x in range(1, 10)) + tuple((x, 2) for x in range(1, 10) if x != 8)
    sc = tp.Scenario(width=11, height=5, start=(0, 1), receptacles=(("bin", (10, 1)), ("box", (0, 4))),
                     objects=objs, obstacles=walls, name="corridor")
    return tp.World.from_scenario(sc)


def test_bound_below_replayed_optimum_where_objects_block():
    world = _blocking_world()
    ev, sm, opt, order = _setup(world)
    res = certify(sm, order, exact=True)
    plan = tp.make_planner("vi").plan(tp.CleanupMDP(world))
    t_opt = tp.simulate(world, plan.actions).t_total
    assert res.lower_bound * world.s_per_cell + world.t_handling <= t_opt + 1e-6
    # blocking makes the real optimum dearer than the static one here: the bound is strictly below
    assert res.static_optimum < opt - 1e-6


def test_scipy_backend_agrees_with_highspy():
    pytest.importorskip("highspy")
    (sc,) = tp.load_instances(GOLDEN / golden_ids()[5])
    world = tp.World.from_scenario(sc)
    ev, sm, opt, order = _setup(world)
    a, _ = lp_bound(sm, order=order, backend="highspy")
    b, _ = lp_bound(sm, order=order, backend="scipy")
    assert a.converged and b.converged
    assert a.lower_bound == pytest.approx(b.lower_bound, rel=1e-7, abs=1e-7)


def test_exact_stage_through_scipy_agrees_with_highspy(monkeypatch):
    """The exact stage's MIP runs through highspy (it keeps to its time limit); SciPy's ``milp`` is
    the fallback without it: the same optimum, the same bound."""
    import tidyplan.search.port_bound_exact as pbe

    (sc,) = tp.load_instances(GOLDEN / golden_ids()[11])
    world = tp.World.from_scenario(sc)
    ev, sm, opt, order = _setup(world)
    a = certify(sm, order, exact=True, evaluate=ev.cost, ub=opt)
    monkeypatch.setattr(pbe, "_milp", pbe._milp_scipy)
    b = certify(sm, order, exact=True, evaluate=ev.cost, ub=opt)
    assert a.proven and b.proven
    assert a.lower_bound == pytest.approx(b.lower_bound, rel=1e-9) == pytest.approx(opt, rel=1e-6)
    assert a.static_optimum == pytest.approx(b.static_optimum, rel=1e-9)


def _assignment_mip(n: int = 6):
    """A small assignment problem as a 0/1 MIP (enough work for HiGHS to run tasks): (its value, the
    optimum by SciPy's assignment)."""
    from scipy.optimize import linear_sum_assignment
    from scipy.sparse import csr_matrix

    import tidyplan.search.port_bound_exact as pbe

    c = np.random.default_rng(0).random((n, n))
    rows = [np.kron(np.eye(n)[i], np.ones(n)) for i in range(n)] + [np.kron(np.ones(n), np.eye(n)[i]) for i in range(n)]
    value = pbe._milp(c.ravel(), csr_matrix(np.array(rows)), np.ones(2 * n), np.ones(2 * n), 10.0)[1]
    r, k = linear_sum_assignment(c)
    return value, float(c[r, k].sum())


def _fork_child_mip(q):
    q.put(_assignment_mip())


def test_a_forked_worker_solves_a_mip_after_its_parent_did():
    """HiGHS's MIP runs tasks on a process-wide thread pool; a child forked while it lived (tidyplan
    run's worker pool, forked after the warm-up's LPs and MIPs) spun forever in its first MIP.
    ``port_lp.highs_fork_safe`` stops the pool before every fork."""
    import multiprocessing

    pytest.importorskip("highspy")
    if "fork" not in multiprocessing.get_all_start_methods():
        pytest.skip("no fork on this platform")
    (sc,) = tp.load_instances(GOLDEN / golden_ids()[5])
    world = tp.World.from_scenario(sc)
    ev, sm, opt, order = _setup(world)
    assert certify(sm, order, exact=True).proven  # an LP and a MIP in this process
    value, best = _assignment_mip()
    assert value == pytest.approx(best)
    ctx = multiprocessing.get_context("fork")
    q = ctx.Queue()
    child = ctx.Process(target=_fork_child_mip, args=(q,))
    child.start()
    child.join(120)  # a hang guard, not a timing: the MIP takes milliseconds
    alive = child.is_alive()
    if alive:
        child.kill()
    assert not alive, "the forked child hung in its MIP"
    value, best = q.get(timeout=10)
    assert value == pytest.approx(best)


@pytest.mark.parametrize("seed", [0, 1])
def test_prove_mode_optimal_means_bound_meets_replay(seed):
    sc = tp.scenario_instances(tp.parse_scenario({
        "name": "prove", "grid": {"size": 24}, "receptacles": ["bin", "box"],
        "random": {"objects": 12, "toss": 6, "seed": seed, "episodes": 1}}), path="<test>")[0]
    world = tp.World.from_scenario(sc)
    mdp = tp.CleanupMDP(world)
    # bound_max_s: the exact stage goes on (excluding evaluated orders) until the bound is met or
    # this many seconds pass; what is asserted below holds however far it got
    plan = tp.make_planner("ordering", exact_max_s=0.0, prove=True, bound_max_s=1.0).plan(
        mdp, tp.Budget(iterations=600))
    t = tp.simulate(world, plan.actions).t_total
    assert t == pytest.approx(plan.stats["t_total"], abs=1e-6)
    lb = plan.stats["lower_bound"]
    assert lb <= t * (1 + 1e-9)
    opt, _ = solve_exact(world)
    assert lb <= opt * world.s_per_cell + world.t_handling + 1e-6
    if plan.optimal:
        assert (t - lb) / t <= 1e-6
        assert t == pytest.approx(opt * world.s_per_cell + world.t_handling, rel=1e-6)
    assert plan.stats["lower_bound_method"]


@pytest.mark.parametrize("size,seed", [(60, 0), (40, 1)])
def test_prove_mode_returns_the_order_attaining_the_bound(size, seed):
    """Issue 24: exact mode proved a bound and returned another order. On 60x60/12 (seed 0) the
    static model's optimum is the real optimum, but the order branch-and-bound found is blocked on
    the real floor and the search's order is 0.16% dearer: it returned that one, not optimal. On
    40x40/12 (seed 1) blocking puts every real plan above the static optimum, so the bound stopped
    0.56% short of the search's (optimal) plan. Now each order branch-and-bound finds is evaluated
    exactly and, unless it meets the bound, excluded: the bound rises until an order attains it."""
    data = {"grid": {"size": size}, "receptacles": ["drawer", "closet", "recycling_bin", "storage_box"],
            "random": {"objects": 12, "toss": 6, "seed": seed, "episodes": 1}}
    (sc,) = tp.scenario_instances(tp.parse_scenario(data), path="<test>")
    world = tp.World.from_scenario(sc)
    plan = tp.make_planner("ordering", exact_max_s=0.0, prove=True).plan(tp.CleanupMDP(world),
                                                                        tp.Budget(iterations=2000))
    t = tp.simulate(world, plan.actions).t_total
    assert t == pytest.approx(plan.stats["t_total"], abs=1e-6)
    opt, _ = solve_exact(world)
    t_opt = opt * world.s_per_cell + world.t_handling
    assert plan.optimal, plan.stats["lower_bound_method"]
    assert plan.stats["lower_bound"] == pytest.approx(t, rel=1e-6)
    assert t == pytest.approx(t_opt, rel=1e-9)
    assert plan.stats["port_bound"]["orders_evaluated"] >= 2  # the first order found was not the answer


def test_record_certificate_fields():
    from tidyplan.study.runner import RunTask, execute

    (sc,) = tp.load_instances(GOLDEN / golden_ids()[2])
    for name in ("vi", "ordering"):
        rec = execute(RunTask(sc, name, name, {}, None, "default"))
        assert rec.lower_bound is not None and rec.certified_gap is not None and rec.bound_method
        if rec.optimal:
            assert rec.certified_gap == 0.0 and rec.bound_method.startswith("proven optimal")
            assert rec.lower_bound == pytest.approx(rec.t_total)
        assert rec.lower_bound <= rec.t_total + 1e-9 and math.isfinite(rec.lower_bound)
