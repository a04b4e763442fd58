"""The bound without a static port model (search.bounds.octile_bound, issue 20 item 4): box-octile
legs below every static leg, an anytime assignment whose dual never exceeds the optimum, and a
bound ordering reports on every floor, however short the budget."""

import numpy as np
import pytest

import tidyplan as tp
import tidyplan.search.budgeted as budgeted
from conftest import GOLDEN, golden_ids
from test_ordering_budget import FakeClock, _open_world, _random_world, _replayed
from tidyplan.planners.base import grace_seconds
from tidyplan.search.bounds import job_matrix
from tidyplan.search.bounds.hungarian import ChunkedAssignment
from tidyplan.search.bounds.octile_bound import OctileBound, box_job_matrix, grouped_dual, octile_bound
from tidyplan.search.bounds.relaxations import octile_job_model
from tidyplan.search.evaluate import OrderEvaluator
from tidyplan.search.heldkarp import solve_exact
from tidyplan.search.port_model import build_static

TOL = 1e-7


@pytest.mark.parametrize("name", golden_ids())
def test_box_octile_legs_are_below_the_octile_and_static_ones_and_the_bound_below_the_optimum(name):
    (sc,) = tp.load_instances(GOLDEN / name)
    world = tp.World.from_scenario(sc)
    ev = OrderEvaluator(world)
    box = box_job_matrix(world, ev.comp)
    for ref in (job_matrix(octile_job_model(world, ev.comp)), job_matrix(build_static(world, ev.comp))):
        for lo, hi in zip(box, ref):
            assert (lo <= hi + 1e-9).all()
    opt, _ = solve_exact(world, ev)
    ob = OctileBound(world, ev.comp, clock=FakeClock(1e-3))
    assert ob.lower_bound <= opt * (1 + TOL) + TOL  # no assignment row yet
    assert ob.run(None) <= opt * (1 + TOL) + TOL


def test_the_chunked_assignment_bound_never_exceeds_the_optimum_and_reaches_it():
    """After every chunk of rows the dual bound is at most SciPy's optimum (missing arcs: inf), it
    never falls, and after the last row it equals the optimum; the grouped dual (identical rows
    charged their distinct smallest entries) is valid too."""
    from scipy.optimize import linear_sum_assignment

    rng = np.random.default_rng(3)
    for n in (1, 2, 7, 40, 90):
        W = rng.integers(0, 60, (n, n)).astype(float)
        if n > 1:
            W[rng.random((n, n)) < 0.15] = np.inf
            W[np.arange(n), rng.permutation(n)] = rng.integers(0, 60, n)  # a finite assignment exists
        fin = np.isfinite(W)
        r, c = linear_sum_assignment(np.where(fin, W, 1e9))
        opt = W[r, c].sum()
        asg = ChunkedAssignment(W)
        last = asg.bound()
        while True:
            b = asg.bound()
            assert b <= opt + 1e-6
            assert b >= last - 1e-6 or not asg.rows_done  # the chunks' duals need not rise strictly
            last = max(last, b)
            if asg.done:
                break
            asg.run(int(rng.integers(1, 9)))
        assert asg.bound() == pytest.approx(opt, abs=1e-6)


