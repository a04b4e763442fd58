"""The port Lagrangian (search.bounds.lagrangian) never exceeds a proven optimum, for any
potentials; it starts at the job-level assignment bound, rises, and keeps to its clock."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

import tidyplan as tp
from conftest import GOLDEN, GOLDEN_FIGURES, golden_ids
from strategies import feasible, tiny_scenarios
from test_ordering_budget import FakeClock, _open_world, _replayed
from tidyplan.search.bounds import job_matrix, lower_bound_cells
from tidyplan.search.bounds.relaxations import octile_job_model
from tidyplan.search.bounds.lagrangian import PortLagrangian, lagrangian_bound
from tidyplan.search.evaluate import OrderEvaluator
from tidyplan.search.heldkarp import solve_exact
from tidyplan.search.port_model import build_static
from tidyplan.search.surrogate import tour_cost

TOL = 1e-7


def _setup(world):
    ev = OrderEvaluator(world)
    sm = build_static(world, ev.comp)
    opt, order = solve_exact(world, ev)
    return sm, opt, order


def _ub(sm, order) -> float:
    return float(tour_cost(np.asarray(order, dtype=np.int64), *sm.arrays))


@pytest.mark.parametrize("cuts,iterations", [(False, 60), (True, 300)])
@pytest.mark.parametrize("name", golden_ids())
def test_golden_bound_below_the_proven_optimum(name, cuts, iterations):
    """With and without the dualized subtour cuts (``tests/test_lagrangian_cut_bound.py``)."""
    (sc,) = tp.load_instances(GOLDEN / name)
    world = tp.World.from_scenario(sc)
    sm, opt, order = _setup(world)
    fig = next(f for f in GOLDEN_FIGURES if f["file"] == name)
    res = lagrangian_bound(sm, _ub(sm, order), max_iterations=iterations, cuts=cuts)
    assert res.lower_bound <= opt * (1 + TOL) + TOL, (res.lower_bound, opt)
    t_lb = res.lower_bound * world.s_per_cell + world.t_handling
    assert t_lb <= fig["exact_t_total"] + 1e-6  # the project's proven optimum of this floor
    # it starts at the job-level assignment bound (zero potentials) and never goes below it
    assert res.lower_bound >= lower_bound_cells(sm)[0] * (1 - 1e-9) - 1e-9


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(tiny_scenarios(max_objects=5, max_obstacles=8, reach=(1, 2)))
@pytest.mark.parametrize("cuts", [False, True])
def test_random_bound_below_the_dp_optimum(cuts, sc):
    """With and without the dualized subtour cuts (``tests/test_lagrangian_cut_bound.py``)."""
    if not feasible(sc):
        return
    world = tp.World.from_scenario(sc)
    sm, opt, order = _setup(world)
    res = lagrangian_bound(sm, _ub(sm, order), max_iterations=40, cuts=cuts)
    assert res.lower_bound <= opt * (1 + TOL) + TOL, (res.lower_bound, opt)


@pytest.mark.parametrize("name", golden_ids()[:6])
def test_any_potentials_give_a_valid_bound(name):
    """The subproblem's value is a bound for *any* potentials: what makes every iterate safe."""
    (sc,) = tp.load_instances(GOLDEN / name)
    world = tp.World.from_scenario(sc)
    sm, opt, order = _setup(world)
    lag = PortLagrangian(sm, _ub(sm, order))
    rng = np.random.default_rng(0)
    for scale in (1.0, 5.0, 50.0):
        for _ in range(20):
            lag.phi = rng.normal(0, scale, lag.phi.shape)
            lag.chi = rng.normal(0, scale, lag.chi.shape)
            got = lag.value()
            assert got is not None and got[0] <= opt * (1 + TOL) + TOL


def test_more_iterations_only_raise_it_and_a_resumed_run_is_the_same_run():
    world = _open_world(40, 24, seed=2)
    ev = OrderEvaluator(world)
    sm = build_static(world, ev.comp)
    ub = 1.1 * lower_bound_cells(sm)[0]
    values = [lagrangian_bound(sm, ub, max_iterations=k).lower_bound for k in (1, 5, 20, 60)]
    assert values == sorted(values)
    assert values[-1] > values[0]  # the potentials close part of the port decoupling here
    lag = PortLagrangian(sm, ub)
    lag.run(max_iterations=20)
    assert lag.run(max_iterations=40).lower_bound == values[-1]


def test_the_clock_stops_it_before_an_iteration_that_would_not_fit():
    world = _open_world(40, 24, seed=3)
    ev = OrderEvaluator(world)
    sm = build_static(world, ev.comp)
    ub = 1.1 * lower_bound_cells(sm)[0]
    clock = FakeClock(0.01)
    lag = PortLagrangian(sm, ub, clock=clock)
    t0 = clock.t
    res = lag.run(seconds=1.0)
    assert 1 <= res.iterations and not res.converged
    # the next iteration (priced by the last) did not fit; an iteration that finds a new best
    # reads the clock once more than the one it was priced by, and the run reads it once to end
    assert clock.t - t0 <= 1.0 + 3 * clock.step
    assert res.seconds <= 1.0 + 2 * clock.step
    assert all(a <= b for (_, a), (_, b) in zip(res.history, res.history[1:]))


