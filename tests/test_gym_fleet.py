"""The PettingZoo fleet environment (SPEC 9, issue 21 item 7): PettingZoo's own ``api_test``, and
an episode driven by the fleet baseline's choices reproduces its plan and makespan."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pettingzoo")

import tidyplan as tp  # noqa: E402
from tidyplan.fleet.baseline import fleet_baseline  # noqa: E402
from tidyplan.fleet.judge import judge  # noqa: E402
from tidyplan.fleet.plan import Place  # noqa: E402
from tidyplan.fleet.world import FleetWorld  # noqa: E402
from tidyplan.gym import fleet_env  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TINY = """
name: tiny-fleet
grid: {size: [6, 5]}
robot: {capacity: 2}
receptacles: {bin: [5, 4], box: [0, 4]}
objects:
  - {at: [2, 0], primitive: place, receptacle: bin}
  - {at: [3, 2], primitive: place, receptacle: box}
  - {at: [1, 3], primitive: toss, receptacle: bin}
  - {at: [4, 1], primitive: place, receptacle: bin}
fleet: {robots: [{start: [0, 0]}, {start: [5, 0]}]}
"""


def _jobs(fw: FleetWorld, plan) -> list[list]:
    """Each robot's macro actions in the baseline's plan: its picks in order and one delivery per
    receptacle visit (consecutive places of one receptacle)."""
    rec = fw.world.obj_rec
    out = []
    for acts in plan.robots:
        jobs, held, last_rec = [], [], None
        for a in acts:
            if isinstance(a, Place) or a == 8:
                i = a.obj if isinstance(a, Place) else held[-1]
                held.remove(i)
                if last_rec != int(rec[i]):
                    jobs.append("deliver")
                last_rec = int(rec[i])
                continue
            last_rec = None
            if isinstance(a, int) and a >= 9:
                jobs.append(a - 9)
                if not fw.world.obj_toss[a - 9]:
                    held.append(a - 9)
        out.append(jobs)
    return out


def _drive(env, jobs: list[list]) -> list[float]:
    """Play an episode: each robot takes its next job when it is legal, else waits."""
    env.reset(seed=0)
    rewards = []
    for agent in env.agent_iter():
        obs, _, term, trunc, _ = env.last()
        if term or trunc:
            env.step(None)
            continue
        mine = jobs[int(agent.split("_")[1])]
        action = (env.DELIVER if mine[0] == "deliver" else mine[0]) if mine else env.WAIT
        if obs["action_mask"][action]:
            mine[:1] = []
        else:
            action = env.WAIT
        env.step(action)
        rewards.append(env.rewards[agent])
    return rewards


@pytest.mark.parametrize("collisions", ["avoid", "ignore"])
def test_the_fleet_env_passes_the_pettingzoo_api_test(write_yaml, collisions):
    from pettingzoo.test import api_test

    path = write_yaml(TINY.replace("robots: [", f"collisions: {collisions}, robots: ["), "tiny.yaml")
    api_test(fleet_env(path), num_cycles=40)


@pytest.mark.parametrize("which", ["tiny", "fleet-small"])
def test_an_episode_of_the_baselines_choices_reproduces_its_makespan(write_yaml, which):
    sc = (tp.load_instances(write_yaml(TINY, "tiny.yaml"))[0] if which == "tiny"
          else tp.load_instances(ROOT / "scenarios" / "fleet-small.yaml", episodes=3)[2])  # SIPP waits in it
    fw = FleetWorld.from_scenario(sc)
    plan = fleet_baseline(fw)
    env = fleet_env(fw)
    jobs = _jobs(fw, plan)
    assert all(len(j) >= 2 for j in jobs)
    rewards = _drive(env, jobs)
    assert env.plan == plan  # action for action: the same legs, waits and picks
    assert env.result.makespan == judge(fw, plan).makespan
    assert sum(rewards) == pytest.approx(-env.result.makespan, abs=1e-9)
    assert env.agents == []


def test_an_illegal_action_is_refused_naming_the_agent(write_yaml):
    env = fleet_env(write_yaml(TINY, "tiny.yaml"))
    obs, *_ = env.last()
    bad = int(np.flatnonzero(obs["action_mask"] == 0)[0])
    with pytest.raises(ValueError, match=f"action {bad} of {env.agent_selection} is not legal now"):
        env.step(bad)
    with pytest.raises(ValueError, match="scenario: expected"):
        fleet_env(3.5)
    with pytest.raises(ValueError, match=r"episode: expected an integer in 0\.\.0, got 1"):
        fleet_env(write_yaml(TINY, "tiny.yaml"), episode=1)


def test_without_pettingzoo_the_env_says_how_to_install_it(monkeypatch):
    import importlib
    import sys

    monkeypatch.setitem(sys.modules, "pettingzoo", None)  # import pettingzoo now fails
    monkeypatch.delitem(sys.modules, "tidyplan.gym_fleet", raising=False)
    with pytest.raises(tp.TidyplanError, match=r"pip install 'tidyplan\[marl\]'"):
        importlib.import_module("tidyplan.gym_fleet")
