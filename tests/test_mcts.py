"""The ``mcts`` planner: golden quality, replay, determinism, budgets, rollouts, tree reuse, primitive mode,
and the static port model used at scale.

Every figure is the simulator's ``t_total`` of the returned plan. The golden test runs all 12 files at
20k iterations per decision (about 5 s once numba's cache is warm; a cold cache compiles for about a minute).
"""

import itertools
import json

import numpy as np
import pytest

import tidyplan as tp
from conftest import GOLDEN, GOLDEN_FIGURES
from tidyplan.model.legs import plan_leg
from tidyplan.planners.mcts.jobs import JobTables, job_row, refine_order
from tidyplan.planners.mcts.porttree import port_tree
from tidyplan.planners.mcts.ports import (PortModel, chain_cost, construct_complete, insertion_complete, nn_complete,
                                 quick_insertion_complete)
from tidyplan.search.tree import Tree
from tidyplan.search import evaluate_order, evaluator_for
from tidyplan.planners.base import Budget
from tidyplan.planners.mcts.planner import MCTSPlanner


def _mdp(name):
    (sc,) = tp.load_instances(GOLDEN / name)
    world = tp.World.from_scenario(sc)
    return world, tp.CleanupMDP(world)


def _tiny():
    """6x6 room, 3 objects (1 toss, 2 place): small enough for primitive-action UCT."""
    sc = tp.Scenario(width=6, height=6, start=(0, 0),
                     receptacles=(("drawer", (5, 5)), ("bin", (5, 0))), obstacles=((2, 2), (2, 3)),
                     objects=(tp.ObjectSpec((1, 4), "toss", "bin"), tp.ObjectSpec((4, 2), "place", "drawer"),
                              tp.ObjectSpec((3, 4), "place", "drawer")))
    world = tp.World.from_scenario(sc)
    return world, tp.CleanupMDP(world)


def _brute_optimum(world):
    """Exact optimum for capacity 1: the best order, each realised by the exact layered shortest path."""
    best = np.inf
    for order in itertools.permutations(range(world.n_objects)):
        try:
            best = min(best, refine_order(world, order)[0])
        except ValueError:  # an order that cannot be done (a target still walled in)
            pass
    return best


# ----------------------------------------------------------------------------- quality
def test_golden_mean_gap_within_one_percent_at_20k_iterations():
    gaps = []
    for fig in GOLDEN_FIGURES:
        world, mdp = _mdp(fig["file"])
        plan = MCTSPlanner().plan(mdp, Budget(iterations=20_000))
        res = tp.simulate(world, plan.actions)
        assert res.valid
        assert res.t_total >= fig["exact_t_total"] - 1e-6  # nobody beats the proven optimum
        assert res.t_total <= fig["greedy_t_total"] + 1e-6
        gaps.append(res.t_total / fig["exact_t_total"] - 1.0)
    assert np.mean(gaps) <= 0.01, gaps


def test_matches_brute_force_optimum_on_random_small_instances():
    sf = tp.parse_scenario({"grid": {"size": 9}, "receptacles": ["drawer", "closet", "recycling_bin"],
                            "obstacles": [{"rect": [3, 3, 5, 4]}],
                            "random": {"objects": 4, "toss": 2, "seed": 11, "episodes": 4}})
    for sc in tp.scenario_instances(sf):
        world = tp.World.from_scenario(sc)
        plan = MCTSPlanner().plan(tp.CleanupMDP(world), Budget(iterations=2_000))
        assert tp.simulate(world, plan.actions).t_total == pytest.approx(_brute_optimum(world), abs=1e-6)


def test_more_iterations_do_not_hurt_on_a_hard_instance():
    world, mdp = _mdp("golden-08.yaml")
    t = [tp.simulate(world, MCTSPlanner(rerank=0).plan(mdp, Budget(iterations=it)).actions).t_total
         for it in (10, 20_000)]
    assert t[1] <= t[0] + 1e-9


