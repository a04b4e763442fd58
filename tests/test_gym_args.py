"""The Gym environments check their arguments up front, in API words (issue 24), and the
partially observed one's step limit does not tell the hidden object count."""

import math

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import tidyplan as tp  # noqa: E402
from tidyplan.gym import CleanupEnv  # noqa: E402
from tidyplan.gym_po import CleanupPOEnv  # noqa: E402
from tidyplan.model.observe import Observe  # noqa: E402

RANDOM_FILE = """\
grid: {size: [8, 6]}
robot: {start: [0, 0]}
receptacles: {bin: [7, 5]}
random: {objects: 2, toss: 1, seed: 3, episodes: 2}
"""


def room(n: int = 2, observe=Observe(radius=2, count_known=False)) -> tp.Scenario:
    objs = tuple(tp.ObjectSpec((2 + i, 1), "place", "bin") for i in range(n))
    return tp.Scenario(width=8, height=6, start=(0, 0), receptacles=(("bin", (7, 5)),), objects=objs,
                       observe=observe)


@pytest.mark.parametrize("radius", [0, -3, 2.7, True])
def test_po_env_refuses_a_bad_radius(radius):
    with pytest.raises(ValueError, match=r"^observe\.radius: "):
        CleanupPOEnv(room(), observe=Observe(radius=radius))


@pytest.mark.parametrize("env_class", [CleanupEnv, CleanupPOEnv])
@pytest.mark.parametrize("kw, name", [
    ({"max_steps": -5}, "max_steps"), ({"max_steps": 0}, "max_steps"), ({"max_steps": 2.5}, "max_steps"),
    ({"illegal_penalty": math.nan}, "illegal_penalty"), ({"illegal_penalty": -1.0}, "illegal_penalty"),
    ({"illegal_penalty": math.inf}, "illegal_penalty"), ({"episode": -1}, "episode"),
    ({"flat": "yes"}, "flat"),
])
def test_bad_arguments_name_themselves(env_class, kw, name):
    with pytest.raises(ValueError, match=rf"^{name}: expected "):
        env_class(room(), **kw)


def test_po_env_bounds_max_objects():
    with pytest.raises(ValueError, match=r"^max_objects: expected an integer in 0\.\.10000"):
        CleanupPOEnv(room(), max_objects=10**7)
    with pytest.raises(ValueError, match=r"^max_objects: expected an integer in 2\.\.10000 \(at least"):
        CleanupPOEnv(room(), max_objects=1)
    assert CleanupPOEnv(room(), max_objects=12).action_space.n == 9 + 12


def test_step_limit_does_not_tell_the_hidden_count():
    envs = [CleanupPOEnv(room(n), max_objects=6) for n in (1, 2, 5)]
    assert len({e.max_steps for e in envs}) == 1 == len({e.action_space.n for e in envs})
    assert envs[0].max_steps == 10 * 48 * (6 + 1)
    # fully known counts (and the fully observed env) keep their limit of 10 * cells * (objects + 1)
    assert CleanupPOEnv(room(2, Observe(radius=2))).max_steps == 10 * 48 * 3 == CleanupEnv(room(2)).max_steps


def test_reset_episode_is_named_as_the_api_names_it(write_yaml):
    env = CleanupEnv(str(write_yaml(RANDOM_FILE)))
    for bad in (10**10, -1, 1.0, True):
        with pytest.raises(ValueError, match=r"^options\['episode'\]: expected an integer in 0\.\.") as ei:
            env.reset(options={"episode": bad})
        assert "--" not in str(ei.value)  # no command-line flag in an API error
    obs, _ = env.reset(options={"episode": np.int64(1)})
    with pytest.raises(ValueError, match=r"^episode: expected an integer in 0\.\."):
        CleanupEnv(str(write_yaml(RANDOM_FILE)), episode=10**10)


def test_good_arguments_still_work():
    env = CleanupPOEnv(room(), max_steps=7, illegal_penalty=0, flat=True, episode=0)
    env.reset(seed=1)
    assert env.max_steps == 7 and env.illegal_penalty == 0.0


def test_episode_of_an_explicit_file_is_in_range(write_yaml):
    p = write_yaml("grid: {size: [5, 4]}\nrobot: {start: [0, 0]}\nreceptacles: {bin: [4, 3]}\n"
                   "objects: [{at: [2, 1], primitive: toss, receptacle: bin}]\n")
    assert CleanupEnv(str(p), episode=0).world.n_objects == 1
    with pytest.raises(ValueError, match=r"^episode: expected an integer in 0\.\.0, got 3"):
        CleanupEnv(str(p), episode=3)  # used to be an IndexError (and -1 the last instance)
