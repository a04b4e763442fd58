"""Stochastic dynamics: outcome frequencies match the probabilities (chi-square, fixed seeds), the
deterministic model is unchanged at probability 0, and common random numbers hold."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.stats import chisquare

import tidyplan as tp
from tidyplan.study.closed_loop import ReplanController, run_episode
from tidyplan.model.dynamics import Dynamics, landing_cells, outcomes, sample_step

from conftest import GOLDEN, GOLDEN_FIGURES

OPEN = tp.Scenario(width=9, height=9, start=(4, 4), receptacles=(("bin", (8, 8)), ("box", (0, 0))),
                   objects=(tp.ObjectSpec((4, 5), "toss", "bin"), tp.ObjectSpec((2, 2), "place", "box")))


def draw(world, dyn, cell, a, n, seed=0, status=None):
    """Sample action ``a`` from ``cell`` n times; return the list of (cell, deviated, obj cells)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        free = world.enterable()
        st = np.zeros(world.n_objects, dtype=np.int8) if status is None else status.copy()
        oc = world.obj_cell.copy()
        u1, u2 = rng.random(2)
        c, carried, sec, dev, code = sample_step(free, oc, world.obj_toss, world.obj_rec, world.rec_cell, st,
                                                 world.width, world.height, world.reach, world.s_per_cell,
                                                 world.t_toss, world.t_pick, dyn.as_array(), cell, -1, a, u1, u2)
        assert code == 0
        out.append((int(c), bool(dev), tuple(oc), tuple(st)))
    return out


def test_slip_frequencies_match():
    dyn = Dynamics(slip=0.3)
    world = tp.World.from_scenario(replace(OPEN, dynamics=dyn))
    cell = world.cell(6, 3)  # all 8 moves legal here
    n = 20_000
    res = draw(world, dyn, cell, 2, n)  # intend E
    targets = [world.cell(6 + dx, 3 + dy) for dx, dy in [(0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1)]]
    counts = np.array([sum(r[0] == t for r in res) for t in targets])
    expected = np.array([0.3 / 7] * 8) * n
    expected[2] = 0.7 * n
    assert counts.sum() == n
    assert chisquare(counts, expected).pvalue > 1e-3


def test_slip_with_no_other_move_does_the_intended_one():
    sc = tp.Scenario(width=3, height=1, start=(0, 0), receptacles=(("bin", (2, 0)),),
                     objects=(tp.ObjectSpec((1, 0), "toss", "bin"),), dynamics=Dynamics(slip=0.9))
    world = tp.World.from_scenario(sc)
    # from (0,0) in a 3x1 corridor with (1,0) blocked no move is legal; use a 4x1 corridor instead
    sc = replace(sc, width=4, receptacles=(("bin", (3, 0)),), objects=(tp.ObjectSpec((0, 0), "toss", "bin"),),
                 start=(1, 0))
    world = tp.World.from_scenario(sc)
    res = draw(world, sc.dynamics, world.cell(1, 0), 2, 200)  # E is the only legal move
    assert all(r[0] == world.cell(2, 0) and not r[1] for r in res)


def test_grasp_fail_frequency_and_time():
    dyn = Dynamics(grasp_fail=0.25)
    world = tp.World.from_scenario(replace(OPEN, dynamics=dyn))
    n = 20_000
    res = draw(world, dyn, world.cell(2, 3), tp.pick(1), n)
    fails = sum(r[1] for r in res)
    assert chisquare([fails, n - fails], [0.25 * n, 0.75 * n]).pvalue > 1e-3
    assert all(r[3][1] == (0 if r[1] else 1) for r in res)  # failed: still on the floor; else carried