# ----------------------------------------------------------------------------- replay and estimates
def test_plan_replays_and_refined_estimate_matches_simulator():
    world, mdp = _mdp("golden-05.yaml")
    plan = MCTSPlanner().plan(mdp, Budget(iterations=500))
    res = tp.simulate(world, plan.actions)
    assert res.valid and plan.planner == "mcts" and not plan.optimal
    assert sorted(plan.stats["order"]) == list(range(world.n_objects))
    assert plan.stats["t_refined"] == pytest.approx(res.t_total, abs=1e-6)
    assert plan.stats["t_refined"] <= plan.stats["t_model"] + 1e-9
    json.dumps(plan.stats)  # JSON-serialisable


def test_unrefined_plan_costs_exactly_the_job_model():
    world, mdp = _mdp("golden-05.yaml")
    plan = MCTSPlanner(refine=False).plan(mdp, Budget(iterations=500))
    assert tp.simulate(world, plan.actions).t_total == pytest.approx(plan.stats["t_model"], abs=1e-6)


def test_job_tables_agree_with_plan_leg():
    world, mdp = _mdp("golden-07.yaml")
    tab = JobTables(mdp)
    tab.grow(1 << tab.n)
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(200):
        done = int(rng.integers(0, 1 << tab.n))
        on = np.array([not (done >> j) & 1 for j in range(tab.n)])
        k = int(rng.integers(tab.K))
        cell = int(tab.cand[k])
        if done == (1 << tab.n) - 1 or not world.enterable(on)[cell]:
            continue
        for i in np.flatnonzero(on):
            s = job_row(*tab.args, done, int(i))
            leg = plan_leg(mdp, on, cell, int(world.obj_cell[i]))
            if world.obj_toss[i]:
                ref = np.inf if leg is None else leg.cells * world.s_per_cell + world.t_toss
                assert tab.cost[s, i, k] == pytest.approx(ref, abs=1e-9)
            elif leg is not None:
                lifted = on.copy()
                lifted[i] = False
                leg2 = plan_leg(mdp, lifted, leg.end, int(world.rec_cell[world.obj_rec[i]]))
                # the job picks from the best cell for both legs, never worse than the nearest one
                assert tab.cost[s, i, k] <= (leg.cells + leg2.cells) * world.s_per_cell + 2 * world.t_pick + 1e-9
            if np.isfinite(tab.cost[s, i, k]):
                acts, end, sec = tab.job_actions(cell, done, int(i))
                assert sec == pytest.approx(tab.cost[s, i, k]) and tab.cand[tab.end[s, i, k]] == end
                checked += 1
    assert checked > 50


def test_refine_order_is_exact_for_the_order_and_replays():
    world, _ = _mdp("golden-09.yaml")
    order = list(range(world.n_objects))
    t, acts = refine_order(world, order)
    assert tp.simulate(world, acts).t_total == pytest.approx(t, abs=1e-9)


# ----------------------------------------------------------------------------- determinism, budgets
def test_deterministic_for_a_seed():
    world, mdp = _mdp("golden-06.yaml")
    a = MCTSPlanner(seed=7, rollout="random").plan(mdp, Budget(iterations=300))
    b = MCTSPlanner(seed=7, rollout="random").plan(tp.CleanupMDP(world), Budget(iterations=300))
    assert np.array_equal(a.actions, b.actions)
    assert a.stats["root"] == b.stats["root"] and a.stats["nodes"] == b.stats["nodes"]


def test_iteration_budget_changes_between_calls():
    _, mdp = _mdp("golden-05.yaml")
    planner = MCTSPlanner()
    small = planner.plan(mdp, Budget(iterations=20))
    big = planner.plan(mdp, Budget(iterations=400))
    assert small.stats["iterations"] <= 20 * small.stats["decisions"]
    assert big.stats["iterations"] > small.stats["iterations"]
    assert sum(r["visits"] for r in small.stats["root"]) <= 20
    assert sum(r["visits"] for r in big.stats["root"]) > 20
    report = planner.plan(mdp).stats["budget"]  # the default: BudgetMeter.report() of 20k iterations per decision
    assert (report["requested_iterations"], report["requested_s"], report["cut"]) == (20_000, None, [])


def test_seconds_budget_with_an_injected_clock_is_deterministic():
    _, mdp = _mdp("golden-05.yaml")
    ticks = {"t": 0.0}

    def clock():
        ticks["t"] += 0.001
        return ticks["t"]

    runs = []
    for _ in range(2):
        ticks["t"] = 0.0
        runs.append(MCTSPlanner().plan(mdp, Budget(seconds=0.05, clock=clock)))
    assert runs[0].stats["iterations"] == runs[1].stats["iterations"] > 0
    assert np.array_equal(runs[0].actions, runs[1].actions)
    assert ticks["t"] < 0.2  # the clock is read between chunks, so the run stops near the deadline


