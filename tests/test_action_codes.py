"""One rule for what an action code is (issue 24): the judge's, everywhere.

``tidyplan.model.actions.code_problem`` / ``plan_codes`` decide; the simulator, ``Plan``,
``CleanupMDP.step`` and both Gym environments apply it, so none truncates ``1.5`` into move 1,
``9.99`` into ``pick(0)``, a string or a bool into a code, or wraps a uint64 code into a negative one.
"""

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.model.actions import MAX_CODE, code_problem, is_action_code, plan_codes

gym = pytest.importorskip("gymnasium")
from tidyplan.gym import CleanupEnv  # noqa: E402
from tidyplan.gym_po import CleanupPOEnv  # noqa: E402
from tidyplan.model.observe import Observe  # noqa: E402

# E, pick(0), E, NE, place: the one complete plan of a 4x3 floor with one object to put in a bin
COMPLETE = [2, tp.pick(0), 2, 1, tp.PLACE]
#: values that are not action codes, each of which some consumer used to take
NOT_CODES = [1.5, 9.99, np.float64(2.0), "2", True, np.bool_(True), -1, np.int64(-3), None]


def scenario(**kw) -> tp.Scenario:
    return tp.Scenario(width=4, height=3, start=(0, 0), receptacles=(("bin", (3, 2)),),
                       objects=(tp.ObjectSpec((2, 0), "place", "bin"),), **kw)


@pytest.fixture(scope="module")
def world():
    return tp.World.from_scenario(scenario())


def test_the_rule():
    for a in (0, 8, 9, np.int64(5), np.uint8(3), np.int32(12), MAX_CODE):
        assert is_action_code(a) and code_problem(a) is None
    for a in NOT_CODES + [MAX_CODE + 1, np.uint64(2**63)]:
        assert not is_action_code(a)
    assert code_problem(9, n_codes=9) == "action code 9 is outside 0..8"
    assert "must be an integer, got float 1.5" in code_problem(1.5)


@pytest.mark.parametrize("bad", NOT_CODES, ids=repr)
def test_simulate_and_plan_refuse_what_is_not_a_code(world, bad):
    acts = [2, bad, 2, 1, 8]
    with pytest.raises(tp.InvalidPlanError, match="step [01]"):
        tp.simulate(world, acts)
    with pytest.raises(tp.InvalidPlanError, match="step [01]"):
        tp.Plan(acts)


@pytest.mark.parametrize("bad", NOT_CODES, ids=repr)
def test_mdp_step_refuses_what_is_not_a_code(world, bad):
    mdp = tp.CleanupMDP(world)
    with pytest.raises(ValueError, match="CleanupMDP.step"):
        mdp.step(mdp.initial_state, bad)
    s, sec = mdp.step(mdp.initial_state, np.int64(2))  # numpy integers are codes
    assert s.cell == 1 and sec > 0


@pytest.mark.parametrize("make", [lambda: CleanupEnv(scenario()),
                                  lambda: CleanupPOEnv(scenario(observe=Observe(radius=2)))], ids=["full", "po"])
@pytest.mark.parametrize("bad", NOT_CODES + [10**6], ids=repr)
def test_both_envs_refuse_what_is_not_a_code(make, bad):
    env = make()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"step: action"):
        env.step(bad)
    assert env.steps == 0  # nothing happened
    env.step(np.int64(2))
    env.step(np.array(2))  # a 0-d integer array is its integer, as for gymnasium's Discrete
    assert env.steps == 2


def test_plan_is_one_dimensional_and_never_wraps(world):
    huge = np.array([2, 2**63 + 5], dtype=np.uint64)  # astype(int64) used to make this a negative code
    with pytest.raises(tp.InvalidPlanError, match=r"step 1 .*outside 0\.\.9223372036854775807"):
        tp.Plan(huge)
    with pytest.raises(tp.InvalidPlanError, match="step 1"):
        tp.simulate(world, huge)
    grid = np.array([[2, 9], [2, 1]])  # ravel() used to flatten it into a plan
    with pytest.raises(tp.InvalidPlanError, match=r"1-D .*shape \(2, 2\)"):
        tp.Plan(grid)
    with pytest.raises(tp.InvalidPlanError, match="1-D"):
        tp.simulate(world, grid)
    assert tp.Plan(np.array(COMPLETE, dtype=np.uint8)).actions.dtype == np.int64
    assert tp.simulate(world, tp.Plan(COMPLETE).actions).valid


def test_prefix_of_a_refused_plan_is_replayed(world):
    codes, bad, why, shown = plan_codes([2, 9, True, 1])
    assert codes.tolist() == [2, 9] and bad == 2 and "bool" in why and shown == "True"
    res = tp.simulate(world, [2, 9, True, 1], strict=False)
    assert not res.valid and "bool" in res.reason and res.n_actions == 4
