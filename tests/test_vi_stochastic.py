"""vi under stochastic dynamics: exact expected times, checked against plain value iteration over
the explicit state graph and against Monte Carlo; the issue's done-when on a small scenario."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

import tidyplan as tp
from tidyplan.model.dynamics import Dynamics, outcomes
from tidyplan.planners.vi.stochastic import solve_expected_values
from tidyplan.study.runner import RunTask, execute, summarise

from conftest import DATA
from strategies import feasible, tiny_scenarios


def reference_values(mdp, iters=20_000, tol=1e-11):
    """Plain-Python value iteration over every state reachable from the start."""
    s0 = mdp.initial_state
    states, stack, succ = {s0}, [s0], {}
    while stack:
        s = stack.pop()
        if mdp.is_terminal(s):
            continue
        succ[s] = [(int(a), outcomes(mdp, s, int(a))) for a in mdp.legal_actions(s)]
        for _, outs in succ[s]:
            for _, s2, _ in outs:
                if s2 not in states:
                    states.add(s2)
                    stack.append(s2)
    # states that can finish at all (through intended outcomes; slips stay inside a layer's
    # connected area, so they cannot strand a state that can finish): the rest are dead ends.
    preds = {s: set() for s in states}
    for s, acts in succ.items():
        for _, outs in acts:
            preds[outs[0][1]].add(s)
    alive = {s for s in states if mdp.is_terminal(s)}
    frontier = list(alive)
    while frontier:
        for p in preds[frontier.pop()]:
            if p not in alive:
                alive.add(p)
                frontier.append(p)
    V = {s: (0.0 if s in alive else np.inf) for s in states}
    live_acts = {s: [outs for _, outs in acts if all(s2 in alive for _, s2, _ in outs)]
                 for s, acts in succ.items() if s in alive}
    for _ in range(iters):
        delta = 0.0
        for s, acts in live_acts.items():
            best = min(sum(p * (sec + V[s2]) for p, s2, sec in outs) for outs in acts)
            delta = max(delta, abs(best - V[s]))
            V[s] = best
        if delta < tol:
            break
    else:
        raise AssertionError("reference value iteration did not converge")
    return V


@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(tiny_scenarios(max_side=5, max_objects=2, max_obstacles=4))
def test_expected_values_match_plain_value_iteration(sc):
    if not feasible(sc):
        return
    sc = replace(sc, dynamics=Dynamics(slip=0.2, grasp_fail=0.3))
    mdp = tp.CleanupMDP(tp.World.from_scenario(sc))
    ref = reference_values(mdp)
    table = solve_expected_values(mdp)
    for s, v in ref.items():
        if np.isfinite(v):
            assert table.value(s) == pytest.approx(v, rel=1e-7, abs=1e-6)


def test_zero_noise_equals_deterministic_optimum():
    (sc,) = tp.load_instances(DATA / "golden" / "golden-03.yaml")
    mdp = tp.CleanupMDP(tp.World.from_scenario(sc))
    assert solve_expected_values(mdp).value(mdp.initial_state) == pytest.approx(185.91935222, abs=1e-6)


def test_toss_miss_is_refused_with_a_suggestion():
    (sc,) = tp.load_instances(DATA / "golden" / "golden-00.yaml")
    mdp = tp.CleanupMDP(tp.World.from_scenario(replace(sc, dynamics=Dynamics(toss_miss=0.1))))
    with pytest.raises(tp.PlannerRefusedError, match="mcts"):
        solve_expected_values(mdp)


@pytest.mark.slow
def test_done_when_vi_lowest_and_expected_matches_monte_carlo():
    """slip 0.1, grasp_fail 0.1 on a small scenario: vi has the lowest mean t_total (within CI) and
    its expected time lies within the Monte Carlo CI of its own mean."""
    (sc,) = tp.load_instances(DATA / "stochastic-small.yaml")
    assert sc.dynamics == Dynamics(0.1, 0.1, 0.0) and sc.mc_episodes == 300
    recs = [execute(RunTask(sc, p, p, {}, None, "default")) for p in ("greedy", "ordering", "mcts", "vi")]
    rows = {r["planner"]: r for r in summarise(recs)}
    vi = next(r for r in recs if r.planner == "vi")
    expected = vi.stats["mc"]["expected_t_total"]
    assert abs(vi.t_total - expected) <= rows["vi"]["ci95"]
    for name in ("greedy", "ordering", "mcts"):
        assert rows["vi"]["mean"] <= rows[name]["mean"] + rows[name]["ci95"]
        assert rows[name]["crn_diff"] is not None
    # the paired comparison vs greedy is sharper than the unpaired CI
    assert rows["vi"]["crn_ci95"] < rows["vi"]["ci95"] + rows["greedy"]["ci95"]
    assert rows["vi"]["crn_diff"] < 0
