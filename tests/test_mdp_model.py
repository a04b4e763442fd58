"""The generative MDP and the simulator agree with a plain-Python reading of SPEC and keep every
invariant along random legal action sequences."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tidyplan as tp
from reference_model import blocked, ref_step
from strategies import tiny_scenarios

SETTINGS = settings(max_examples=80, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@SETTINGS
@given(tiny_scenarios(reach=(1, 2)), st.lists(st.integers(0, 10_000), min_size=1, max_size=60))
def test_random_legal_walks_keep_invariants_and_match_reference(sc, choices):
    world = tp.World.from_scenario(sc)
    mdp = tp.CleanupMDP(world)
    s = mdp.initial_state
    pos, done, carried = sc.start, frozenset(), -1
    actions, total = [], 0.0
    n = sc.n_objects
    for k in choices:
        legal = mdp.legal_actions(s)
        ref_legal = [a for a in range(9 + n) if ref_step(sc, pos, done, carried, a) is not None]
        assert list(legal) == ref_legal
        if len(legal) == 0:
            break
        a = int(legal[k % len(legal)])
        s2, sec = mdp.step(s, a)
        pos, done, carried, ref_sec = ref_step(sc, pos, done, carried, a)
        assert world.xy(s2.cell) == pos and s2.carried == carried
        assert {i for i in range(n) if (s2.done >> i) & 1} == set(done)
        assert sec == pytest.approx(ref_sec, abs=1e-12)
        # invariants: in bounds, never in a blocked cell, done only grows, at most one carried
        assert 0 <= s2.cell < world.n_cells and pos not in blocked(sc, done, carried)
        assert s2.done & s.done == s.done
        assert s2.carried == -1 or not (s2.done >> s2.carried) & 1
        actions.append(a)
        total += sec
        s = s2
        if mdp.is_terminal(s):
            break
    res = tp.simulate(world, actions, strict=False)
    if mdp.is_terminal(s):
        assert res.valid and res.t_total == pytest.approx(total, abs=1e-9)
    else:
        assert not res.valid and "not done" in res.reason
        assert res.t_travel + res.t_handling == pytest.approx(total, abs=1e-9)
    assert world.xy(res.path[-1]) == pos


@SETTINGS
@given(tiny_scenarios(), st.lists(st.integers(0, 12), min_size=1, max_size=30))
def test_simulator_rejects_exactly_what_the_reference_rejects(sc, acts):
    world = tp.World.from_scenario(sc)
    pos, done, carried = sc.start, frozenset(), -1
    first_bad = None
    for k, a in enumerate(acts):
        if len(done) == sc.n_objects:  # the plan is complete: any further action is refused
            first_bad = k
            break
        nxt = ref_step(sc, pos, done, carried, a) if a < 9 + sc.n_objects else None
        if nxt is None:
            first_bad = k
            break
        pos, done, carried, _ = nxt
    res = tp.simulate(world, acts, strict=False)
    if first_bad is not None:
        assert not res.valid
        with pytest.raises(tp.InvalidPlanError) as ei:
            tp.simulate(world, acts)
        assert ei.value.step == first_bad
    else:
        assert res.valid == (len(done) == sc.n_objects)


def test_invalid_plan_error_names_step_and_reason():
    sc = tp.Scenario(width=4, height=3, start=(0, 0), receptacles=(("bin", (3, 2)),),
                     objects=(tp.ObjectSpec((2, 0), "place", "bin"),))
    world = tp.World.from_scenario(sc)
    with pytest.raises(tp.InvalidPlanError, match=r"step 1 \(E\).*blocked"):
        tp.simulate(world, [2, 2])  # second E runs into the object
    with pytest.raises(tp.InvalidPlanError, match=r"step 0 \(pick\(0\)\).*not reached"):
        tp.simulate(world, [tp.pick(0)])
    with pytest.raises(tp.InvalidPlanError, match=r"step 0 \(place\).*empty"):
        tp.simulate(world, [tp.PLACE])
    with pytest.raises(tp.InvalidPlanError, match="not done"):
        tp.simulate(world, [2])
    # a complete plan: E, pick, NE... carried cell becomes enterable
    res = tp.simulate(world, [2, tp.pick(0), 2, 1, tp.PLACE])
    assert res.valid
    s = 2 / 0.45
    assert res.t_travel == pytest.approx(s * (2 + np.sqrt(2)))
    assert res.t_handling == pytest.approx(5.0)
    assert res.t_total == pytest.approx(res.t_travel + 5.0)
    assert res.path_length_m == pytest.approx(2 + np.sqrt(2))


def test_mdp_rejects_illegal_step_and_many_objects():
    sc = tp.Scenario(width=3, height=3, start=(0, 0), receptacles=(("bin", (2, 2)),),
                     objects=(tp.ObjectSpec((1, 1), "toss", "bin"),))
    mdp = tp.CleanupMDP(tp.World.from_scenario(sc))
    with pytest.raises(ValueError, match="illegal"):
        mdp.step(mdp.initial_state, 1)  # NE into the object
    s, sec = mdp.step(mdp.initial_state, tp.pick(0))
    assert mdp.is_terminal(s) and sec == 4.0
