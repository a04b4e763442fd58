"""The public API and the one rule book: every exported name resolves, every planner's closed-loop
controller follows the Controller protocol, the MDP's step on an episode's floor agrees with its
bitmask form, and the simulator's trajectory is the replay viz draws."""

import importlib

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.model.mdp import legal_kernel, step_kernel
from tidyplan.model.simulate import K_PLACE, K_TOSS, REASONS

from conftest import GOLDEN


def test_every_public_name_resolves():
    for name in tp.__all__:
        assert getattr(tp, name) is not None, name
    assert set(tp._LAZY) <= set(tp.__all__)
    for name, mod in tp._LAZY.items():
        assert hasattr(importlib.import_module(mod), name), f"{name} is not in {mod}"
    assert "Controller" in tp.__all__ and tp.Controller.__name__ == "Controller"


def _noisy_mdp():
    (sc,) = tp.load_instances(GOLDEN / "golden-00.yaml")
    from dataclasses import replace

    return tp.CleanupMDP(tp.World.from_scenario(replace(sc, dynamics=tp.Dynamics(slip=0.1, grasp_fail=0.1))))


@pytest.mark.parametrize("name", ["greedy", "ordering", "vi", "rtdp"])
def test_controllers_follow_the_protocol(name):
    mdp = _noisy_mdp()
    planner = tp.make_planner(name)
    ctl = tp.controller_for(planner, mdp, tp.Budget(seconds=5.0))
    assert isinstance(ctl, tp.Controller)
    assert ctl.plan_s == 0.0 and ctl.replans == 0
    a = ctl.act(mdp.initial_state)  # a plain State works as well as an EpisodeView
    assert a in set(mdp.legal_actions(mdp.initial_state).tolist())
    ep = tp.run_episode(mdp.world, planner.controller(mdp), np.random.default_rng(3))
    assert ep.t_total > 0 and ep.plan_s >= 0.0


def test_default_controller_is_the_replanning_one():
    mdp = _noisy_mdp()
    ctl = tp.make_planner("greedy").controller(mdp)
    assert type(ctl) is tp.ReplanController and ctl.mdp is mdp
    from tidyplan.study.closed_loop import ReplanController

    assert ReplanController is tp.ReplanController


def _floor(world, done, carried):
    """The episode-floor form of MDP status (done mask, carried): live grid and status array."""
    status = np.zeros(world.n_objects, dtype=np.int8)
    for i in range(world.n_objects):
        if (done >> i) & 1:
            status[i] = 2
    if carried >= 0:
        status[carried] = 1
    on_floor = status == 0
    return world.enterable(on_floor), status


def test_floor_form_of_the_step_agrees_with_the_bitmask_form():
    (sc,) = tp.load_instances(GOLDEN / "golden-01.yaml")
    world = tp.World.from_scenario(sc)
    mdp = tp.CleanupMDP(world)
    args = mdp.kernel_args
    rng = np.random.default_rng(0)
    free_cells = np.flatnonzero(world.static_free)
    n = world.n_objects
    checked = 0
    for _ in range(300):
        done = int(rng.integers(0, 1 << n))
        carried = int(rng.integers(-1, n))
        if carried >= 0 and (done >> carried) & 1:
            carried = -1
        cell = int(rng.choice(free_cells))
        free, status = _floor(world, done, carried)
        if not free[cell]:
            continue
        checked += 1
        mask_legal = legal_kernel(*args, np.int64(cell), np.int64(done), np.int64(carried))
        floor_legal = legal_kernel(free, None, *args[2:], np.int64(cell), status, np.int64(carried))
        assert mask_legal.tolist() == floor_legal.tolist()
        for a in range(9 + n):
            c1, _, k1, s1 = step_kernel(*args, np.int64(cell), np.int64(done), np.int64(carried), np.int64(a))
            c2, _, k2, s2 = step_kernel(free, None, *args[2:], np.int64(cell), status, np.int64(carried), np.int64(a))
            assert (c1, k1, s1) == (c2, k2, s2)
            if s1 < 0:
                assert int(-s1) in REASONS
    assert checked > 100


def test_illegal_step_reports_the_simulators_reason():
    (sc,) = tp.load_instances(GOLDEN / "golden-00.yaml")
    mdp = tp.CleanupMDP(tp.World.from_scenario(sc))
    s0 = mdp.initial_state
    _, _, _, sec = step_kernel(*mdp.kernel_args, np.int64(s0.cell), np.int64(0), np.int64(-1), np.int64(8))
    assert REASONS[int(-sec)] == "place while the gripper is empty"
    _, _, _, sec = step_kernel(*mdp.kernel_args, np.int64(s0.cell), np.int64(0), np.int64(-1), np.int64(-1))
    assert REASONS[int(-sec)] == "unknown action code"


def test_trajectory_is_the_replay():
    (sc,) = tp.load_instances(GOLDEN / "golden-02.yaml")
    world = tp.World.from_scenario(sc)
    plan = tp.make_planner("greedy").plan(tp.CleanupMDP(world))
    res = tp.simulate(world, plan.actions)
    tr = res.trajectory
    n_act = len(plan.actions)
    assert len(tr.cell) == len(tr.carried) == n_act + 1 and len(tr.seconds) == n_act
    assert tr.end[-1] == pytest.approx(res.t_total, abs=1e-9)
    moves = plan.actions < 8
    assert np.array_equal(np.concatenate([[world.start], tr.cell[1:][moves]]), res.path)
    assert int(np.count_nonzero(tr.kind >= K_TOSS)) == int(np.count_nonzero(~moves))
    assert np.all(tr.off_floor_at <= n_act) and tr.carried[-1] == -1
    assert tr.kind[-1] in (K_TOSS, K_PLACE)
    bad = tp.simulate(world, plan.actions[:-1], strict=False)  # the valid prefix, then unfinished
    assert not bad.valid and len(bad.trajectory.seconds) == n_act - 1
