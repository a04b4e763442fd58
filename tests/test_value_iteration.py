"""The exact value-iteration planner ``vi``: golden optima, an independent brute force on random tiny
scenarios, the sweep method, the paper reward and the up-front memory refusal."""

from __future__ import annotations

import heapq
import json
from collections import deque
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import tidyplan as tp
import tidyplan.planners.vi.kernels as K
from tidyplan.planners.vi.planner import (
    PAPER_REWARDS,
    ValueIterationPlanner,
    estimate_size,
    n_statuses,
    solve_values,
)

GOLDEN = Path(__file__).parent / "data" / "golden"
FIGURES = {f["file"]: f for f in json.loads((GOLDEN / "figures.json").read_text())}
SMALL_GOLDEN = ["golden-00.yaml", "golden-01.yaml", "golden-02.yaml", "golden-10.yaml"]
SETTINGS = settings(max_examples=150, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


def golden_mdp(name: str) -> tp.CleanupMDP:
    return tp.CleanupMDP(tp.World.from_scenario(tp.load_instances(GOLDEN / name)[0]))


# ----------------------------------------------------------------------------- golden optima
@pytest.mark.parametrize("name", sorted(FIGURES))
def test_layered_vi_hits_every_golden_optimum(name):
    mdp = golden_mdp(name)
    plan = tp.make_planner("vi").plan(mdp)
    res = tp.simulate(mdp.world, plan.actions)
    exact = FIGURES[name]["exact_t_total"]
    assert plan.optimal and plan.planner == "vi"
    assert res.t_total == pytest.approx(exact, abs=1e-6)
    assert res.t_total == pytest.approx(plan.stats["value"], abs=1e-6)
    assert res.t_total <= FIGURES[name]["greedy_t_total"] + 1e-9
    assert plan.stats["states"] == mdp.world.n_cells * n_statuses(mdp.n_objects, int((~mdp.world.obj_toss).sum()))
    assert plan.stats["bytes"] > 8 * plan.stats["states"] and plan.stats["solve_s"] >= 0


@pytest.mark.parametrize("name", SMALL_GOLDEN)
def test_sweep_method_agrees_with_layered(name):
    mdp = golden_mdp(name)
    layered = solve_values(mdp)
    sweep = solve_values(mdp, method="sweep")
    assert sweep.sweeps > 1 and layered.sweeps == 0
    # Same finite states, same values: both are the fixed point of the same Bellman equation.
    fin = np.isfinite(layered.values)
    assert np.array_equal(fin, np.isfinite(sweep.values))
    assert np.max(np.abs(layered.values[fin] - sweep.values[fin])) <= 1e-9
    plan = tp.make_planner("vi", method="sweep").plan(mdp)
    assert plan.optimal
    assert tp.simulate(mdp.world, plan.actions).t_total == pytest.approx(FIGURES[name]["exact_t_total"], abs=1e-6)


def test_value_table_lookup_api():
    mdp = golden_mdp("golden-01.yaml")
    table = solve_values(mdp)
    s = mdp.initial_state
    assert table.value(s) == table.values.ravel()[table.index(s)]
    assert table.value(s) == pytest.approx(FIGURES["golden-01.yaml"]["exact_t_total"], abs=1e-6)
    # Bellman: the value of a state is its best one-step backup.
    s2, sec = mdp.step(s, int(tp.make_planner("vi").plan(mdp).actions[0]))
    assert table.value(s) == pytest.approx(sec + table.value(s2), abs=1e-9)
    assert table.value(tp.State(s.cell, mdp.full_mask, -1)) == 0.0


def test_status_rows_are_a_bijection():
    sc = tp.load_instances(GOLDEN / "golden-00.yaml")[0]
    mdp = tp.CleanupMDP(tp.World.from_scenario(sc))
    table = solve_values(mdp)
    n = mdp.n_objects
    place = [i for i in range(n) if not mdp.world.obj_toss[i]]
    rows = []
    for done in range(1 << n):
        for carried in [-1] + [k for k in place if not (done >> k) & 1]:
            r = table.status_row(done, carried)
            assert tuple(K.status_of_index(np.int64(r), n, np.flatnonzero(~mdp.world.obj_toss))) == (done, carried)
            rows.append(r)
    assert sorted(rows) == list(range(table.values.shape[0]))


# ----------------------------------------------------------------------------- brute force
@st.composite
def tiny_scenarios(draw):
    w, h = draw(st.integers(4, 6)), draw(st.integers(4, 6))
    n_obj, n_rec, n_obs = draw(st.integers(1, 3)), draw(st.integers(1, 2)), draw(st.integers(0, 6))
    k = 1 + n_rec + n_obj + n_obs
    cells = draw(st.lists(st.tuples(st.integers(0, w - 1), st.integers(0, h - 1)), min_size=k, max_size=k, unique=True))
    recs = tuple((f"r{i}", cells[1 + i]) for i in range(n_rec))
    objects = tuple(
        tp.ObjectSpec(c, draw(st.sampled_from(["toss", "place"])), draw(st.sampled_from([r for r, _ in recs])))
        for c in cells[1 + n_rec:1 + n_rec + n_obj]
    )
    return tp.Scenario(width=w, height=h, start=cells[0], receptacles=recs, objects=objects,
                       obstacles=tuple(cells[1 + n_rec + n_obj:]), reach=draw(st.integers(1, 2)),
                       v_peak=draw(st.sampled_from([0.45, 1.0])), cell_m=draw(st.sampled_from([1.0, 0.5])),
                       t_toss=draw(st.sampled_from([4.0, 0.5])), t_pick=draw(st.sampled_from([2.5, 1.0])))


def feasible_mdp(sc: tp.Scenario) -> tp.CleanupMDP:
    world = tp.World.from_scenario(sc)
    assume(tp.feasibility_report(world) == ([], []))
    return tp.CleanupMDP(world)


def reachable_graph(mdp):
    """Every state reachable from the start, with its transitions [(action, seconds, next)]."""
    start = mdp.initial_state
    edges, queue = {start: None}, deque([start])
    while queue:
        s = queue.popleft()
        out = []
        if not mdp.is_terminal(s):
            for a in mdp.legal_actions(s):
                s2, sec = mdp.step(s, int(a))
                out.append((int(a), sec, s2))
                if s2 not in edges:
                    edges[s2] = None
                    queue.append(s2)
        edges[s] = out
    return edges


def brute_force_cost_to_go(mdp, edges):
    """Dijkstra backwards from the terminal states over the explicit state graph."""
    rev = {s: [] for s in edges}
    for s, out in edges.items():
        for _, sec, s2 in out:
            rev[s2].append((sec, s))
    dist = {s: 0.0 for s in edges if mdp.is_terminal(s)}
    heap = [(0.0, i, s) for i, s in enumerate(dist)]
    settled, tick = set(), len(heap)
    while heap:
        d, _, s = heapq.heappop(heap)
        if s in settled:
            continue
        settled.add(s)
        for sec, p in rev[s]:
            if d + sec < dist.get(p, np.inf):
                dist[p] = d + sec
                tick += 1
                heapq.heappush(heap, (d + sec, tick, p))
    return dist


@SETTINGS
@given(tiny_scenarios())
def test_vi_equals_brute_force_dijkstra_on_tiny_scenarios(sc):
    mdp = feasible_mdp(sc)
    edges = reachable_graph(mdp)
    dist = brute_force_cost_to_go(mdp, edges)
    table = solve_values(mdp)
    for s in edges:
        assert table.value(s) == pytest.approx(dist.get(s, np.inf), abs=1e-9), s
    plan = tp.make_planner("vi").plan(mdp)
    assert plan.stats["value"] == pytest.approx(dist[mdp.initial_state], abs=1e-9)
    assert tp.simulate(mdp.world, plan.actions).t_total == pytest.approx(plan.stats["value"], abs=1e-6)


def brute_force_paper_values(mdp, edges, gamma):
    """Plain value iteration (cost form, -rewards) on the reachable states, to 1e-13."""
    states = list(edges)
    idx = {s: i for i, s in enumerate(states)}
    m = max(1, max(len(out) for out in edges.values()))
    cost = np.full((len(states), m), np.inf)
    nxt = np.zeros((len(states), m), dtype=np.int64)
    terminal = np.array([mdp.is_terminal(s) for s in states])
    for s, out in edges.items():
        for j, (a, _, s2) in enumerate(out):
            if a < 8:
                r = PAPER_REWARDS["move"]
            elif a == 8:
                r = PAPER_REWARDS["place"]
            else:
                r = PAPER_REWARDS["toss" if mdp.world.obj_toss[a - 9] else "lift"]
            cost[idx[s], j], nxt[idx[s], j] = -r, idx[s2]
    V = np.zeros(len(states))
    for _ in range(5000):
        with np.errstate(invalid="ignore"):
            new = np.where(terminal, 0.0, np.min(cost + gamma * V[nxt], axis=1))
        fin = np.isfinite(new)
        if np.array_equal(fin, np.isfinite(V)) and np.max(np.abs(new[fin] - V[fin]), initial=0.0) < 1e-13:
            break
        V = new
    return {s: V[i] for s, i in idx.items()}


@settings(SETTINGS, max_examples=60)
@given(tiny_scenarios(), st.sampled_from([0.9, 0.5, 0.99]))
def test_paper_layered_values_equal_plain_value_iteration(sc, gamma):
    mdp = feasible_mdp(sc)
    edges = reachable_graph(mdp)
    ref = brute_force_paper_values(mdp, edges, gamma)
    table = solve_values(mdp, reward="paper", gamma=gamma)
    for s in edges:
        assert table.value(s) == pytest.approx(ref[s], abs=1e-9), s


# ----------------------------------------------------------------------------- paper reward
@pytest.mark.parametrize("method", ["layered", "sweep"])
@pytest.mark.parametrize("name", ["golden-00.yaml", "golden-02.yaml"])
def test_paper_reward_gives_a_valid_plan_no_better_than_the_optimum(name, method):
    mdp = golden_mdp(name)
    plan = tp.make_planner("vi", reward="paper", method=method).plan(mdp)
    res = tp.simulate(mdp.world, plan.actions)  # strict: raises on an invalid or unfinished plan
    assert not plan.optimal and plan.stats["reward"] == "paper" and plan.stats["gamma"] == 0.9
    assert res.t_total >= FIGURES[name]["exact_t_total"] - 1e-9
    # The return: at most every toss (+100), lift (+50) and place (+50), discounted.
    assert 0 < plan.stats["value"] < 100 * mdp.n_objects * 2


def test_paper_sweep_stops_within_its_tolerance_of_the_exact_values():
    mdp = golden_mdp("golden-09.yaml")
    exact = solve_values(mdp, reward="paper")
    for tol in (1e-3, 1e-6):
        approx = solve_values(mdp, reward="paper", method="sweep", tol=tol)
        fin = np.isfinite(exact.values)
        assert np.array_equal(fin, np.isfinite(approx.values))
        # contraction: |U_k - U*| <= gamma / (1 - gamma) * |U_k - U_{k-1}|
        assert np.max(np.abs(exact.values[fin] - approx.values[fin])) <= tol * 0.9 / 0.1 + 1e-12


# ----------------------------------------------------------------------------- refusals
def scattered(width, height, n_toss, n_place, seed=0) -> tp.Scenario:
    rng = np.random.default_rng(seed)
    idx = rng.choice(width * height, size=1 + 1 + n_toss + n_place, replace=False)
    cells = [(int(i) % width, int(i) // width) for i in idx]
    objects = tuple(tp.ObjectSpec(c, "toss" if j < n_toss else "place", "bin") for j, c in enumerate(cells[2:]))
    return tp.Scenario(width=width, height=height, start=cells[0], receptacles=(("bin", cells[1]),), objects=objects)


def test_memory_refusal_names_the_estimate_and_the_alternatives():
    world = tp.World.from_scenario(scattered(50, 50, 8, 8))
    mdp = tp.CleanupMDP(world)
    states, nbytes = estimate_size(world)
    assert states == 2500 * (2 ** 16 + 8 * 2 ** 15) and nbytes > 2e9
    with pytest.raises(tp.PlannerRefusedError) as err:
        tp.make_planner("vi").plan(mdp)
    msg = str(err.value)
    assert f"{states:,} states" in msg and f"{nbytes:,} bytes" in msg and f"{nbytes / 1e9:.2f} GB" in msg
    assert "rtdp" in msg and "mcts" in msg and "ordering" in msg


def test_max_memory_is_honoured_and_sweep_needs_two_arrays():
    mdp = golden_mdp("golden-01.yaml")
    _, layered = estimate_size(mdp.world, "layered")
    _, sweep = estimate_size(mdp.world, "sweep")
    assert sweep > layered
    tp.make_planner("vi", max_memory=layered).plan(mdp)
    with pytest.raises(tp.PlannerRefusedError, match="max_memory"):
        tp.make_planner("vi", max_memory=layered - 1).plan(mdp)
    with pytest.raises(tp.PlannerRefusedError):
        tp.make_planner("vi", method="sweep", max_memory=layered).plan(mdp)


def test_refuses_more_than_62_objects():
    mdp = tp.CleanupMDP(tp.World.from_scenario(scattered(10, 10, 40, 23)))
    with pytest.raises(tp.PlannerRefusedError, match="63 objects.*at most 62.*rtdp"):
        tp.make_planner("vi").plan(mdp)


# ----------------------------------------------------------------------------- misc
def test_registry_and_parameter_checks():
    assert "vi" in tp.available_planners()
    assert isinstance(tp.make_planner("vi"), ValueIterationPlanner)
    assert tp.make_planner("vi").params() == {"reward": "time", "method": "layered", "gamma": 0.9, "tol": 1e-3,
                                              "max_memory": 2e9}
    for bad in ({"reward": "speed"}, {"method": "fast"}, {"gamma": 0.0}, {"gamma": 1.5}, {"tol": 0.0},
                {"reward": "paper", "method": "sweep", "gamma": 1.0}):
        with pytest.raises(tp.TidyplanError):
            tp.make_planner("vi", **bad)


def test_unreachable_start_is_reported_not_looped():
    # The only object is walled in: no plan finishes (load-time feasibility would refuse this file).
    sc = tp.Scenario(width=3, height=3, start=(0, 0), receptacles=(("bin", (0, 2)),),
                     objects=(tp.ObjectSpec((2, 2), "toss", "bin"),), obstacles=((1, 1), (1, 2), (2, 1)))
    mdp = tp.CleanupMDP(tp.World.from_scenario(sc))
    with pytest.raises(tp.TidyplanError, match="no plan finishes"):
        tp.make_planner("vi").plan(mdp)
    assert solve_values(mdp).value(mdp.initial_state) == np.inf


def test_undiscounted_paper_layered_counts_steps():
    # gamma = 1: the return is the sum of the shaped rewards, the plan minimises the number of moves.
    mdp = golden_mdp("golden-00.yaml")
    plan = tp.make_planner("vi", reward="paper", gamma=1.0).plan(mdp)
    moves = int(np.sum(plan.actions < 8))
    n_toss = int(mdp.world.obj_toss.sum())
    expected = 100 * n_toss + 100 * (mdp.n_objects - n_toss) - 0.01 * moves
    assert plan.stats["value"] == pytest.approx(expected, abs=1e-9)
    tp.simulate(mdp.world, plan.actions)
