"""The partially observed Gymnasium environment tidyplan/CleanupPO-v0 (tidyplan/gym_po.py)."""

from pathlib import Path

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import tidyplan as tp  # noqa: E402
import tidyplan.gym  # noqa: E402,F401
from tidyplan.gym_po import CARRIED, DONE, FLOOR, UNSEEN, CleanupPOEnv  # noqa: E402
from tidyplan.model.actions import PICK0  # noqa: E402
from tidyplan.model.dynamics import Dynamics  # noqa: E402
from tidyplan.model.observe import Observe  # noqa: E402
from tidyplan.model.world import World  # noqa: E402
from tidyplan.planners.base import Budget, make_planner  # noqa: E402
from tidyplan.study.po_episode import map_world, run_po_episode  # noqa: E402

ROOT = Path(__file__).parents[1]

RANDOM_FILE = """\
name: po-gym
grid: {size: [12, 10], cell_m: 1.0}
robot: {start: [1, 1]}
receptacles: {bin: [0, 9], box: [11, 0]}
obstacles:
  - {rect: [5, 0, 5, 6]}
  - {rect: [8, 7, 9, 8]}
random: {objects: 4, toss: 2, seed: 3, episodes: 3}
observe: {radius: 2, occlusion: true, count_known: true}
"""


def room(observe=Observe(radius=2), **kw) -> tp.Scenario:
    """A 12x8 room with a wall (door at y = 6..7), four objects, most behind it."""
    objs = (tp.ObjectSpec((9, 1), "toss", "bin"), tp.ObjectSpec((10, 5), "place", "box"),
            tp.ObjectSpec((2, 6), "place", "bin"), tp.ObjectSpec((7, 3), "toss", "box"))
    return tp.Scenario(width=12, height=8, start=(1, 1), receptacles=(("bin", (0, 7)), ("box", (11, 0))),
                       objects=objs, obstacles=tuple((5, y) for y in range(6)), observe=observe, **kw)


@pytest.fixture
def random_file(tmp_path):
    p = tmp_path / "po.yaml"
    p.write_text(RANDOM_FILE)
    return p


@pytest.mark.parametrize("flat", [False, True])
def test_check_env_passes(flat, random_file):
    check_env(gym.make("tidyplan/CleanupPO-v0", scenario=room(), flat=flat).unwrapped)
    check_env(gym.make("tidyplan/CleanupPO-v0", scenario=str(random_file), flat=flat).unwrapped)


def test_explore_yaml_registers_and_starts_in_fog():
    env = gym.make("tidyplan/CleanupPO-v0", scenario=str(ROOT / "scenarios" / "explore.yaml"))
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert 0 < obs["seen"].sum() < obs["seen"].size
    assert info["n_known"] == int((obs["status"] != UNSEEN).sum())


def _observation_is_what_was_seen(env, obs):
    """Known slots are exactly the judge's known objects, each on a seen cell, nothing else."""
    j = env.judge
    assert np.array_equal(obs["seen"].astype(bool), j.know.seen)
    k = j.know.n_known
    assert (obs["status"][k:] == UNSEEN).all() and (obs["objects"][k:] == 0).all() and (obs["kinds"][k:] == 0).all()
    assert (obs["status"][:k] != UNSEEN).all()
    for slot, i in enumerate(j.know.truth_of):
        assert obs["status"][slot] == 1 + j.status[i]
        assert obs["kinds"][slot] == (1 if j.world.obj_toss[i] else 2)
        if j.status[i] == 0:
            assert obs["objects"][slot] == j.obj_cell[i] and j.know.seen[obs["objects"][slot]]


def test_frontier_through_the_env_equals_the_judge():
    """The frontier baseline driven through the env gives the judge's t_total; every observation
    holds only seen objects, and every action it takes is in the mask."""
    sc = room()
    ref = run_po_episode(World.from_scenario(sc), make_planner("frontier").observing_controller(map_world(sc), sc.observe),
                         np.random.default_rng(0))
    env = CleanupPOEnv(sc)
    ctl = make_planner("frontier").observing_controller(map_world(sc), sc.observe)
    obs, info = env.reset(seed=0)
    total, term, k = 0.0, False, 0
    while not term:
        _observation_is_what_was_seen(env, obs)
        a = ctl.act(env.judge.view(k))
        assert info["action_mask"][a] == 1
        obs, r, term, trunc, info = env.step(a)
        assert not info["illegal"] and not trunc
        total -= r
        k += 1
    assert k == ref.n_actions
    assert total == pytest.approx(ref.t_total, abs=1e-9)
    assert (obs["status"] == DONE).all() and obs["carried"] == 0