# ----------------------------------------------------------------------------- in ordering
@pytest.mark.parametrize("name", golden_ids()[::3])
def test_ordering_with_the_lagrangian_stays_below_the_golden_optimum(name):
    (sc,) = tp.load_instances(GOLDEN / name)
    world = tp.World.from_scenario(sc)
    fig = next(f for f in GOLDEN_FIGURES if f["file"] == name)
    plan = tp.make_planner("ordering", exact_max_s=0.0, bound="lagrangian").plan(
        tp.CleanupMDP(world), tp.Budget(iterations=300))
    t = _replayed(world, plan)
    st = plan.stats
    if world.n_objects >= 2:
        assert "port Lagrangian" in st["lower_bound_method"]
        assert st["port_bound"]["rounds"] >= 1
    assert st["lower_bound"] <= fig["exact_t_total"] + 1e-6 <= t + 2e-6


@pytest.mark.parametrize("seconds,step", [(2.0, 0.002), (1.0, 0.0005)])
def test_ordering_above_the_port_lp_size_keeps_the_budget_with_the_lagrangian(seconds, step, monkeypatch):
    """Above PORT_LP_MAX_JOBS the default port bound is the Lagrangian; under a fake clock the budget
    (setup and bound included) holds, and the bound is below the replayed plan."""
    import tidyplan.planners.ordering as ordering
    from tidyplan.planners.base import grace_seconds

    monkeypatch.setattr(ordering, "PORT_LP_MAX_JOBS", 10)
    world = _open_world(40, 24, seed=4)
    clock = FakeClock(step)
    plan = tp.make_planner("ordering", exact_max_s=0.0).plan(tp.CleanupMDP(world),
                                                             tp.Budget(seconds=seconds, clock=clock))
    t = _replayed(world, plan)
    st = plan.stats
    assert st["model"] == "ports"
    assert "port Lagrangian" in st["lower_bound_method"], st["budget"]["cut"]
    assert st["lower_bound"] <= t + 1e-6 and 0.0 <= st["gap_to_lower_bound"] < 0.1
    assert st["port_bound"]["rounds"] >= 1 and st["port_bound"]["cuts"] == 0
    assert st["budget"]["used_s"] <= seconds + grace_seconds(seconds)
    assert clock.t <= seconds + grace_seconds(seconds) + 2 * step


# ----------------------------------------------------------------------------- without a static model
@pytest.mark.parametrize("name", golden_ids())
def test_the_octile_job_model_is_below_the_static_one_and_the_optimum(name):
    (sc,) = tp.load_instances(GOLDEN / name)
    world = tp.World.from_scenario(sc)
    sm, opt, order = _setup(world)
    om = octile_job_model(world, OrderEvaluator(world).comp)
    for lo, hi in zip(job_matrix(om), job_matrix(sm)):
        assert (lo <= hi + 1e-9).all()
    assert lower_bound_cells(om)[0] <= opt * (1 + TOL) + TOL


def test_a_budget_too_short_for_the_static_model_still_certifies_a_bound(monkeypatch):
    """Issue 20: where the static port model does not fit the budget, ordering still reports a
    certified bound (the assignment bound on octile port distances), within the budget."""
    import tidyplan.search.budgeted as budgeted
    from tidyplan.planners.base import grace_seconds

    monkeypatch.setattr(budgeted, "FALLBACK_WORK", 0.0)  # the large-floor path on a small floor
    world = _open_world(40, 24, seed=5)
    clock = FakeClock(0.003)
    plan = tp.make_planner("ordering", exact_max_s=0.0).plan(tp.CleanupMDP(world), tp.Budget(seconds=0.3, clock=clock))
    t = _replayed(world, plan)
    st = plan.stats
    assert st["model"] == "octile"
    assert "octile" in st["lower_bound_method"], st["budget"]["cut"]
    assert st["lower_bound"] <= t + 1e-6 and 0.0 <= st["gap_to_lower_bound"] < 0.5
    assert st["budget"]["used_s"] <= 0.3 + grace_seconds(0.3)


def test_the_warm_assignment_is_scipys_optimum_from_any_start():
    """``warm_assignment`` from any column potentials returns an optimal assignment and a dual bound
    equal to its value (and never above it), with missing arcs (inf) as the bound's W has them."""
    from scipy.optimize import linear_sum_assignment

    from tidyplan.search.bounds.lagrangian import warm_assignment

    rng = np.random.default_rng(7)
    for n in (1, 2, 5, 30, 80):
        W = rng.integers(0, 50, (n, n)).astype(float)  # ties, as on a grid
        if n > 1:
            W[rng.random((n, n)) < 0.2] = np.inf
            W[np.arange(n), rng.permutation(n)] = rng.integers(0, 50, n)  # a finite assignment exists
        fin = np.isfinite(W)
        big = 1.0 + 4.0 * np.abs(W[fin]).sum()
        r, c = linear_sum_assignment(np.where(fin, W, big))
        opt = W[r, c].sum()
        for v0 in (np.zeros(n), rng.normal(0, 30, n), rng.normal(0, 1e4, n)):
            v = v0.copy()
            col, bound = warm_assignment(W, big, v)
            assert sorted(col) == list(range(n))
            assert W[np.arange(n), col].sum() == pytest.approx(opt, abs=1e-6)
            assert bound <= opt + 1e-6 and bound == pytest.approx(opt, abs=1e-6)
