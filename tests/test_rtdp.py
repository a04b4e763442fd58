"""The labelled-RTDP planner ``rtdp`` and its admissible heuristics: golden optima, an independent
brute force on random tiny scenarios (value and admissibility), anytime answers, determinism; and
under slip and grasp_fail: expected values against the exact solver, admissibility at every state,
the closed-loop controller against Monte Carlo."""

from __future__ import annotations

import dataclasses
import heapq
import itertools
import json
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import tidyplan as tp
from tidyplan.study.closed_loop import run_episode
from tidyplan.model.dynamics import Dynamics
from tidyplan.search.heuristics import HeuristicCut, build_heuristic, built_kind, heuristic_value, kind_name, layout
from tidyplan.model.mdp import State
from tidyplan.planners.rtdp.planner import RTDPPlanner, greedy_from, vi_state_count
from tidyplan.planners.vi.stochastic import solve_expected_values

from strategies import feasible, tiny_scenarios

GOLDEN = Path(__file__).parent / "data" / "golden"
FIGURES = {f["file"]: f for f in json.loads((GOLDEN / "figures.json").read_text())}
SETTINGS = settings(max_examples=120, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


def golden_mdp(name: str) -> tp.CleanupMDP:
    return tp.CleanupMDP(tp.World.from_scenario(tp.load_instances(GOLDEN / name)[0]))


def exact_cost_to_go(mdp: tp.CleanupMDP) -> dict:
    """V*(s) for every state reachable from the start: plain-Python forward enumeration over
    legal_actions/step, then Dijkstra backwards from the terminal states (absent = dead end)."""
    s0 = mdp.initial_state
    pred = defaultdict(list)
    seen, stack = {s0}, [s0]
    while stack:
        s = stack.pop()
        if mdp.is_terminal(s):
            continue
        for a in mdp.legal_actions(s):
            s2, sec = mdp.step(s, int(a))
            pred[s2].append((s, sec))
            if s2 not in seen:
                seen.add(s2)
                stack.append(s2)
    tie = itertools.count()
    dist = {}
    heap = [(0.0, next(tie), s) for s in seen if mdp.is_terminal(s)]
    while heap:
        d, _, s = heapq.heappop(heap)
        if s in dist:
            continue
        dist[s] = d
        for p, sec in pred[s]:
            if p not in dist:
                heapq.heappush(heap, (d + sec, next(tie), p))
    return {s: dist.get(s, np.inf) for s in seen}


# ----------------------------------------------------------------------------- golden optima
@pytest.mark.parametrize("name", sorted(FIGURES))
def test_rtdp_proves_every_golden_optimum_at_defaults(name):
    mdp = golden_mdp(name)
    plan = tp.make_planner("rtdp").plan(mdp)
    res = tp.simulate(mdp.world, plan.actions)
    exact = FIGURES[name]["exact_t_total"]
    st = plan.stats
    assert plan.optimal and plan.planner == "rtdp" and st["stop"] == "solved"
    assert res.t_total == pytest.approx(exact, abs=1e-6)
    assert st["value"] == pytest.approx(exact, abs=1e-6)
    assert st["lower_bound"] <= res.t_total + 1e-9 and st["h0"] <= st["lower_bound"] + 1e-9
    assert 0 < st["states_touched"] <= st["vi_states"] and st["trials"] >= 1
    assert st["heuristic"] == "relaxed" and st["fallback_actions"] == 0
    json.dumps(st)  # records are JSON


def test_vi_state_count_matches_an_enumeration():
    mdp = golden_mdp("golden-00.yaml")  # 3 objects, 2 of them place objects
    world, n = mdp.world, mdp.n_objects
    statuses = [(d, k) for d in range(1 << n) for k in [-1] + list(range(n))
                if k < 0 or (not world.obj_toss[k] and not (d >> k) & 1)]
    assert vi_state_count(world) == world.n_cells * len(statuses) == 64 * 16


# ----------------------------------------------------------------------------- brute force
@SETTINGS
@given(tiny_scenarios(min_side=4, max_side=6, max_objects=3, max_obstacles=6, reach=(1, 2)))
def test_rtdp_value_equals_brute_force_and_heuristics_are_admissible(sc):
    assume(feasible(sc))
    mdp = tp.CleanupMDP(tp.World.from_scenario(sc))
    exact = exact_cost_to_go(mdp)
    v0 = exact[mdp.initial_state]
    plan = RTDPPlanner().plan(mdp)
    assert plan.optimal
    assert plan.stats["value"] == pytest.approx(v0, abs=1e-6)
    assert tp.simulate(mdp.world, plan.actions).t_total == pytest.approx(v0, abs=1e-6)
    relaxed, max_leg = build_heuristic(mdp, "relaxed"), build_heuristic(mdp, "max_leg")
    for s, v in exact.items():
        hr, hm = heuristic_value(relaxed, s), heuristic_value(max_leg, s)
        assert hr <= v + 1e-9, (s, hr, v)
        assert hm <= hr + 1e-9, (s, hm, hr)  # the relaxed optimum dominates any single job
        if mdp.is_terminal(s):
            assert hr == hm == 0.0


@SETTINGS
@given(tiny_scenarios(min_side=4, max_side=5, max_objects=2, max_obstacles=4))
def test_weaker_heuristics_and_python_backend_reach_the_same_optimum(sc):
    assume(feasible(sc))
    mdp = tp.CleanupMDP(tp.World.from_scenario(sc))
    v0 = exact_cost_to_go(mdp)[mdp.initial_state]
    for planner in (RTDPPlanner(heuristic="zero"), RTDPPlanner(heuristic="max_leg", backend="python")):
        plan = planner.plan(mdp)
        assert plan.optimal and plan.stats["value"] == pytest.approx(v0, abs=1e-6)
        assert tp.simulate(mdp.world, plan.actions).t_total == pytest.approx(v0, abs=1e-6)


def test_dead_end_pick_is_recognised():
    """Picking the place object first traps the robot: the toss object blocks the corridor to the
    receptacle and the gripper is full. Both the cheap first pick (h = 0) and the relaxed bound,
    which ignores blocking, lure RTDP there; the dead-end check must value it +inf."""
    walls = tuple((x, y) for x in range(2, 7) for y in (0, 2) if x < 6) + ((6, 0), (6, 2))
    sc = tp.Scenario(width=7, height=3, start=(0, 1), receptacles=(("bin", (6, 1)),), obstacles=walls,
                     objects=(tp.ObjectSpec((0, 2), "place", "bin"), tp.ObjectSpec((3, 1), "toss", "bin")))
    assert feasible(sc)
    mdp = tp.CleanupMDP(tp.World.from_scenario(sc))
    v0 = exact_cost_to_go(mdp)[mdp.initial_state]
    s_per_cell = mdp.world.s_per_cell
    assert v0 == pytest.approx(7 * s_per_cell + 4.0 + 2 * 2.5)  # 2 cells, toss, 1 back, pick, 4, place
    for h in ("zero", "relaxed"):
        plan = RTDPPlanner(heuristic=h).plan(mdp, tp.Budget(iterations=10_000))
        assert plan.optimal and tp.simulate(mdp.world, plan.actions).t_total == pytest.approx(v0, abs=1e-6)


# ----------------------------------------------------------------------------- anytime answers
def test_budget_exhaustion_returns_a_valid_non_optimal_plan():
    mdp = golden_mdp("golden-11.yaml")  # the relaxed bound is 2.6 s short here: one trial is not enough
    exact = FIGURES["golden-11.yaml"]["exact_t_total"]
    plan = RTDPPlanner().plan(mdp, tp.Budget(iterations=1))
    res = tp.simulate(mdp.world, plan.actions)
    st = plan.stats
    assert not plan.optimal and st["stop"] == "budget" and st["trials"] == 1
    assert st["lower_bound"] <= exact + 1e-9 <= res.t_total + 2e-9
    assert res.t_total == pytest.approx(st["plan_cost"], abs=1e-6)
    assert res.t_total <= FIGURES["golden-11.yaml"]["greedy_t_total"] + 1e-9


def test_looping_policy_is_completed_and_state_guard_stops():
    mdp = golden_mdp("golden-08.yaml")
    # h = 0 and one trial: the greedy policy of such values loops, so the baseline finishes it.
    plan = RTDPPlanner(heuristic="zero").plan(mdp, tp.Budget(iterations=1))
    assert not plan.optimal and plan.stats["plan_source"] in ("policy+greedy", "greedy")
    tp.simulate(mdp.world, plan.actions)
    guarded = RTDPPlanner(heuristic="max_leg", max_states=500).plan(mdp, tp.Budget(seconds=60))
    assert not guarded.optimal and guarded.stats["stop"] == "max_states"
    tp.simulate(mdp.world, guarded.actions)


def test_seconds_budget_with_an_injected_clock():
    ticks = itertools.count(step=10.0)
    plan = RTDPPlanner().plan(golden_mdp("golden-11.yaml"), tp.Budget(seconds=5.0, clock=lambda: next(ticks)))
    assert plan.stats["trials"] == 0 and not plan.optimal
    tp.simulate(golden_mdp("golden-11.yaml").world, plan.actions)


def test_greedy_from_start_is_the_baseline():
    for name in ("golden-00.yaml", "golden-09.yaml"):
        mdp = golden_mdp(name)
        assert greedy_from(mdp, mdp.initial_state) == list(tp.make_planner("greedy").plan(mdp).actions)


# ----------------------------------------------------------------------------- determinism and API
def test_fixed_seed_is_deterministic_and_backends_agree():
    mdp = golden_mdp("golden-11.yaml")
    keys = ("states_touched", "trials", "backups", "value", "states_solved")
    a, b = RTDPPlanner(seed=3).plan(mdp), RTDPPlanner(seed=3).plan(mdp)
    py = RTDPPlanner(seed=3, backend="python").plan(mdp)
    assert np.array_equal(a.actions, b.actions) and np.array_equal(a.actions, py.actions)
    assert [a.stats[k] for k in keys] == [b.stats[k] for k in keys] == [py.stats[k] for k in keys]
    cut = [RTDPPlanner(seed=3).plan(mdp, tp.Budget(iterations=7)) for _ in range(2)]
    assert np.array_equal(cut[0].actions, cut[1].actions) and cut[0].stats["value"] == cut[1].stats["value"]


def test_callable_heuristic_runs_on_the_python_backend():
    mdp = golden_mdp("golden-00.yaml")
    plan = RTDPPlanner(heuristic=lambda m, s: 0.0).plan(mdp)
    assert plan.optimal and plan.stats["backend"] == "python"
    assert tp.simulate(mdp.world, plan.actions).t_total == pytest.approx(FIGURES["golden-00.yaml"]["exact_t_total"],
                                                                        abs=1e-6)
    with pytest.raises(ValueError):
        RTDPPlanner(heuristic=lambda m, s: 0.0, backend="numba").plan(mdp)
    with pytest.raises(ValueError):
        build_heuristic(mdp, "nope")


def test_relaxed_falls_back_to_max_leg_when_its_table_is_too_big():
    mdp = golden_mdp("golden-00.yaml")
    assert build_heuristic(mdp, "relaxed", max_entries=10).kind == build_heuristic(mdp, "max_leg").kind


def test_too_many_objects_for_a_key_is_refused():
    cells = [(x, y) for y in range(64) for x in range(64)][2:48]
    sc = tp.Scenario(width=64, height=64, start=(0, 0), receptacles=(("r", (1, 0)),),
                     objects=tuple(tp.ObjectSpec(c, "toss", "r") for c in cells))
    with pytest.raises(tp.PlannerRefusedError, match="bits"):
        RTDPPlanner().plan(tp.CleanupMDP(tp.World.from_scenario(sc)))


# ----------------------------------------------------------------------------- stochastic dynamics
NOISE = [(0.1, 0.1), (0.2, 0.3), (0.15, 0.2)]


def noisy_mdp(sc: tp.Scenario, slip: float, grasp_fail: float, toss_miss: float = 0.0) -> tp.CleanupMDP:
    return tp.CleanupMDP(tp.World.from_scenario(dataclasses.replace(sc, dynamics=Dynamics(slip, grasp_fail,
                                                                                          toss_miss))))


def golden_noisy(name: str, slip: float, grasp_fail: float) -> tp.CleanupMDP:
    return noisy_mdp(tp.load_instances(GOLDEN / name)[0], slip, grasp_fail)


def finite_states(mdp: tp.CleanupMDP, table):
    """Every (state, exact expected value) the exact solver holds with a finite value."""
    n, world = mdp.n_objects, mdp.world
    statuses = [(d, k) for d in range(1 << n) for k in [-1] + list(range(n))
                if k < 0 or (not world.obj_toss[k] and not (d >> k) & 1)]
    for d, k in statuses:
        row = table.values[table.status_row(d, k)]
        for c in np.flatnonzero(np.isfinite(row)):
            yield State(int(c), d, k), float(row[c])


def assert_admissible(mdp: tp.CleanupMDP, table) -> int:
    relaxed, max_leg = build_heuristic(mdp, "relaxed"), build_heuristic(mdp, "max_leg")
    count = 0
    for s, v in finite_states(mdp, table):
        hr, hm = heuristic_value(relaxed, s), heuristic_value(max_leg, s)
        assert hr <= v + 1e-9 * max(1.0, v), (s, hr, v)
        assert hm <= hr + 1e-9, (s, hm, hr)
        count += 1
    return count


@pytest.mark.parametrize("name", [f"golden-0{i}.yaml" for i in range(4)])
@pytest.mark.parametrize("slip,grasp_fail", NOISE[:2])
def test_expected_value_equals_the_exact_solver_on_golden_files(name, slip, grasp_fail):
    mdp = golden_noisy(name, slip, grasp_fail)
    exact = solve_expected_values(mdp).value(mdp.initial_state)
    plan = RTDPPlanner().plan(mdp)
    st_ = plan.stats
    assert st_["solved"] and st_["stop"] == "solved"
    assert st_["value"] == pytest.approx(exact, rel=1e-6)
    assert st_["value"] <= exact + 1e-9 * exact  # a lower bound throughout
    assert st_["h0"] < st_["value"]  # slips cost time no bound on static travel sees
    # the trace along intended outcomes is a valid plan, but it certifies nothing under noise
    assert not plan.optimal and st_["gap"] is None
    tp.simulate(mdp.world, plan.actions)
    json.dumps(st_)


@pytest.mark.parametrize("name", [f"golden-0{i}.yaml" for i in range(4)])
def test_heuristics_admissible_for_expected_time_at_every_finite_state(name):
    slip, grasp_fail = NOISE[int(name[-6]) % len(NOISE)]
    mdp = golden_noisy(name, slip, grasp_fail)
    assert assert_admissible(mdp, solve_expected_values(mdp)) > 500


@pytest.mark.parametrize("name", [f"golden-0{i}.yaml" for i in range(4)])
def test_grasp_fail_alone_keeps_the_relaxed_bound_exact(name):
    """With slip = 0 a failed pick only repeats the pick: the expected handling t / (1 - g) is the
    whole effect, so the scaled relaxed bound stays the optimum (pins the scaling: too much and
    it is inadmissible, too little and one trial no longer proves it)."""
    mdp = golden_noisy(name, 0.0, 0.2)
    exact = solve_expected_values(mdp).value(mdp.initial_state)
    plan = RTDPPlanner().plan(mdp)
    assert plan.stats["h0"] == pytest.approx(exact, abs=1e-6)
    assert plan.stats["solved"] and plan.stats["trials"] == 1
    assert plan.stats["value"] == pytest.approx(exact, abs=1e-6)


@st.composite
def noisy_tiny(draw):
    sc = draw(tiny_scenarios(min_side=4, max_side=6, max_objects=3, max_obstacles=6, reach=(1, 2)))
    slip = draw(st.sampled_from([0.1, 0.15, 0.2]))
    grasp_fail = draw(st.sampled_from([0.1, 0.2, 0.3]))
    return sc, slip, grasp_fail


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(noisy_tiny())
def test_tiny_noisy_scenarios_value_and_admissibility(case):
    sc, slip, grasp_fail = case
    assume(feasible(sc))
    mdp = noisy_mdp(sc, slip, grasp_fail)
    table = solve_expected_values(mdp)
    exact = table.value(mdp.initial_state)
    plan = RTDPPlanner(heuristic="max_leg" if sc.reach == 2 else "relaxed").plan(mdp)
    assert plan.stats["solved"]
    assert plan.stats["value"] == pytest.approx(exact, rel=1e-6)
    assert_admissible(mdp, table)


def test_backends_agree_under_noise():
    """Same outcome order, sums and splitmix64 stream: identical partial runs."""
    mdp = golden_noisy("golden-00.yaml", 0.2, 0.3)
    keys = ("states_touched", "trials", "backups", "value", "states_solved")
    runs = [RTDPPlanner(seed=5, backend=b).plan(mdp, tp.Budget(iterations=3)) for b in ("numba", "python", "numba")]
    stats = [[r.stats[k] for k in keys] for r in runs]
    assert stats[0] == stats[1] == stats[2]
    assert all(np.array_equal(r.actions, runs[0].actions) for r in runs)
    assert not runs[0].stats["solved"] and runs[0].stats["trials"] == 3


def monte_carlo(mdp: tp.CleanupMDP, planner: RTDPPlanner, episodes: int, budget=None):
    totals, ctl = [], None
    for m in range(episodes):
        ctl = planner.controller(mdp, budget)
        totals.append(run_episode(mdp.world, ctl, np.random.default_rng(m)).t_total)
    return np.array(totals), ctl


@pytest.mark.parametrize("source,noise", [("stochastic-small.yaml", None), ("golden/golden-01.yaml", (0.2, 0.3)),
                                          ("golden/golden-02.yaml", (0.15, 0.2))])
def test_controller_monte_carlo_mean_matches_the_expected_time(source, noise):
    sc = tp.load_instances(GOLDEN.parent / source)[0]
    mdp = noisy_mdp(sc, *noise) if noise else tp.CleanupMDP(tp.World.from_scenario(sc))
    assert not mdp.dynamics.deterministic
    exact = solve_expected_values(mdp).value(mdp.initial_state)
    totals, ctl = monte_carlo(mdp, RTDPPlanner(), 200)
    assert ctl.optimal and ctl.expected_t_total == pytest.approx(exact, rel=1e-6)
    se = totals.std(ddof=1) / np.sqrt(len(totals))
    assert abs(totals.mean() - ctl.expected_t_total) <= 3 * se
    assert ctl.replans == 0  # s0 labelled: every state the episodes meet is labelled
    assert len(set(totals.round(6))) > 10  # the noise really acted


def test_controller_solves_once_per_mdp_and_matches_vi():
    mdp = golden_noisy("golden-01.yaml", 0.1, 0.1)
    planner = RTDPPlanner()
    first = planner.controller(mdp)
    backups = first.solver.backups
    second = RTDPPlanner().controller(mdp)  # equal parameters share the cache entry
    assert second.solver is first.solver and first.solver.backups == backups
    assert RTDPPlanner(seed=1).controller(mdp).solver is not first.solver
    vi = tp.make_planner("vi").controller(mdp)
    for m in range(20):  # both are greedy in the same optimal values: the same episodes
        a = run_episode(mdp.world, planner.controller(mdp), np.random.default_rng(m)).t_total
        b = run_episode(mdp.world, tp.make_planner("vi").controller(mdp), np.random.default_rng(m)).t_total
        assert a == pytest.approx(b, abs=1e-9)
    assert vi.expected_t_total == pytest.approx(first.expected_t_total, rel=1e-6)


def test_controller_with_an_unsolved_start_keeps_solving_while_it_acts():
    mdp = golden_noisy("golden-02.yaml", 0.2, 0.3)
    totals, ctl = monte_carlo(mdp, RTDPPlanner(), 3, tp.Budget(iterations=1))
    assert not ctl.optimal and ctl.replans > 0
    exact = solve_expected_values(mdp).value(mdp.initial_state)
    assert ctl.expected_t_total < exact  # V(s0) after one trial: a lower bound, not yet the value
    assert np.all(totals > 0)


def test_deterministic_controller_episode_is_the_optimal_replay():
    mdp = golden_mdp("golden-03.yaml")
    ctl = RTDPPlanner().controller(mdp)
    ep = run_episode(mdp.world, ctl, np.random.default_rng(0))
    exact = FIGURES["golden-03.yaml"]["exact_t_total"]
    assert ctl.optimal and ep.t_total == pytest.approx(exact, abs=1e-6) and ep.deviations == 0


def test_toss_miss_is_refused_naming_closed_loop_planners():
    mdp = noisy_mdp(tp.load_instances(GOLDEN / "golden-00.yaml")[0], 0.1, 0.1, toss_miss=0.1)
    for call in (lambda: RTDPPlanner().plan(mdp), lambda: RTDPPlanner().controller(mdp)):
        with pytest.raises(tp.PlannerRefusedError, match="mcts.*ordering.*greedy"):
            call()


def test_noisy_solve_is_deterministic_for_a_seed():
    mdp = golden_noisy("golden-01.yaml", 0.2, 0.3)
    keys = ("states_touched", "trials", "backups", "value")
    a, b = RTDPPlanner(seed=7).plan(mdp), RTDPPlanner(seed=7).plan(mdp)
    assert [a.stats[k] for k in keys] == [b.stats[k] for k in keys]


# ----------------------------------------------------------------------------- budget and memory contract
def ticking_clock(step: float):
    """A fake clock that advances ``step`` seconds at every read (deterministic budgets)."""
    ticks = itertools.count(step=step)
    return lambda: next(ticks)


@pytest.mark.parametrize("backend,heuristic", [("numba", "zero"), ("python", "zero")])
def test_fake_clock_stops_rtdp_inside_one_trial(backend, heuristic):
    """With h = 0 one trial on golden-08 takes 10,300 backups; a clock that says the budget is over
    after a few dozen reads must stop it inside that trial (setup included) with a valid plan."""
    mdp = golden_mdp("golden-08.yaml")
    full = RTDPPlanner(heuristic=heuristic, backend=backend).plan(mdp, tp.Budget(iterations=1))
    assert full.stats["trials"] == 1 and full.stats["backups"] == 10_300
    plan = RTDPPlanner(heuristic=heuristic, backend=backend).plan(mdp, tp.Budget(seconds=40.0,
                                                                                  clock=ticking_clock(1.0)))
    st_ = plan.stats
    assert st_["trials"] == 0 and 0 < st_["backups"] < full.stats["backups"]
    assert "the trial under way (stopped at the deadline)" in st_["budget"]["cut"]
    assert st_["budget"]["requested_s"] == 40.0 and st_["budget"]["iterations"] == 0
    assert 40.0 <= st_["budget"]["used_s"] <= 40.0 + 6  # a few clock reads after the deadline
    assert not plan.optimal and st_["stop"] == "budget"
    res = tp.simulate(mdp.world, plan.actions)
    assert res.t_total == pytest.approx(st_["plan_cost"], abs=1e-6)
    assert res.t_total <= FIGURES["golden-08.yaml"]["greedy_t_total"] + 1e-9


def test_fake_clock_cuts_the_heuristic_setup_and_returns_the_baseline():
    mdp = golden_mdp("golden-11.yaml")
    plan = RTDPPlanner().plan(mdp, tp.Budget(seconds=2.5, clock=ticking_clock(1.0)))
    st_ = plan.stats
    assert any(c.startswith("heuristic setup") for c in st_["budget"]["cut"])
    assert st_["plan_source"] == "greedy" and st_["trials"] == 0 and not plan.optimal
    assert list(plan.actions) == list(tp.make_planner("greedy").plan(mdp).actions)
    assert st_["lower_bound"] == 0.0 <= FIGURES["golden-11.yaml"]["exact_t_total"]
    tp.simulate(mdp.world, plan.actions)


def test_budgeted_heuristic_build_stops_or_falls_back():
    mdp = golden_mdp("golden-08.yaml")
    with pytest.raises(HeuristicCut):
        build_heuristic(mdp, "relaxed", stop=lambda: True)
    lay = layout(mdp)
    n_checks = len(lay.key_cell) + 2 * mdp.n_objects  # one per field, two per object (Gp, J)
    calls = itertools.count()
    cut = build_heuristic(mdp, "relaxed", stop=lambda: next(calls) >= n_checks)
    max_leg = build_heuristic(mdp, "max_leg")
    assert kind_name(cut) == "max_leg" and np.array_equal(cut.J, max_leg.J)
    assert built_kind(lay, "relaxed") == build_heuristic(mdp, "relaxed").kind
    exact = exact_cost_to_go(golden_mdp("golden-00.yaml"))
    g0 = golden_mdp("golden-00.yaml")
    chunked = build_heuristic(g0, "relaxed", stop=lambda: False)
    for s, v in exact.items():  # the chunked relaxed table is the same bound
        assert heuristic_value(chunked, s) <= v + 1e-9


def test_fake_clock_under_noise_stops_inside_the_sweeps_and_keeps_a_lower_bound():
    mdp = golden_noisy("golden-02.yaml", 0.2, 0.3)
    exact = solve_expected_values(mdp).value(mdp.initial_state)
    plan = RTDPPlanner().plan(mdp, tp.Budget(seconds=60.0, clock=ticking_clock(1.0)))
    st_ = plan.stats
    assert not st_["solved"] and st_["budget"]["cut"] and not plan.optimal
    assert st_["h0"] <= st_["value"] <= exact + 1e-9
    tp.simulate(mdp.world, plan.actions)


@pytest.mark.parametrize("name,noise", [("golden-11.yaml", None), ("golden-02.yaml", (0.2, 0.3))])
def test_resumed_kernel_calls_equal_one_call(name, noise):
    """advance() stopped after every few units of work and resumed reaches the same table as
    one uninterrupted call (same values, labels, counts)."""
    import tidyplan.planners.rtdp.kernels as K
    from tidyplan.planners.rtdp.planner import _NumbaLRTDP

    mdp = golden_noisy(name, *noise) if noise else golden_mdp(name)
    tables = build_heuristic(mdp, "relaxed")
    cb = max(1, int(mdp.world.n_cells - 1).bit_length())
    results = []
    for work in (1 << 40, 7):
        sol = _NumbaLRTDP(mdp, tables, cb, 1e-6, 1_000_000, 0)
        sid, calls, trials = sol._sid(mdp.initial_state), 0, 0
        while True:
            sol.T, sol.W, ran, status = K.advance(sol.T, sol.W, sol.M, sol.Hh, sol.P, 1e-6, np.int64(sid),
                                                  np.int64(1 << 40), np.int64(1_000_000), np.int64(work))
            calls, trials = calls + 1, trials + int(ran)
            if status != K.ST_WORK:
                break
        assert status == K.ST_SOLVED
        n = sol.touched
        results.append((calls, trials, sol.backups, n, sol.T[2][:n].copy(), sol.T[3][:n].copy()))
    (c1, *one), (c2, *many) = results
    assert c1 == 1 and c2 > 100
    assert one[:3] == many[:3]
    assert np.array_equal(one[3], many[3]) and np.array_equal(one[4], many[4])


def test_none_budget_is_the_default_and_iterations_are_trials():
    mdp = golden_mdp("golden-03.yaml")
    plan = RTDPPlanner().plan(mdp, None)
    assert plan.stats["budget"]["requested_s"] == RTDPPlanner.default_budget.seconds == 300.0
    assert plan.stats["budget"]["cut"] == [] and plan.optimal
    assert "trial" in RTDPPlanner.iteration_means and "\n" not in RTDPPlanner.iteration_means
    cut = RTDPPlanner().plan(golden_mdp("golden-11.yaml"), tp.Budget(iterations=5))
    assert cut.stats["trials"] == cut.stats["budget"]["iterations"] == 5


def huge_floor(side: int, n: int) -> tp.CleanupMDP:
    """An empty side x side floor with n objects along the top row (no feasibility flood is needed
    for the refusal; World arrays are a few bytes a cell)."""
    objs = tuple(tp.ObjectSpec((2 + 3 * i, 2), "place" if i % 2 else "toss", "r") for i in range(n))
    sc = tp.Scenario(width=side, height=side, start=(0, 0), receptacles=(("r", (side - 1, side - 1)),), objects=objs)
    return tp.CleanupMDP(tp.World.from_scenario(sc))


def test_memory_refusal_on_a_huge_floor_happens_before_allocating():
    import tracemalloc

    mdp = huge_floor(2000, 20)
    tracemalloc.start()
    try:
        with pytest.raises(tp.PlannerRefusedError, match=r"GB.*max_memory=2e\+09.*greedy.*raise max_memory"):
            RTDPPlanner().plan(mdp, tp.Budget(seconds=2))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 50e6  # nothing per cell was allocated for the refusal
    with pytest.raises(tp.PlannerRefusedError, match="max_memory"):
        RTDPPlanner().controller(mdp)


def test_max_memory_bounds_the_value_table_and_refuses_below_a_minimal_one():
    mdp = golden_mdp("golden-11.yaml")
    plan = RTDPPlanner(max_memory=8e6).plan(mdp)
    mem = plan.stats["memory"]
    assert mem["bounded"] and 8000 < mem["max_states"] < RTDPPlanner().max_states and mem["heuristic"] == "relaxed"
    assert mem["estimate_bytes"] <= 8e6
    assert plan.optimal  # golden-11 needs about 2,000 states
    small = RTDPPlanner(max_memory=8e6, heuristic="zero").plan(mdp, tp.Budget(seconds=600))
    assert small.stats["stop"] == "max_states" and small.stats["states_touched"] <= mem["max_states"] + 20
    tp.simulate(mdp.world, small.actions)
    tight = RTDPPlanner(max_memory=3e6).plan(mdp)  # the relaxed table does not fit beside a table
    assert tight.stats["memory"]["heuristic"] == "max_leg" and tight.stats["heuristic"].startswith("max_leg")
    tp.simulate(mdp.world, tight.actions)
    with pytest.raises(tp.PlannerRefusedError, match="max_memory"):
        RTDPPlanner(max_memory=1e5).plan(mdp)