def test_the_grouped_dual_never_exceeds_the_optimum_for_any_rows_and_potentials():
    """Groups of rows charged their distinct smallest entries: at most SciPy's optimum for random
    (not identical) rows and random potentials, and at least the plain dual value."""
    from scipy.optimize import linear_sum_assignment

    from tidyplan.search.bounds.hungarian import dual_value

    rng = np.random.default_rng(11)
    for n in (3, 12, 60):
        base = rng.integers(0, 40, n).astype(float)
        W = base[None, :] + rng.integers(0, 5, (n, n))  # similar rows, as a receptacle's place jobs
        W[rng.random((n, n)) < 0.1] = np.inf
        W[np.arange(n), rng.permutation(n)] = rng.integers(0, 40, n)
        r, c = linear_sum_assignment(np.where(np.isfinite(W), W, 1e9))
        opt = W[r, c].sum()
        perm = rng.permutation(n)
        groups = [perm[: n // 2], perm[n // 2: n // 2 + max(1, n // 4)]]
        for scale in (0.0, 5.0, 50.0):
            v = rng.normal(0, scale, n) if scale else np.zeros(n)
            gd = grouped_dual(W, v, groups)
            assert gd <= opt + 1e-6
            assert gd >= dual_value(W, v) - 1e-6


@pytest.mark.parametrize("size,n,seed,furniture", [(30, 24, 1, True), (50, 40, 2, False), (36, 30, 3, True),
                                                   (120, 150, 4, False)])
def test_the_octile_bound_is_below_every_replayed_plan_on_random_floors(size, n, seed, furniture):
    """At every number of assignment rows (none, some, all) the bound is at most the replayed t_total
    of greedy's and ordering's plans (cells to seconds, handling added)."""
    world = _random_world(size, n, seed, furniture=furniture)
    mdp = tp.CleanupMDP(world)
    ev = OrderEvaluator(world)
    plans = [tp.make_planner("greedy").plan(mdp),
             tp.make_planner("ordering", exact_max_s=0.0, lower_bound=False, polish_evals=0).plan(mdp, tp.Budget(iterations=100))]
    best = min(tp.simulate(world, p.actions).t_total for p in plans)
    ob = OctileBound(world, ev.comp, clock=FakeClock(1e-3))
    values = [ob.lower_bound]
    ob.asg.run(n // 3)
    values.append(ob.run(0.0))
    values.append(ob.run(None))
    assert ob.asg.done and values == sorted(values)
    for v in values:
        assert v * world.s_per_cell + world.t_handling <= best + 1e-6
    # deterministic: the same floor gives the same bound
    assert octile_bound(world, ev.comp)[0] == values[-1]


def test_ordering_certifies_a_bound_when_the_model_and_the_octile_pass_do_not_fit(monkeypatch):
    """Issue 20 item 1: at 2 s on 400x400/1000 ordering cut 'lower bound (no static port model, no
    time for the octile bound)': the octile pass over n^2 P^2 port pairs and a dense assignment did
    not fit what the fallback plan left. The octile bound's setup is always run now (priced by its
    size), so a budget that leaves it no time still certifies a bound, within the budget."""
    monkeypatch.setattr(budgeted, "FALLBACK_WORK", 0.0)  # the large-floor path on a small floor
    world = _open_world(40, 24, seed=5)
    clock = FakeClock(0.005)  # main: no bound, cut 'lower bound (no static port model, no time ...)'
    plan = tp.make_planner("ordering", exact_max_s=0.0).plan(tp.CleanupMDP(world), tp.Budget(seconds=0.08, clock=clock))
    t = _replayed(world, plan)
    st = plan.stats
    assert st["model"] == "octile"
    assert "lower_bound" in st, st["budget"]["cut"]
    assert "box-octile" in st["lower_bound_method"]
    assert st["lower_bound"] <= t + 1e-6 and 0.0 <= st["gap_to_lower_bound"] < 1.0
    assert st["budget"]["used_s"] <= 0.08 + grace_seconds(0.08)


def test_a_port_lagrangian_that_cannot_start_leaves_the_octile_bound(monkeypatch):
    """Issue 20: on 1000x1000/1000 at 10 s, once the static model fitted, the bound was the port
    Lagrangian, whose first iteration (priced at about 1 s) never fitted: the run ended with no
    bound at all. The octile bound, whose setup always fits, now keeps such a run certified."""
    import tidyplan.planners.ordering as ordering

    monkeypatch.setattr(ordering, "_lagrangian_s", lambda n, P: 1e9)  # no iteration ever fits
    world = _open_world(40, 24, seed=5)
    planner = tp.make_planner("ordering", bound="lagrangian", exact_max_s=0.0)
    plan = planner.plan(tp.CleanupMDP(world), tp.Budget(iterations=200))
    st = plan.stats
    assert st["model"] == "ports"
    assert "lower_bound" in st, st["budget"]["cut"]
    assert "box-octile" in st["lower_bound_method"]
    assert any("port Lagrangian (no time for its first iteration)" in c for c in st["budget"]["cut"])
    assert st["lower_bound"] <= _replayed(world, plan) + 1e-6