def test_act_closed_loop_with_changing_budgets():
    world, mdp = _mdp("golden-04.yaml")
    planner = MCTSPlanner()
    ctl = planner.controller(mdp)
    s, acts, k = mdp.initial_state, [], 0
    while not mdp.is_terminal(s):
        a = ctl.act(s, Budget(iterations=200 if k % 2 else 2_000))
        s, _ = mdp.step(s, a)
        acts.append(a)
        k += 1
    res = tp.simulate(world, acts)
    greedy = tp.simulate(world, tp.make_planner("greedy").plan(mdp).actions)
    assert res.valid and res.t_total < greedy.t_total
    pol = ctl.search
    assert pol.decisions < len(acts)  # searched once per job, not per primitive step
    with pytest.raises(ValueError):
        MCTSPlanner().controller(None)


def test_act_resumes_a_carried_object():
    world, mdp = _mdp("golden-09.yaml")  # all place objects
    s = mdp.initial_state
    for a in JobTables(mdp).job_actions(s.cell, 0, 0)[0][:-1]:  # drive, pick object 0, stop before place
        s, _ = mdp.step(s, a)
    assert s.carried == 0
    planner = MCTSPlanner()
    ctl = planner.controller(mdp)
    acts = []
    while not mdp.is_terminal(s):
        a = ctl.act(s, Budget(iterations=100))
        s, _ = mdp.step(s, a)
        acts.append(a)
    assert (s.done >> 0) & 1


# ----------------------------------------------------------------------------- rollouts
def test_custom_rollout_callable_is_used():
    world, mdp = _mdp("golden-03.yaml")
    calls = []

    def estimate(m, state):
        assert m is mdp and isinstance(state, tp.State) and state.carried == -1
        calls.append(state)
        return 0.0

    plan = MCTSPlanner(rollout=estimate).plan(mdp, Budget(iterations=100))
    assert tp.simulate(world, plan.actions).valid
    assert len(calls) == plan.stats["rollout_calls"] > 0
    assert plan.stats["rollout"] == "estimate"


def test_rollout_object_number_and_random_forms():
    world, mdp = _mdp("golden-02.yaml")

    class Estimator:
        n = 0

        def estimate_value(self, m, state):
            self.n += 1
            return 10.0 * (m.n_objects - bin(state.done).count("1"))

    est = Estimator()
    for rollout in (est, 25.0, "random", "greedy"):
        plan = MCTSPlanner(rollout=rollout).plan(mdp, Budget(iterations=200))
        assert tp.simulate(world, plan.actions).valid
    assert est.n > 0
    with pytest.raises(ValueError):
        MCTSPlanner(rollout="nope").plan(mdp, Budget(iterations=10))


# ----------------------------------------------------------------------------- tree
def test_root_stats_are_inspectable():
    _, mdp = _mdp("golden-08.yaml")
    plan = MCTSPlanner().plan(mdp, Budget(iterations=1_000))
    root = plan.stats["root"]
    assert {r["job"] for r in root} <= set(range(mdp.n_objects)) and len(root) >= 2
    assert all(r["visits"] >= 1 and r["mean_cost"] >= r["best_cost"] > 0 for r in root)
    assert sum(r["visits"] for r in root) <= 1_000
    assert plan.stats["nodes"] > 0 and plan.stats["iterations"] > 0


def test_bounded_tree_reuse():
    _, mdp = _mdp("golden-11.yaml")
    full = MCTSPlanner().plan(mdp, Budget(iterations=2_000))
    bounded = MCTSPlanner(reuse_max_nodes=10).plan(mdp, Budget(iterations=2_000))
    none = MCTSPlanner(reuse_tree=False).plan(mdp, Budget(iterations=2_000))
    assert full.stats["reused_nodes"] > bounded.stats["reused_nodes"] > 0
    assert bounded.stats["reused_nodes"] <= 10 * bounded.stats["decisions"]
    assert none.stats["reused_nodes"] == 0


