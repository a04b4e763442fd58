"""The judge refuses what it used to accept: float action codes (truncated before: 9.7 was pick(0))
and actions after the last object is done (charged before)."""

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.model.simulate import simulate

from conftest import GOLDEN

# E, pick(0), E, NE, place: the one complete plan of a 4x3 floor with one object to put in a bin
COMPLETE = [2, tp.pick(0), 2, 1, tp.PLACE]


@pytest.fixture(scope="module")
def world():
    sc = tp.Scenario(width=4, height=3, start=(0, 0), receptacles=(("bin", (3, 2)),),
                     objects=(tp.ObjectSpec((2, 0), "place", "bin"),))
    return tp.World.from_scenario(sc)


def test_non_integral_float_code_is_refused_not_truncated(world):
    acts = np.array([2, 9.7, 2, 1, 8])  # 9.7 used to become pick(0): a valid plan
    with pytest.raises(tp.InvalidPlanError, match=r"step 1 \(9\.7\).*not an integer") as ei:
        simulate(world, acts)
    assert ei.value.step == 1
    res = simulate(world, acts, strict=False)
    assert not res.valid and "not an integer" in res.reason
    assert res.t_travel == pytest.approx(simulate(world, [2], strict=False).t_travel)  # the prefix before it
    assert res.n_actions == 5


def test_nan_and_inf_codes_are_refused(world):
    for bad in (np.nan, np.inf):
        with pytest.raises(tp.InvalidPlanError, match=r"step 2 .*not an integer"):
            simulate(world, [2.0, 9.0, bad])


def test_integral_floats_are_refused_by_dtype(world):
    with pytest.raises(tp.InvalidPlanError, match=r"step 0 \(2\.0\).*integer dtype, got float64"):
        simulate(world, np.asarray(COMPLETE, dtype=float))
    with pytest.raises(tp.InvalidPlanError, match="integer dtype, got bool"):
        simulate(world, np.array([True, False]))
    with pytest.raises(tp.InvalidPlanError, match=r"step 1 \(None\).*must be an integer, got NoneType"):
        simulate(world, [2, None])
    res = simulate(world, np.asarray(COMPLETE, dtype=float), strict=False)
    assert not res.valid and res.t_total == 0.0


@pytest.mark.parametrize("dtype", [np.int8, np.int32, np.int64, np.uint8, np.uint64])
def test_every_integer_dtype_is_accepted(world, dtype):
    res = simulate(world, np.asarray(COMPLETE, dtype=dtype))
    assert res.valid and res.t_total == pytest.approx(simulate(world, COMPLETE).t_total)


def test_action_after_last_object_is_refused(world):
    assert simulate(world, COMPLETE).valid
    for extra in ([4], [0, 4], [tp.PLACE], [tp.pick(0)]):
        with pytest.raises(tp.InvalidPlanError, match=r"step 5 .*after every object is done"):
            simulate(world, COMPLETE + extra)
    res = simulate(world, COMPLETE + [4, 0], strict=False)
    assert not res.valid and "after every object is done" in res.reason
    assert res.t_total == pytest.approx(simulate(world, COMPLETE).t_total)  # nothing after the end is charged


def test_no_objects_means_no_actions():
    world = tp.World.from_scenario(tp.Scenario(width=3, height=3, start=(0, 0), receptacles=(("bin", (2, 2)),),
                                               objects=()))
    assert simulate(world, []).valid and simulate(world, []).t_total == 0.0
    with pytest.raises(tp.InvalidPlanError, match=r"step 0 \(E\).*after every object is done"):
        simulate(world, [2])


def test_empty_plan_of_any_dtype_is_judged_as_empty(world):
    with pytest.raises(tp.InvalidPlanError, match="1 object.*not done"):
        simulate(world, [])  # np.asarray([]) is float64: an empty plan is still just unfinished


def test_greedy_on_golden_ends_when_the_last_object_is_done():
    world = tp.World.from_scenario(tp.load_instances(GOLDEN / "golden-00.yaml")[0])
    acts = tp.make_planner("greedy").plan(tp.CleanupMDP(world)).actions
    assert simulate(world, acts).valid
    with pytest.raises(tp.InvalidPlanError, match=f"step {len(acts)} .*after every object is done"):
        simulate(world, np.append(acts, 0))
