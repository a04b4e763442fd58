"""The port Lagrangian with dualized subtour cuts (search.bounds.lagrangian, ``cuts=True``): never
above a proven optimum or a replayed plan, for any potentials and any multipliers >= 0; anytime
under an injected clock; its cut sets are the assignment's cycles. (Tiny random floors against the
DP optimum and the golden set against its proven optima: ``test_lagrangian_bound.py``'s
``test_random_bound_below_the_dp_optimum`` and ``test_golden_bound_below_the_proven_optimum``, ``cuts=True``.)"""

import numpy as np
import pytest

import tidyplan as tp
from conftest import GOLDEN, golden_ids
from test_lagrangian_bound import TOL, _setup, _ub
from test_ordering_budget import FakeClock, _open_world, _random_world
from tidyplan.search.bounds.lagrangian import PortLagrangian, subtours
from tidyplan.search.evaluate import OrderEvaluator
from tidyplan.search.port_model import build_static


def test_subtours_are_the_cycles_the_start_path_misses():
    # start -> 2 -> end; 0 <-> 3 a cycle; 1 -> 1 impossible (diagonal), so 1 -> 4 -> 1
    n = 5
    col = np.empty(n + 1, dtype=np.int64)
    col[0] = 2            # start -> job 2
    col[1 + 2] = n        # job 2 -> end
    col[1 + 0], col[1 + 3] = 3, 0
    col[1 + 1], col[1 + 4] = 4, 1
    got = sorted(tuple(S) for S in subtours(col, n))
    assert got == [(0, 3), (1, 4)]
    # a single path through every job: no subtour
    path = np.empty(n + 1, dtype=np.int64)
    path[0] = 0
    for j in range(n - 1):
        path[1 + j] = j + 1
    path[n] = n
    assert subtours(path, n) == []


def _cut_floors():
    """Golden floors whose zero-potential assignment has a subtour (so cuts are dualized there)."""
    out = []
    for name in golden_ids():
        (sc,) = tp.load_instances(GOLDEN / name)
        if tp.World.from_scenario(sc).n_objects >= 4:
            out.append(name)
    return out[:6]


@pytest.mark.parametrize("name", _cut_floors())
def test_any_potentials_and_any_cut_multipliers_give_a_valid_bound(name):
    """For any potentials, any job sets and any multipliers >= 0 the subproblem's value is at most
    the optimum: what makes every iterate safe (random sets, not only the assignment's cycles)."""
    (sc,) = tp.load_instances(GOLDEN / name)
    world = tp.World.from_scenario(sc)
    sm, opt, order = _setup(world)
    n = world.n_objects
    rng = np.random.default_rng(11)
    lag = PortLagrangian(sm, _ub(sm, order), cuts=True, max_cuts=8)
    for trial in range(60):
        scale = (0.0, 1.0, 10.0)[trial % 3]
        lag.phi = rng.normal(0, scale, lag.phi.shape)
        lag.chi = rng.normal(0, scale, lag.chi.shape)
        lag._k = 0
        lag._keys = []
        for _ in range(int(rng.integers(1, 8))):
            S = np.sort(rng.choice(n, size=int(rng.integers(1, n + 1)), replace=False)).astype(np.int64)
            k = lag._k
            lag._sets[k] = 0.0
            lag._sets[k, S] = 1.0
            lag._lam[k] = float(rng.exponential(5.0 * (1 + scale)))
            lag._keys.append(S.tobytes())
            lag._k = k + 1
        got = lag.value()
        assert got is not None and got[0] <= opt * (1 + TOL) + TOL, (got[0], opt)


@pytest.mark.parametrize("name", ["golden-01.yaml", "golden-02.yaml", "golden-05.yaml", "golden-07.yaml"])
def test_the_cuts_close_the_gap_the_port_potentials_leave(name):
    """On these golden floors the assignment with port potentials alone stays below the proven
    optimum (its subtours are free); with the cycles dualized the ascent reaches it (within 0.1%)."""
    (sc,) = tp.load_instances(GOLDEN / name)
    world = tp.World.from_scenario(sc)
    sm, opt, order = _setup(world)
    plain = PortLagrangian(sm, _ub(sm, order), cuts=False).run(max_iterations=80).lower_bound
    lag = PortLagrangian(sm, _ub(sm, order), cuts=True)
    cut = lag.run(max_iterations=300).lower_bound
    assert plain < opt - 0.5
    assert opt * (1 - 1e-3) <= cut <= opt * (1 + TOL) + TOL  # within 0.1% of it
    assert (lag.lam > 0).any()


@pytest.mark.parametrize("size,n,seed,furniture", [(30, 24, 1, True), (50, 40, 2, False), (120, 150, 4, False)])
def test_the_cut_bound_is_below_every_replayed_plan_on_random_floors(size, n, seed, furniture):
    """The bound in seconds (cells to seconds, handling added) is at most the replayed t_total of
    greedy's and ordering's plans, at every iteration."""
    world = _random_world(size, n, seed, furniture=furniture)
    mdp = tp.CleanupMDP(world)
    plans = [tp.make_planner("greedy").plan(mdp),
             tp.make_planner("ordering", exact_max_s=0.0, lower_bound=False, polish_evals=0).plan(mdp, tp.Budget(iterations=100))]
    best = min(tp.simulate(world, p.actions).t_total for p in plans)
    sm = build_static(world, OrderEvaluator(world).comp)
    travel = (best - world.t_handling) / world.s_per_cell
    lag = PortLagrangian(sm, travel, cuts=True)
    for _ in range(40):
        got = lag.value()
        assert got is not None and got[0] * world.s_per_cell + world.t_handling <= best + 1e-6
        lag.run(max_iterations=1)
        if lag.res.converged:
            break
    assert lag.res.lower_bound * world.s_per_cell + world.t_handling <= best + 1e-6


def test_the_cut_bound_is_anytime_under_an_injected_clock_and_resumes_as_one_run():
    world = _open_world(40, 24, seed=2)
    sm = build_static(world, OrderEvaluator(world).comp)
    from tidyplan.search.bounds import lower_bound_cells

    ub = 1.1 * lower_bound_cells(sm)[0]
    clock = FakeClock(0.01)
    lag = PortLagrangian(sm, ub, clock=clock, cuts=True)
    seen = []
    for secs in (0.05, 0.2, 0.5, 1.0):
        seen.append(lag.run(seconds=secs).lower_bound)
    assert seen == sorted(seen) and seen[-1] > seen[0]
    hist = [b for _, b in lag.res.history]
    assert hist == sorted(hist)
    # the same iterations in one run give the same bound (a resumed run is the same run)
    one = PortLagrangian(sm, ub, cuts=True).run(max_iterations=lag.res.iterations)
    assert one.lower_bound == lag.res.lower_bound