def test_compaction_keeps_a_consistent_subtree():
    _, mdp = _mdp("golden-08.yaml")
    planner = MCTSPlanner()
    from tidyplan.planners.mcts.exact import ExactSearch as _Search

    srch = _Search(planner, mdp)
    srch._set_root(mdp.initial_state)
    srch.search(3_000, None, None)
    t = srch.tree
    child = int(t.children[0, t.order[0, 0]])
    visits = int(t.N[child])
    new_root = t.reuse(child, 50)
    assert new_root == 0 and t.size <= 50 and t.N[0] == visits and t.parent[0] == -1
    for v in range(1, t.size):
        p = int(t.parent[v])
        assert 0 <= p < v and t.children[p, t.action[v]] == v and t.done[v] == t.done[p] | (1 << t.action[v])
    assert isinstance(t, Tree)


# ----------------------------------------------------------------------------- primitive mode, errors
def test_primitive_mode_gives_a_valid_plan_on_a_tiny_grid():
    world, mdp = _tiny()
    plan = MCTSPlanner(mode="primitive").plan(mdp, Budget(iterations=300))
    res = tp.simulate(world, plan.actions)
    assert res.valid and not plan.stats["fallback_greedy"]
    assert plan.stats["decisions"] == len(plan.actions)  # one decision per primitive action
    assert res.t_total >= _brute_optimum(world) - 1e-6
    assert {r["action"] for r in plan.stats["root"]} <= set(range(9 + world.n_objects))


def test_primitive_mode_act_is_deterministic():
    world, mdp = _tiny()
    runs = []
    for _ in range(2):
        planner, s, acts = MCTSPlanner(mode="primitive", rollout="random", seed=3), mdp.initial_state, []
        ctl = planner.controller(mdp, Budget(iterations=100))
        while not mdp.is_terminal(s) and len(acts) < 200:
            a = ctl.act(s)
            s, _ = mdp.step(s, a)
            acts.append(a)
        runs.append(acts)
    assert runs[0] == runs[1] and tp.simulate(world, runs[0]).valid


@pytest.mark.parametrize("mode", ["jobs", "primitive"])
def test_walled_in_receptacle_is_waited_for(mode):
    # Object 0's box is enclosed by the toss objects 1 and 2; picking 0 first would strand the
    # gripper in primitive mode, and a constant leaf value cannot see that.
    sc = tp.Scenario(width=6, height=4, start=(0, 0), receptacles=(("box", (5, 0)), ("bin", (0, 3))),
                     obstacles=((5, 1),), objects=(tp.ObjectSpec((1, 0), "place", "box"),
                                                   tp.ObjectSpec((4, 0), "toss", "bin"),
                                                   tp.ObjectSpec((4, 1), "toss", "bin")))
    world = tp.World.from_scenario(sc)
    for rollout in ("greedy", 5.0):
        plan = MCTSPlanner(mode=mode, rollout=rollout).plan(tp.CleanupMDP(world), Budget(iterations=200))
        assert tp.simulate(world, plan.actions).t_total == pytest.approx(_brute_optimum(world), abs=1e-6)


def test_registry_and_refusal():
    _, mdp = _mdp("golden-00.yaml")
    assert isinstance(tp.make_planner("mcts", c=0.5), MCTSPlanner)
    with pytest.raises(tp.PlannerRefusedError, match="ordering"):
        MCTSPlanner(max_objects=2).plan(mdp)
    with pytest.raises(ValueError):
        MCTSPlanner(mode="macro").plan(mdp)