def test_mask_is_exactly_the_legal_actions_and_unseen_picks_are_never_legal():
    """On a seeded random walk over masked actions: every masked action is legal for the judge,
    every unmasked one illegal (a costed no-op), and no slot not yet seen is ever pickable."""
    env = CleanupPOEnv(room(), illegal_penalty=3.0)
    obs, info = env.reset(seed=1)
    rng = np.random.default_rng(0)
    saw_carry = False
    for _ in range(300):
        mask = info["action_mask"]
        k = env.judge.know.n_known
        assert not mask[PICK0 + k:].any()
        for a in range(env.action_space.n):  # probe legality on a copy of the judge's state
            j = env.judge
            free = j.free.copy()
            ok = j.true_action(a) >= 0
            if ok:
                from tidyplan.model.dynamics import sample_step
                w = j.world
                *_, code = sample_step(free, j.obj_cell.copy(), w.obj_toss, w.obj_rec, w.rec_cell, j.status.copy(),
                                       w.width, w.height, w.reach, w.s_per_cell, w.t_toss, w.t_pick, j.dyn, j.cell,
                                       j.carried, j.true_action(a), 0.5, 0.5)
                ok = code == 0
            assert bool(mask[a]) == ok, (a, mask[a], ok)
        bad = np.flatnonzero(mask == 0)
        if len(bad) and rng.random() < 0.2:
            before = obs
            obs, r, term, trunc, info = env.step(int(rng.choice(bad)))
            assert info["illegal"] and r == -3.0 and obs["robot"] == before["robot"]
            continue
        handle = np.flatnonzero(mask[8:]) + 8  # pick and place when they are legal: the walk carries
        obs, r, term, trunc, info = env.step(int(rng.choice(handle if len(handle) else np.flatnonzero(mask))))
        assert not info["illegal"] and r < 0
        saw_carry |= obs["carried"] > 0 or (obs["status"] == CARRIED).any()
        _observation_is_what_was_seen(env, obs)
        if term:
            break
    assert saw_carry


def test_seeded_reset_is_reproducible_on_random_floors(random_file):
    def run(seed):
        env = CleanupPOEnv(random_file, observe=None)
        obs, info = env.reset(seed=seed)
        out = [env.world.obj_cell.tolist()]
        rng = np.random.default_rng(5)
        for _ in range(40):
            obs, r, term, trunc, info = env.step(int(rng.choice(np.flatnonzero(info["action_mask"]))))
            out.append((int(obs["robot"]), r, obs["seen"].tobytes(), obs["status"].tolist()))
        return out

    assert run(7) == run(7)
    assert run(7)[0] != run(8)[0]


def test_count_known_false_needs_every_observable_cell_seen():
    sc = room(observe=Observe(radius=2, count_known=False))
    env = CleanupPOEnv(sc, max_objects=6)
    assert env.action_space.n == 9 + 6
    ctl = make_planner("frontier").observing_controller(map_world(sc), sc.observe)
    obs, info = env.reset(seed=0)
    term, k, done_at = False, 0, None
    while not term:
        obs, r, term, trunc, info = env.step(ctl.act(env.judge.view(k)))
        k += 1
        if done_at is None and info["done_objects"] == 4:
            done_at = k
    assert info["seen_fraction"] == 1.0
    assert (obs["status"][:4] == DONE).all() and (obs["status"][4:] == UNSEEN).all()
    with pytest.raises(ValueError, match="max_objects"):
        CleanupPOEnv(sc, max_objects=2)


def test_refuses_a_scenario_without_observe_and_noise_combines():
    sc = room(observe=None)
    with pytest.raises(ValueError, match="observe"):
        CleanupPOEnv(sc)
    env = CleanupPOEnv(sc, observe=Observe(radius=3))  # observe supplied
    env.reset(seed=0)
    noisy = CleanupPOEnv(room(dynamics=Dynamics(slip=0.3)))
    obs, info = noisy.reset(seed=0)
    devs = 0
    for _ in range(50):
        obs, r, term, trunc, info = noisy.step(int(np.flatnonzero(info["action_mask"][:8])[0]))
        devs += info["deviated"]
    assert devs > 0


def test_render_modes():
    env = CleanupPOEnv(room(), render_mode="ansi")
    env.reset(seed=0)
    txt = env.render()
    assert "?" in txt and "@" in txt
    env = CleanupPOEnv(room(), render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.ndim == 3 and img.shape[2] == 3 and img.std() > 0
