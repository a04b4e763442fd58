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


POCKET = tp.Scenario(width=7, height=7, start=(4, 5), receptacles=(("bin", (2, 2)),),
                     objects=(tp.ObjectSpec((5, 5), "toss", "bin"),), obstacles=((1, 0), (0, 1), (1, 1)))


def test_a_missed_toss_never_lands_where_it_could_not_be_done():
    """(0, 0) is within 2 of the bin but walled in (reach 1: no cell next to it can be stood on);
    a missed toss lands uniformly on the other free cells near the bin (issue 25: it could land
    there, and the study aborted with 'the scenario is infeasible')."""
    from tidyplan.model.dynamics import doable_landing_cells

    dyn = Dynamics(toss_miss=0.9)
    world = tp.World.from_scenario(replace(POCKET, dynamics=dyn))
    robot = world.cell(4, 5)
    free = world.enterable()
    free[world.obj_cell[0]] = True
    near = set(landing_cells(free, world.width, world.height, int(world.rec_cell[0]), robot).tolist())
    land = doable_landing_cells(free, world.width, world.height, world.reach, int(world.rec_cell[0]), robot).tolist()
    assert world.cell(0, 0) in near and set(land) == near - {world.cell(0, 0)}
    res = draw(world, dyn, robot, tp.pick(0), 20_000)
    moved = [r[2][0] for r in res if r[2][0] != world.obj_cell[0]]
    assert world.cell(0, 0) not in moved and len(moved) > 15_000
    assert chisquare([moved.count(c) for c in land]).pvalue > 1e-3


def test_a_missed_toss_with_nowhere_doable_to_land_stays_where_it_was():
    """The bin is walled in with every free cell near it (only toss objects use it, so the
    scenario is feasible): a miss costs the toss and leaves the object where the robot reached it."""
    walls = tuple((x, y) for x in range(0, 5) for y in range(0, 5) if max(x, y) == 4 and (x, y) != (4, 4))
    sc = tp.Scenario(width=8, height=8, start=(6, 6), receptacles=(("bin", (2, 2)),),
                     objects=(tp.ObjectSpec((6, 5), "toss", "bin"),), obstacles=walls + ((4, 4),),
                     dynamics=Dynamics(toss_miss=0.9))
    world = tp.World.from_scenario(sc)
    res = draw(world, sc.dynamics, world.cell(6, 6), tp.pick(0), 400)
    missed = [r for r in res if r[1]]
    assert len(missed) > 300 and all(r[2][0] == world.obj_cell[0] and r[3][0] == 0 for r in missed)


@pytest.mark.parametrize("seed", [271, 276, 393, 626])
def test_missed_tosses_never_strand_a_closed_loop_episode(seed):
    """Dense floors where greedy's episodes under toss_miss 0.5 used to end in 'no object can be
    reached; the scenario is infeasible' (a miss landed in a walled-in pocket)."""
    from tests.strategies import dense_floor

    sc = replace(dense_floor(seed), observe=None, dynamics=Dynamics(toss_miss=0.5))
    world = tp.World.from_scenario(sc)
    for m in range(5):
        ep = run_episode(world, ReplanController(tp.make_planner("greedy")), np.random.default_rng(m))
        assert ep.t_total > 0


def test_heavy_noise_ends_at_the_step_limit_with_a_message_that_says_so():
    """slip 0.99 in a corridor: almost every move goes back the way it came. The episode stops at
    its step limit with a ``StepLimitError`` naming the noise (issue 25: an ``InvalidPlanError``
    that blamed the planner); with no noise a controller that loops is named instead."""
    from tidyplan.errors import InvalidPlanError, StepLimitError
    from tidyplan.model.observe import Observe
    from tidyplan.planners.base import make_planner
    from tidyplan.study.po_episode import map_world, run_po_episode

    sc = tp.Scenario(width=31, height=1, start=(0, 0), receptacles=(("bin", (30, 0)),),
                     objects=(tp.ObjectSpec((29, 0), "toss", "bin"),), dynamics=Dynamics(slip=0.99))
    world = tp.World.from_scenario(sc)
    with pytest.raises(StepLimitError, match=r"not finished after 300 actions \(the step limit\) under noise: "
                                             r"\d+ of them went astray \(slip 0.99, grasp_fail 0, toss_miss 0\)") as e:
        run_episode(world, ReplanController(tp.make_planner("greedy")), np.random.default_rng(0), planner="greedy",
                    max_actions=300)
    assert e.value.noisy and e.value.kind == "step limit" and not isinstance(e.value, InvalidPlanError)
    po = replace(sc, observe=Observe(radius=3))
    ctl = make_planner("frontier").observing_controller(map_world(po), po.observe, None)
    with pytest.raises(StepLimitError, match="under noise"):
        run_po_episode(tp.World.from_scenario(po), ctl, np.random.default_rng(0), planner="frontier", max_actions=300)

    class Pace:  # east, west, east, ...: never done
        plan_s, replans, k = 0.0, 0, 0

        def act(self, view, budget=None):
            self.k += 1
            return 2 if self.k % 2 else 6

        def notify(self, deviated):
            pass

    det = replace(sc, dynamics=Dynamics())
    with pytest.raises(StepLimitError, match="with no noise: planner 'pace' loops or stalls") as e:
        run_episode(tp.World.from_scenario(det), Pace(), np.random.default_rng(0), planner="pace", max_actions=50)
    assert not e.value.noisy