# ----------------------------------------------------------------------------- static port model (scale)
def _random_world(size, objects, seed, obstacles=()):
    sf = tp.parse_scenario({"grid": {"size": size}, "receptacles": ["drawer", "closet", "recycling_bin", "storage_box"],
                            "obstacles": list(obstacles),
                            "random": {"objects": objects, "toss": objects // 2, "seed": seed, "episodes": 1}})
    (sc,) = tp.scenario_instances(sf)
    return tp.World.from_scenario(sc)


@pytest.fixture(scope="module")
def large():
    """100x100 floor, 40 objects, two blocks of furniture; its greedy t_total."""
    world = _random_world(100, 40, 3, [{"rect": [20, 30, 45, 34]}, {"rect": [60, 50, 64, 80]}])
    mdp = tp.CleanupMDP(world)
    return world, mdp, tp.simulate(world, tp.make_planner("greedy").plan(mdp).actions).t_total


def test_large_instance_plans_on_the_static_model_and_beats_greedy(large):
    world, mdp, greedy = large
    planner = MCTSPlanner()
    assert planner.model_for(world) == "static" and MCTSPlanner().model_for(_mdp("golden-11.yaml")[0]) == "exact"
    plan = planner.plan(mdp, Budget(iterations=20))
    res = tp.simulate(world, plan.actions)
    st = plan.stats
    assert res.valid and st["model"] == "static" and st["rollout"] == "ordering"
    assert sorted(st["order"]) == list(range(40)) and st["decisions"] == 40
    assert st["iterations"] == 20 * 39  # the last decision has one job left: no search
    assert st["t_refined"] == pytest.approx(res.t_total, abs=1e-6)
    assert st["t_model"] <= st["t_construction"] + 1e-9  # the committed order is never worse than the first
    assert st["t_model"] <= res.t_total + 1e-6           # the port model is a lower bound of the exact cost
    assert res.t_total < greedy
    json.dumps(st)


def test_static_model_is_deterministic_for_a_seed(large):
    world, mdp, _ = large
    runs = [MCTSPlanner(seed=5, rollout="random").plan(tp.CleanupMDP(world), Budget(iterations=15)) for _ in range(2)]
    assert np.array_equal(runs[0].actions, runs[1].actions)
    assert runs[0].stats["root"] == runs[1].stats["root"] and runs[0].stats["nodes"] == runs[1].stats["nodes"]


def test_static_seconds_budget_with_an_injected_clock(large):
    world, mdp, greedy = large
    ticks = {"t": 0.0}

    def clock():
        ticks["t"] += 0.001
        return ticks["t"]

    runs = []
    for _ in range(2):
        ticks["t"] = 0.0
        runs.append(MCTSPlanner(rollout="greedy").plan(mdp, Budget(seconds=0.5, clock=clock)))
    assert runs[0].stats["iterations"] == runs[1].stats["iterations"] > 0
    assert np.array_equal(runs[0].actions, runs[1].actions)
    assert ticks["t"] < 0.6
    assert tp.simulate(world, runs[0].actions).t_total < greedy


def test_default_budget_at_scale_is_a_seconds_budget():
    p = MCTSPlanner()
    assert p._budget(None, "static") is MCTSPlanner.static_budget and MCTSPlanner.static_budget.seconds <= 5
    # None is the only default sentinel (what `tidyplan run` passes); an explicit budget is used as given,
    # even one equal to (or identical with) the class default
    assert p._budget(MCTSPlanner.default_budget, "static") is MCTSPlanner.default_budget
    assert p._budget(Budget(iterations=20_000), "static").iterations == 20_000
    assert p._budget(Budget(iterations=7), "static").iterations == 7
    assert p._budget(None, "exact") is MCTSPlanner.default_budget


def test_static_tree_reuse_is_bounded_and_other_rollouts_run(large):
    world, mdp, _ = large
    full = MCTSPlanner(rollout="greedy").plan(mdp, Budget(iterations=60))
    bounded = MCTSPlanner(rollout="greedy", reuse_max_nodes=5).plan(mdp, Budget(iterations=60))
    assert full.stats["reused_nodes"] > bounded.stats["reused_nodes"] > 0
    assert bounded.stats["reused_nodes"] <= 5 * bounded.stats["decisions"]
    calls = []

    def estimate(m, state):
        calls.append(state)
        return 0.0

    for rollout in (estimate, 50.0):
        plan = MCTSPlanner(rollout=rollout).plan(mdp, Budget(iterations=3))
        assert tp.simulate(world, plan.actions).valid
    assert calls and all(isinstance(s, tp.State) and s.carried == -1 for s in calls)


def test_port_completions_price_their_orders_and_bound_the_exact_cost(large):
    world, mdp, _ = large
    pm = PortModel.build(world, evaluator_for(mdp).comp)
    n = world.n_objects
    done = np.zeros(n, dtype=np.bool_)
    done[[0, 5]] = True
    x0 = pm.start_vector()
    for fn in (lambda out: nn_complete(-1, x0, done, n - 2, pm.R, *pm.args, out),
               lambda out: insertion_complete(-1, x0, done, n - 2, *pm.args, out),
               lambda out: quick_insertion_complete(-1, x0, done, n - 2, pm.R, *pm.args, out)):
        out = np.empty(n, dtype=np.int64)
        cost = fn(out)
        assert sorted(out[: n - 2]) == sorted(set(range(n)) - {0, 5}) and done.sum() == 2  # flags restored
        assert cost == pytest.approx(chain_cost(-1, x0, out, n - 2, *pm.args))
    done[:] = False
    out = np.empty(n, dtype=np.int64)
    model = construct_complete(-1, x0, done, n, pm.R, *pm.args, out)
    exact, acts = evaluate_order(mdp, out)
    model_s = model * world.s_per_cell + world.t_handling
    assert model_s <= exact + 1e-6 <= 1.01 * model_s + 1e-6
    assert tp.simulate(world, acts).t_total == pytest.approx(exact, abs=1e-6)


def test_port_tree_compaction_keeps_a_consistent_subtree(large):
    world, mdp, _ = large
    from tidyplan.planners.mcts.porttree import run_chunk

    pm = PortModel.build(world, evaluator_for(mdp).comp)
    n = world.n_objects
    t = port_tree(8, pm.P)
    t.add_root(-1, floats=pm.start_vector())
    done = np.zeros(n, dtype=np.bool_)
    inc = np.empty(n, dtype=np.int64)
    inc_cost = np.array([np.inf])
    t.ensure_free(600, 1 << 20)
    run_chunk(t, 0, done, n, 500, 1.0, 1000.0, n, 0, 0.0, np.ones(1, np.uint64), pm.R, inc, inc_cost, pm.args)
    assert not done.any() and t.N[0] == 500 and np.isfinite(inc_cost[0])
    assert chain_cost(-1, pm.start_vector(), inc, n, *pm.args) == pytest.approx(inc_cost[0])  # the incumbent's cost
    child = int(t.children[0, 0])
    visits, job = int(t.N[child]), int(t.action[child])
    assert t.reuse(child, 40) == 0 and t.size <= 40 and t.N[0] == visits and t.action[0] == job
    for v in range(1, t.size):
        p = int(t.parent[v])
        assert 0 <= p < v and t.child(p, int(t.action[v])) == v and t.depth[v] == t.depth[p] + 1


def test_ordering_rollout_on_small_instances():
    for name in ("golden-05.yaml", "golden-08.yaml"):
        world, mdp = _mdp(name)
        fig = next(f for f in GOLDEN_FIGURES if f["file"] == name)
        for model in ("exact", "static"):
            plan = MCTSPlanner(rollout="ordering", model=model).plan(mdp, Budget(iterations=300))
            res = tp.simulate(world, plan.actions)
            assert res.valid and plan.stats["rollout"] == "ordering" and plan.stats["model"] == model
            assert fig["exact_t_total"] - 1e-6 <= res.t_total <= fig["greedy_t_total"] + 1e-6
            assert res.t_total <= 1.01 * fig["exact_t_total"]
    # the primitive mode takes it too (greedy leaves where the robot carries or stands on no exit port)
    world, mdp = _tiny()
    plan = MCTSPlanner(mode="primitive", rollout="ordering").plan(mdp, Budget(iterations=100))
    assert tp.simulate(world, plan.actions).valid


def test_model_choice_and_refusals(large):
    world, mdp, _ = large
    with pytest.raises(tp.PlannerRefusedError, match="static"):
        MCTSPlanner(model="exact").plan(mdp)
    with pytest.raises(tp.PlannerRefusedError, match="max_objects"):
        MCTSPlanner(max_objects=30).plan(mdp)
    with pytest.raises(ValueError):
        MCTSPlanner(model="surrogate").plan(mdp)
    with pytest.raises(ValueError):
        MCTSPlanner(mode="primitive", model="static").plan(_tiny()[1])


# ----------------------------------------------------------------------------- under noise: open-loop sampling
STOCH = GOLDEN.parent / "stochastic-small.yaml"


def _stoch(**dyn):
    """tests/data/stochastic-small.yaml, with its dynamics replaced where ``dyn`` says so."""
    import dataclasses

    (sc,) = tp.load_instances(STOCH)
    if dyn:
        sc = dataclasses.replace(sc, dynamics=dataclasses.replace(sc.dynamics, **dyn))
    world = tp.World.from_scenario(sc)
    return sc, world, tp.CleanupMDP(world)


def _episodes(world, make, m):
    from tidyplan.study.closed_loop import run_episode

    return [run_episode(world, make(), np.random.default_rng(k)) for k in range(m)]


def test_open_loop_controller_is_valid_and_no_worse_than_greedy_replanning():
    from tidyplan.study.closed_loop import ReplanController
    from tidyplan.planners.mcts.stochastic import OpenLoopController
    from tidyplan.planners.greedy import GreedyPlanner

    _, world, mdp = _stoch()
    planner = MCTSPlanner(stochastic_iterations=200)
    assert isinstance(planner.controller(mdp), OpenLoopController)
    ours = _episodes(world, lambda: planner.controller(mdp), 40)   # run_episode checks every action
    base = _episodes(world, lambda: ReplanController(GreedyPlanner()), 40)
    assert sum(e.deviations for e in ours) > 0                     # the noise did act
    d = np.array([a.t_total - b.t_total for a, b in zip(ours, base)])
    ci = 1.96 * d.std(ddof=1) / np.sqrt(len(d))
    assert d.mean() <= ci, (d.mean(), ci)                          # common random numbers: paired


def test_open_loop_controller_is_deterministic_and_handles_toss_misses():
    _, world, mdp = _stoch(toss_miss=0.3)
    planner = MCTSPlanner(stochastic_iterations=100, seed=3)
    a = _episodes(world, lambda: planner.controller(mdp), 8)
    b = _episodes(world, lambda: planner.controller(mdp), 8)
    assert [e.t_total for e in a] == [e.t_total for e in b] and [e.path for e in a] == [e.path for e in b]
    assert all(np.isfinite(e.t_total) and e.t_total > 0 for e in a)

    class Watch:  # records whether the controller ever saw a relocated object
        def __init__(self):
            self.inner, self.moved = planner.controller(mdp), False

        def act(self, view):
            self.moved |= view.objects_moved
            return self.inner.act(view)

        def notify(self, deviated):
            self.inner.notify(deviated)

    watches = [Watch() for _ in range(8)]
    it = iter(watches)
    _episodes(world, lambda: next(it), 8)
    assert any(w.moved for w in watches)   # a toss missed, the object moved, and the episode still finished


def test_sampler_at_zero_noise_is_the_exact_job_model():
    from tidyplan.study.closed_loop import ReplanController, run_episode
    from tidyplan.planners.mcts.stochastic import OpenLoopController

    _, world, mdp = _stoch(slip=0.0, grasp_fail=0.0)
    plan = MCTSPlanner().plan(mdp)
    t_plan = tp.simulate(world, plan.actions).t_total
    # without noise controller() is the deterministic plan, replayed
    ctl = MCTSPlanner().controller(mdp)
    assert isinstance(ctl, ReplanController)
    assert run_episode(world, ctl, np.random.default_rng(0)).t_total == pytest.approx(t_plan, abs=1e-9)
    # the sampling controller, forced: every sample is the exact job model's cost, so its first decision's
    # value is the model cost of the order it commits, and the realised episode is the refined plan's
    ol = OpenLoopController(mdp, 200, 1.0, 0)
    ep = run_episode(world, ol, np.random.default_rng(0))
    assert ol.decisions[0]["mean_s"] == pytest.approx(plan.stats["t_model"], abs=1e-6)
    assert ep.t_total == pytest.approx(t_plan, abs=1e-9)


def test_runner_executes_mcts_under_noise_and_large_instances_fall_back():
    import dataclasses

    from tidyplan.study.closed_loop import ReplanController
    from tidyplan.study.runner import RunTask, execute

    sc, world, mdp = _stoch()
    rec = execute(RunTask(dataclasses.replace(sc, mc_episodes=5), "mcts", "mcts", {}, None, "default"))
    assert rec.valid and rec.refused is None and len(rec.stats["mc"]["t_totals"]) == 5
    assert np.isfinite(rec.t_total)
    assert isinstance(MCTSPlanner(stochastic_max_objects=3).controller(mdp), ReplanController)
