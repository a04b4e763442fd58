"""Exact order evaluation at scale (issue 20, item 3): legs decided without a search
(``order_kernels.leg_box``) give the costs of full Dijkstra legs, and their plans replay to them."""

from __future__ import annotations

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.search import OrderEvaluator, reference_cost


def _floor(seed: int, size: int = 40, n_obj: int = 12, n_obs: int = 80, reach: int = 1) -> tp.World:
    """A random open floor with scattered furniture: most legs are decided by ``leg_box``, some
    (blocked on their straight runs) by A*."""
    rng = np.random.default_rng(seed)
    obstacles = sorted({(int(x), int(y)) for x, y in zip(rng.integers(0, size, n_obs), rng.integers(0, size, n_obs))})
    data = {
        "grid": {"size": size},
        "receptacles": ["drawer", "closet", "bin"],
        "obstacles": [list(c) for c in obstacles] + [{"rect": [size // 4, size // 2, 3 * size // 4, size // 2]}],
        "random": {"objects": n_obj, "toss": n_obj // 2, "seed": seed, "episodes": 1},
        "robot": {"reach": reach},
    }
    (sc,) = tp.scenario_instances(tp.parse_scenario(data))
    return tp.World.from_scenario(sc)


@pytest.mark.parametrize("seed", range(6))
def test_costs_equal_full_dijkstra_legs_and_plans_replay(seed):
    world = _floor(seed, reach=1 + seed % 2)
    ev = OrderEvaluator(world)
    assert_orders_cost_full_dijkstra_legs(world, ev, np.random.default_rng(seed), 4)


def assert_orders_cost_full_dijkstra_legs(world, ev, rng, n_orders: int) -> np.ndarray:
    """For ``n_orders`` random orders: ``ev``'s cost equals full Dijkstra legs, its plan costs it
    and replays valid to it. Returns the last order."""
    for _ in range(n_orders):
        order = rng.permutation(world.n_objects)
        ref = reference_cost(world, order)  # a full paths.dijkstra field per leg
        cost = ev.cost(order)
        assert (np.isinf(ref) and np.isinf(cost)) or cost == pytest.approx(ref, rel=1e-12, abs=1e-9)
        travel, actions = ev.plan(order)
        if actions is None:
            assert np.isinf(ref)
            continue
        assert travel == pytest.approx(cost, rel=1e-12, abs=1e-9)
        res = tp.simulate(world, actions)
        assert res.valid
        assert res.t_total == pytest.approx(travel * world.s_per_cell + world.t_handling, rel=1e-12, abs=1e-6)
    return order


# ----------------------------------------------------------------------------- greedy's plan is the floor
def _cluttered(seed: int, size: int, n_obj: int) -> tp.World:
    """tests/test_ordering.py's cluttered floor (60 furniture cells drawn at random)."""
    rng = np.random.default_rng(seed)
    obstacles = tuple((int(x), int(y)) for x, y in zip(rng.integers(0, size, 60), rng.integers(0, size, 60)))
    data = {"grid": {"size": size}, "receptacles": ["drawer", "closet", "bin"],
            "obstacles": [list(c) for c in sorted(set(obstacles))],
            "random": {"objects": n_obj, "toss": n_obj // 2, "seed": seed, "episodes": 1}}
    (sc,) = tp.scenario_instances(tp.parse_scenario(data))
    return tp.World.from_scenario(sc)


@pytest.mark.parametrize("seed,size,n_obj", [(7, 40, 25), (35, 30, 14)])
def test_ordering_never_returns_worse_than_greedy(seed, size, n_obj):
    """Floors where one LNS iteration ends worse than greedy (before greedy's plan was the floor,
    ordering returned 2253.65 s against greedy's 2247.81 on the first, 1229.71 against 1195.36 on
    the second)."""
    world = _cluttered(seed, size, n_obj)
    mdp = tp.CleanupMDP(world)
    greedy = tp.simulate(world, tp.make_planner("greedy").plan(mdp).actions).t_total
    plan = tp.make_planner("ordering", exact_max_s=0.0, polish_evals=0, lower_bound=False).plan(
        mdp, tp.Budget(iterations=1))
    res = tp.simulate(world, plan.actions)
    assert res.t_total == pytest.approx(plan.stats["t_total"], abs=1e-6)
    assert res.t_total <= greedy + 1e-6
    floor = plan.stats["greedy_floor"]
    assert floor["won"] and plan.stats["plan"] == "greedy"
    assert floor["t_total"] == pytest.approx(greedy, abs=1e-6)


# ----------------------------------------------------------------------------- the budget contract at scale
class FakeClock:
    """A clock that advances ``step`` seconds on every read (as in tests/test_ordering_budget.py)."""

    def __init__(self, step: float):
        self.t = 0.0
        self.step = step

    def __call__(self) -> float:
        self.t += self.step
        return self.t


def _scale_floor(size: int, n_obj: int) -> tp.World:
    """benchmarks/bench_scale.py's floor: three wall segments, four receptacles, half the objects tossed."""
    q = size // 4
    walls = [[q, q, 3 * q, q], [q, 2 * q, q, 3 * q], [2 * q, 3 * q, 3 * q, 3 * q]]
    data = {"grid": {"size": size}, "receptacles": ["drawer", "closet", "recycling_bin", "storage_box"],
            "obstacles": [{"rect": w} for w in walls],
            "random": {"objects": n_obj, "toss": n_obj // 2, "seed": 1, "episodes": 1}}
    (sc,) = tp.scenario_instances(tp.parse_scenario(data))
    return tp.World.from_scenario(sc)


def _contract(world, name: str, seconds: float, step: float) -> None:
    """``name`` under a fake-clock budget: used seconds within ``s + grace``, the plan replays to its
    stats, and it is no worse than greedy's plan."""
    from tidyplan.budget import grace_seconds

    mdp = tp.CleanupMDP(world)
    plan = tp.make_planner(name).plan(mdp, tp.Budget(seconds=seconds, clock=FakeClock(step)))
    res = tp.simulate(world, plan.actions)
    assert res.t_total == pytest.approx(plan.stats["t_total"], abs=1e-6)
    assert plan.stats["budget"]["used_s"] <= seconds + grace_seconds(seconds)
    assert "greedy_floor" in plan.stats, plan.stats["budget"]["cut"]
    greedy = tp.simulate(world, tp.make_planner("greedy").plan(mdp).actions).t_total
    assert res.t_total <= greedy + 1e-6


@pytest.mark.parametrize("name", ["ordering", "lkh", "ortools"])
def test_budget_contract_and_greedy_floor_on_the_large_floor_path(name, monkeypatch):
    """The large-floor path (a fallback plan first, greedy's plan, the model if it fits) on a small floor."""
    pytest.importorskip({"lkh": "elkai", "ortools": "ortools"}.get(name, "numpy"))
    import tidyplan.search.budgeted as budgeted

    monkeypatch.setattr(budgeted, "FALLBACK_WORK", 0.0)
    _contract(_scale_floor(80, 30), name, 2.0, 0.05)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ordering", "lkh", "ortools"])
def test_budget_contract_and_greedy_floor_on_a_300x300_floor(name):
    """A step of seconds / 200 per clock read, as tests/test_ordering_budget.py (at 0.05 s per read
    ordering's last four reads after its search, 0.2 s, overran the contract by one read)."""
    pytest.importorskip({"lkh": "elkai", "ortools": "ortools"}.get(name, "numpy"))
    _contract(_scale_floor(300, 300), name, 2.0, 0.01)


# ----------------------------------------------------------------------------- resumed evaluations
@pytest.mark.parametrize("seed", range(3))
def test_a_resumed_evaluation_equals_a_fresh_one(seed):
    """Random moves (relocate, swap, reverse a window) on a random order: ``cost`` resumes at the
    first changed position and equals a fresh evaluator's full evaluation of the same order."""
    world = _floor(10 + seed, size=36, n_obj=14)
    ev = OrderEvaluator(world)
    rng = np.random.default_rng(seed)
    order = [int(j) for j in rng.permutation(world.n_objects)]
    n = len(order)
    resumed = 0
    for _ in range(25):
        a, b = sorted(int(v) for v in rng.choice(n, 2, replace=False))
        kind = rng.integers(3)
        cand = list(order)
        if kind == 0:
            cand.insert(b, cand.pop(a))
        elif kind == 1:
            cand[a], cand[b] = cand[b], cand[a]
        else:
            cand[a: b + 1] = cand[a: b + 1][::-1]
        c = ev.cost(cand)
        fresh = OrderEvaluator(world).cost(cand)
        assert (np.isinf(c) and np.isinf(fresh)) or c == pytest.approx(fresh, rel=1e-12, abs=1e-9)
        resumed += ev.resumed_at > 0
        if np.isfinite(c) and rng.random() < 0.5:
            order = cand
    assert resumed > 10  # the prefix was reused on most moves


class WorkClock(FakeClock):
    """A fake clock that also charges every order evaluation ``per_cell`` seconds per cell its legs
    touched: an evaluation that cannot be interrupted then costs on the clock what it costs on a
    large floor, so the test sees an uninterruptible step that was not priced before it started."""

    def __init__(self, step: float, per_cell: float):
        super().__init__(step)
        self.per_cell = per_cell

    def charge(self, ev) -> None:
        self.t += self.per_cell * ev.last_work


def _work_clocked(monkeypatch, per_cell: float, step: float = 1e-4) -> WorkClock:
    """A ``WorkClock`` charged by every ``OrderEvaluator`` evaluation (fresh and resumed)."""
    from tidyplan.search.evaluate import OrderEvaluator

    clock = WorkClock(step, per_cell)
    run, resumed = OrderEvaluator._run, OrderEvaluator._resumed

    def charged_run(self, *a, **k):
        res = run(self, *a, **k)
        clock.charge(self)
        return res

    def charged_resumed(self, *a, **k):
        res = resumed(self, *a, **k)
        clock.charge(self)
        return res

    monkeypatch.setattr(OrderEvaluator, "_run", charged_run)
    monkeypatch.setattr(OrderEvaluator, "_resumed", charged_resumed)
    return clock


@pytest.mark.parametrize("name", ["ordering", "lkh", "ortools"])
def test_no_unpriced_quick_plan_after_a_slow_fallback(name, monkeypatch):
    """A floor just above the fallback threshold (120x120, 300 objects) whose quick fallback plan
    takes 60% of a 2 s budget on the clock: the exact evaluation does not fit, and the final plan of
    the search's (or the solver's) order with quick legs, bounded by their measured speed, must not
    run past ``s + grace`` (it once ran unbounded: about one more fallback's seconds over)."""
    pytest.importorskip({"lkh": "elkai", "ortools": "ortools"}.get(name, "numpy"))
    from tidyplan.budget import grace_seconds

    world = _scale_floor(120, 300)
    assert world.n_cells * world.n_objects > 4e6  # the large-floor path
    clock = _work_clocked(monkeypatch, 1.2 / 217225)  # 217225 cells: the quick fallback plan's legs
    plan = tp.make_planner(name).plan(tp.CleanupMDP(world), tp.Budget(seconds=2.0, clock=clock))
    res = tp.simulate(world, plan.actions)
    assert res.valid and res.t_total == pytest.approx(plan.stats["t_total"], abs=1e-6)
    assert plan.stats["fallback_s"] >= 1.2
    assert plan.stats["budget"]["used_s"] <= 2.0 + grace_seconds(2.0), plan.stats["budget"]["cut"]


def test_the_searched_order_becomes_the_plan_when_only_quick_legs_fit(monkeypatch):
    """120x120/300 at 3 s with a quick fallback plan of 0.5 s on the clock: no exact plan fits, so
    the final plan is the searched order with quick legs, priced by the quick legs' own measured
    speed (it was once priced at the exact evaluation's half speed, given up, and the first quick
    plan returned), and it beats that first plan within the budget."""
    from tidyplan.budget import grace_seconds
    from tidyplan.search.bounds.static import octile_model
    from tidyplan.search.construct import farthest_first, insertion

    world = _scale_floor(120, 300)
    om = octile_model(world)
    first, _, _ = OrderEvaluator(world).repaired_plan(insertion(farthest_first(om), *om.arrays), quick=True)
    # 217225 cells: the quick fallback plan's legs; 10 ms a clock read keeps the search short
    clock = _work_clocked(monkeypatch, 0.5 / 217225, step=1e-2)
    plan = tp.make_planner("ordering").plan(tp.CleanupMDP(world), tp.Budget(seconds=3.0, clock=clock))
    st = plan.stats
    res = tp.simulate(world, plan.actions)
    assert res.valid and res.t_total == pytest.approx(st["t_total"], abs=1e-6)
    assert st["budget"]["used_s"] <= 3.0 + grace_seconds(3.0), st["budget"]["cut"]
    assert st["plan"] == "quick legs", st["budget"]["cut"]  # the searched order, not the first plan
    assert res.t_total < first * world.s_per_cell + world.t_handling - 1e-6


@pytest.mark.parametrize("name", ["ordering", "lkh", "ortools"])
def test_a_first_plan_over_the_whole_budget_is_returned_at_once_and_says_so(name, monkeypatch):
    """The contract's one exception: on 120x120/300 the quick fallback plan, the cheapest valid plan,
    takes 3 s of a 2 s budget on the clock. It is returned as soon as it is made, nothing else is
    started (ordering once ran its octile bound after it, a step that cannot be interrupted: here
    charged 0.5 s), and the record says so in a ``budget overrun`` cut."""
    pytest.importorskip({"lkh": "elkai", "ortools": "ortools"}.get(name, "numpy"))
    import tidyplan.planners.ordering as ordering

    world = _scale_floor(120, 300)
    clock = _work_clocked(monkeypatch, 3.0 / 217225)  # 217225 cells: the quick fallback plan's legs
    bound = ordering.lower_bound_cells

    def charged_bound(*a, **k):
        clock.t += 0.5
        return bound(*a, **k)

    monkeypatch.setattr(ordering, "lower_bound_cells", charged_bound)
    plan = tp.make_planner(name).plan(tp.CleanupMDP(world), tp.Budget(seconds=2.0, clock=clock))
    st = plan.stats
    res = tp.simulate(world, plan.actions)
    assert res.valid and res.t_total == pytest.approx(st["t_total"], abs=1e-6)
    assert st["fallback_s"] >= 3.0
    assert st["budget"]["used_s"] <= st["fallback_s"] + 0.01, st["budget"]["cut"]
    assert any(c.startswith("budget overrun: the first valid plan") for c in st["budget"]["cut"]), st["budget"]["cut"]
