"""``tidyplan animate`` draws the planner the file describes (its entry's parameters and budget,
matched by label or name) and draws ``count_known: false`` episodes, whose robot goes on looking
after the last object is done."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from PIL import Image

from tidyplan.cli.app import main

FULL = """\
name: full
grid: {size: 6}
robot: {start: [0, 0]}
receptacles: {bin: [5, 5]}
objects: [{at: [3, 2], primitive: toss, receptacle: bin}]
planners: [greedy, {name: ordering, label: tuned, seed: 5, budget: {iterations: 7}},
           {name: mcts, budgets: [{iterations: 3}, {iterations: 9}]}]
"""
PO = """\
name: po
grid: {size: 6}
robot: {start: [0, 0]}
receptacles: {bin: [5, 5]}
objects: [{at: [3, 2], primitive: toss, receptacle: bin}]
observe: {radius: 2}
planners: [frontier, {name: pomcp, label: tuned, paired: 0, budget: {iterations: 30}}]
"""
UNCOUNTED = """\
name: uncounted
grid: {size: 8}
robot: {start: [0, 0]}
receptacles: {bin: [7, 7], drawer: [0, 7]}
objects:
  - {at: [3, 3], primitive: toss, receptacle: bin}
  - {at: [6, 1], primitive: place, receptacle: drawer}
observe: {radius: 2, count_known: false}
"""


class _Stop(Exception):
    """Raised by the spy once it has seen what the planner was given: no planning needed."""


@pytest.fixture
def spy(monkeypatch):
    """Record make_planner's (name, params) and the budget each planner is then asked to use."""
    from tidyplan.planners import base

    real = base.make_planner
    calls: list = []

    class Spy:
        def __init__(self, planner):
            self.planner = planner

        def __getattr__(self, key):
            return getattr(self.planner, key)

        def plan(self, mdp, budget=None):
            calls[-1]["budget"] = budget
            raise _Stop

        def observing_controller(self, world, observe, budget):
            calls[-1]["budget"] = budget
            raise _Stop

    def make(name, **params):
        calls.append({"name": name, "params": params})
        return Spy(real(name, **params))

    monkeypatch.setattr(base, "make_planner", make)
    return calls


@pytest.mark.parametrize("flag", ["tuned", "ordering"])
def test_animate_runs_the_file_entry_with_its_parameters_and_budget(flag, spy, write_yaml, tmp_path):
    with pytest.raises(_Stop):
        main(["animate", str(write_yaml(FULL)), "-p", flag, "--out", str(tmp_path / "a.gif")])
    assert spy[0]["name"] == "ordering" and spy[0]["params"] == {"seed": 5}
    assert spy[0]["budget"].iterations == 7


def test_animate_pomcp_gets_the_file_entry_under_observe(spy, write_yaml, tmp_path):
    with pytest.raises(_Stop):
        main(["animate", str(write_yaml(PO)), "-p", "pomcp", "--out", str(tmp_path / "a.gif")])
    assert spy[0]["name"] == "pomcp" and spy[0]["params"] == {"paired": 0}
    assert spy[0]["budget"].iterations == 30


def test_animate_says_when_the_file_does_not_list_the_planner(spy, write_yaml, tmp_path, capsys):
    with pytest.raises(_Stop):
        main(["animate", str(write_yaml(FULL)), "-p", "vi", "--out", str(tmp_path / "a.gif")])
    assert spy[0]["name"] == "vi" and spy[0]["params"] == {} and spy[0]["budget"] is None
    err = capsys.readouterr().err
    assert "note: --planner vi is not among the file's planners (greedy, tuned, mcts); it runs with its default" in err


def test_animate_takes_the_last_budget_of_a_ladder_and_says_so(spy, write_yaml, tmp_path, capsys):
    with pytest.raises(_Stop):
        main(["animate", str(write_yaml(FULL)), "-p", "mcts", "--out", str(tmp_path / "a.gif")])
    assert spy[0]["budget"].iterations == 9
    assert "budget ladder of 2; the animation uses its last budget, it=9" in capsys.readouterr().err


def test_animate_draws_a_count_known_false_episode(write_yaml, tmp_path, capsys):
    from tidyplan.model.world import World
    from tidyplan.viz.animate import replay
    from tidyplan.viz.fog import animate_po, po_episode
    import tidyplan as tp

    p = write_yaml(UNCOUNTED)
    out = tmp_path / "u.gif"
    assert main(["animate", str(p), "-p", "frontier", "--out", str(out), "--max-frames", "20"]) == 0
    assert Image.open(out).n_frames > 2 and "frontier: t_total" in capsys.readouterr().out
    (sc,) = tp.load_instances(p)
    world, res = po_episode(World.from_scenario(sc), "frontier")
    truth = World.from_scenario(dataclasses.replace(sc, observe=None))
    tl = replay(truth, "frontier", res.actions, moves_after_done=True)
    # the robot looks on after the last object: the timeline ends where and when the episode did
    last_object = int(np.searchsorted(tl.end, tl.events[-1])) + 1  # actions up to the last place or toss
    assert len(tl.end) == len(res.actions) > last_object
    assert tl.t_total == pytest.approx(res.t_total, abs=1e-9) and int(tl.cell[-1]) == res.path[-1]
    frames: list = []
    animate_po(world, ["frontier"], tmp_path / "v.gif", max_frames=20, record=frames)
    assert frames[-1][0][0] == len(res.actions)  # the last frame shows every action, the looking included