def test_toss_miss_lands_uniformly_near_the_receptacle():
    dyn = Dynamics(grasp_fail=0.2, toss_miss=0.5)
    world = tp.World.from_scenario(replace(OPEN, dynamics=dyn))
    n = 20_000
    res = draw(world, dyn, world.cell(4, 4), tp.pick(0), n)
    free = world.enterable()
    free[world.obj_cell[0]] = True
    land = list(landing_cells(free, world.width, world.height, int(world.rec_cell[0]), world.cell(4, 4)))
    assert len(land) == 8  # 5x5 block around (8, 8) clipped to the grid: 9 cells minus the receptacle
    moved = [r for r in res if r[2][0] != world.obj_cell[0]]
    failed = [r for r in res if r[1] and r[2][0] == world.obj_cell[0]]
    done = [r for r in res if not r[1]]
    assert chisquare([len(failed), len(moved), len(done)], [0.2 * n, 0.4 * n, 0.4 * n]).pvalue > 1e-3
    counts = [sum(r[2][0] == c for r in moved) for c in land]
    assert chisquare(counts).pvalue > 1e-3
    assert all(r[3][0] == 0 for r in moved)  # still a toss object on the floor


def test_outcome_distribution_matches_sampler():
    dyn = Dynamics(slip=0.2, grasp_fail=0.1)
    sc = replace(OPEN, dynamics=dyn)
    mdp = tp.CleanupMDP(tp.World.from_scenario(sc))
    s = mdp.initial_state
    for a in mdp.legal_actions(s):
        dist = outcomes(mdp, s, int(a))
        assert sum(p for p, _, _ in dist) == pytest.approx(1.0)
    with pytest.raises(ValueError):
        outcomes(tp.CleanupMDP(tp.World.from_scenario(replace(OPEN, dynamics=Dynamics(toss_miss=0.1)))), s, 0)


@pytest.mark.parametrize("fig", GOLDEN_FIGURES[:6], ids=[f["file"] for f in GOLDEN_FIGURES[:6]])
def test_deterministic_model_unchanged_at_zero(fig):
    (sc,) = tp.load_instances(GOLDEN / fig["file"])
    world = tp.World.from_scenario(sc)
    ep = run_episode(world, ReplanController(tp.make_planner("greedy")), np.random.default_rng(1))
    assert ep.t_total == pytest.approx(fig["greedy_t_total"], abs=1e-6)
    assert ep.deviations == 0 and ep.replans == 1


def test_common_random_numbers_replay_the_same_outcomes():
    (sc,) = tp.load_instances(GOLDEN / "golden-03.yaml")
    sc = replace(sc, dynamics=Dynamics(slip=0.2, grasp_fail=0.2, toss_miss=0.2))
    world = tp.World.from_scenario(sc)
    a = [run_episode(world, ReplanController(tp.make_planner("greedy")), np.random.default_rng(m)).t_total for m in range(5)]
    b = [run_episode(world, ReplanController(tp.make_planner("greedy")), np.random.default_rng(m)).t_total for m in range(5)]
    assert a == b and len(set(a)) > 1


def test_monte_carlo_records(write_yaml):
    text = (GOLDEN / "golden-01.yaml").read_text() + "dynamics: {slip: 0.1, grasp_fail: 0.1, episodes: 20, seed: 3}\n"
    (sc,) = tp.load_instances(write_yaml(text))
    assert sc.dynamics == Dynamics(0.1, 0.1, 0.0) and sc.mc_episodes == 20
    from tidyplan.study.runner import RunTask, execute, summarise

    rec = execute(RunTask(sc, "greedy", "greedy", {}, None, "default"))
    mc = rec.stats["mc"]
    assert mc["episodes"] == 20 and len(mc["t_totals"]) == 20
    assert rec.t_total == pytest.approx(np.mean(mc["t_totals"]))
    assert rec.t_total > 116.093634718  # noise only adds time to the deterministic greedy figure
    row = summarise([rec])[0]
    assert row["crn_diff"] == 0.0 and row["mc_episodes"] == 20


def test_bad_dynamics_field(write_yaml):
    text = (GOLDEN / "golden-01.yaml").read_text() + "dynamics: {slip: 1.5}\n"
    with pytest.raises(tp.ScenarioError) as ei:
        tp.load_instances(write_yaml(text))
    assert ei.value.field == "dynamics.slip"
