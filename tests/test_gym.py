"""The Gymnasium environment: registration, check_env, masks, rewards, rendering, the example."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import tidyplan as tp  # noqa: E402
import tidyplan.gym  # noqa: E402,F401
from tidyplan.gym import CleanupEnv  # noqa: E402

from conftest import GOLDEN  # noqa: E402

ROOT = Path(__file__).parents[1]


@pytest.mark.parametrize("flat", [False, True])
def test_check_env_passes(flat):
    env = gym.make("tidyplan/Cleanup-v0", scenario=str(GOLDEN / "golden-00.yaml"), flat=flat)
    check_env(env.unwrapped)


def test_greedy_plan_through_env_gives_simulator_time():
    (sc,) = tp.load_instances(GOLDEN / "golden-02.yaml")
    world = tp.World.from_scenario(sc)
    plan = tp.make_planner("greedy").plan(tp.CleanupMDP(world))
    env = CleanupEnv(sc)
    obs, info = env.reset(seed=0)
    total, term = 0.0, False
    for a in plan.actions:
        assert info["action_mask"][a] == 1
        obs, r, term, trunc, info = env.step(int(a))
        total -= r
    assert term and not trunc
    assert total == pytest.approx(tp.simulate(world, plan.actions).t_total, abs=1e-9)
    assert list(obs["status"]) == [2] * sc.n_objects and obs["carried"] == 0


def test_mask_matches_mdp_and_illegal_action_is_a_costed_noop():
    (sc,) = tp.load_instances(GOLDEN / "golden-00.yaml")
    mdp = tp.CleanupMDP(tp.World.from_scenario(sc))
    env = CleanupEnv(sc, illegal_penalty=2.0)
    obs, info = env.reset(seed=0)
    legal = set(mdp.legal_actions(mdp.initial_state).tolist())
    assert set(np.flatnonzero(info["action_mask"]).tolist()) == legal
    bad = next(a for a in range(env.action_space.n) if a not in legal)
    obs2, r, term, trunc, info2 = env.step(bad)
    assert info2["illegal"] and r == -2.0 and obs2["robot"] == obs["robot"]


def test_render_modes():
    env = CleanupEnv(GOLDEN / "golden-00.yaml", render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8 and img.std() > 0
    txt = CleanupEnv(GOLDEN / "golden-00.yaml", render_mode="ansi")
    txt.reset()
    assert "@" in txt.render()
    with pytest.raises(ValueError):
        CleanupEnv(GOLDEN / "golden-00.yaml", render_mode="video")


def test_seeded_dynamics_replay():
    text = (GOLDEN / "golden-00.yaml").read_text()
    from dataclasses import replace

    from tidyplan.model.dynamics import Dynamics

    (sc,) = tp.load_instances(GOLDEN / "golden-00.yaml")
    sc = replace(sc, dynamics=Dynamics(slip=0.5))
    runs = []
    for _ in range(2):
        env = CleanupEnv(sc)
        obs, info = env.reset(seed=7)
        cells = []
        for _ in range(30):
            a = int(np.flatnonzero(info["action_mask"][:8])[0])
            obs, r, term, trunc, info = env.step(a)
            cells.append(obs["robot"])
        runs.append(cells)
    assert runs[0] == runs[1] and text


def test_q_learning_example_runs():
    spec = importlib.util.spec_from_file_location("gym_q_learning", ROOT / "examples" / "gym_q_learning.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = mod.main(["--episodes", "300"])
    assert out["optimum"] == pytest.approx(84.348564999, abs=1e-6)
    assert out["q_learning"] >= out["optimum"] - 1e-9


# ----------------------------------------------------------------------------- random floors
RANDOM_FILE = """\
grid: {size: 8}
receptacles: [drawer, bin]
random: {objects: 3, toss: 1, seed: 5, episodes: 4}
"""


@pytest.fixture
def random_file(tmp_path):
    p = tmp_path / "random.yaml"
    p.write_text(RANDOM_FILE)
    return p


def _floor(obs):
    return (int(obs["robot"]), tuple(int(c) for c in obs["objects"]))


def test_random_file_gives_a_fresh_floor_per_reset(random_file):
    env = CleanupEnv(random_file)
    env.reset(seed=0)
    floors = {_floor(env.reset()[0]) for _ in range(6)}
    assert len(floors) >= 5  # not instance 0 every time


def test_seeded_reset_is_reproducible_on_random_files(random_file):
    a, b = CleanupEnv(random_file), CleanupEnv(random_file)
    seq_a = [_floor(a.reset(seed=11)[0])] + [_floor(a.reset()[0]) for _ in range(3)]
    seq_b = [_floor(b.reset(seed=11)[0])] + [_floor(b.reset()[0]) for _ in range(3)]
    assert seq_a == seq_b
    assert _floor(a.reset(seed=11)[0]) == seq_a[0]


def test_episode_option_picks_the_files_instance(random_file):
    insts = tp.load_instances(random_file)
    env = CleanupEnv(random_file)
    for k in (0, 2, 3):
        obs, info = env.reset(options={"episode": k})
        world = tp.World.from_scenario(insts[k])
        assert list(obs["objects"]) == list(world.obj_cell) and obs["robot"] == world.start
        mdp = tp.CleanupMDP(world)
        assert set(np.flatnonzero(info["action_mask"]).tolist()) == set(mdp.legal_actions(mdp.initial_state).tolist())
    with pytest.raises(ValueError, match="episode"):
        env.reset(options={"episode": -1})


def test_explicit_file_keeps_its_one_floor():
    env = CleanupEnv(GOLDEN / "golden-00.yaml")
    assert len({_floor(env.reset(seed=s)[0]) for s in range(4)}) == 1


@pytest.mark.parametrize("flat", [False, True])
def test_check_env_passes_on_random_files(random_file, flat):
    check_env(gym.make("tidyplan/Cleanup-v0", scenario=str(random_file), flat=flat).unwrapped)


def test_spec_reports_max_episode_steps_from_the_floor(random_file):
    env = gym.make("tidyplan/Cleanup-v0", scenario=str(random_file))
    steps = env.unwrapped.max_steps
    assert steps == 10 * 64 * (3 + 1)
    assert env.spec.max_episode_steps == steps and env.unwrapped.spec.max_episode_steps == steps
    small = gym.make("tidyplan/Cleanup-v0", scenario=str(random_file), max_steps=5)
    small.reset(seed=0)
    trunc = False
    for _ in range(5):
        a = int(np.flatnonzero(small.unwrapped.action_mask()[:8])[0])
        *_, term, trunc, _ = small.step(a)
    assert trunc and small.spec.max_episode_steps == 5
