"""Untrusted input (issues 11 and 14): sweep files in every command, floors refused before they are
allocated, Scenario/World constructors held to the file's rules, planner names and parameters
checked at load, misspelt keys named where they are, module:Class imports only on opt-in, sane
finite ranges, and YAML that cannot blow up. Every refusal is one ScenarioError line."""

import json
import sys
import tracemalloc
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import tidyplan as tp
import tidyplan.model.limits as limits
from tidyplan.cli.app import main

ROOT = Path(__file__).parents[1]
BASE = """\
grid: {size: [10, 8]}
robot: {start: [1, 1]}
receptacles: {drawer: [9, 7], bin: [0, 7]}
objects:
  - {at: [5, 5], primitive: toss, receptacle: bin}
  - {at: [3, 2], primitive: place, receptacle: drawer}
"""
SWEEP = """\
name: sw
grid: {size: 5}
receptacles: [drawer, bin]
sweep: {size: [6, 8], objects: [2, 3], seeds: 2, seed: 4}
planners: [greedy]
"""


def refusal(write_yaml, text, **kw):
    p = write_yaml(text)
    with pytest.raises(tp.ScenarioError) as ei:
        tp.load_instances(p, **kw)
    e = ei.value
    assert e.file == str(p) and "\n" not in str(e) and len(str(e)) < 500 + len(str(p))
    return e


# ----------------------------------------------------------------------------- 1. sweep files
def test_sweep_file_instances_in_stable_order(write_yaml):
    p = write_yaml(SWEEP)
    insts = tp.load_instances(p)
    assert len(insts) == 2 * 2 * 2
    assert [(s.name, s.episode) for s in insts] == [(f"sw-{n}x{n}-{k}", e) for n in (6, 8) for k in (2, 3) for e in (0, 1)]
    assert [(s.width, s.n_objects) for s in insts[:4]] == [(6, 2), (6, 2), (6, 3), (6, 3)]
    assert tp.load_instances(p) == insts
    assert all(s.seed == 4 for s in insts)


def test_shipped_sweep_validates_and_reports_settings(capsys):
    assert main(["validate", str(ROOT / "scenarios" / "sweep.yaml"), "--episodes", "1"]) == 0
    out = " ".join(capsys.readouterr().out.split())  # the console wraps at the terminal's width
    assert "sweep of 16 setting(s)" in out and "16 instance(s)" in out and "[25, 50, 100, 200]" in out


def test_sweep_file_in_run_show_and_gym(write_yaml, tmp_path, capsys):
    p = write_yaml(SWEEP)
    assert main(["run", str(p), "--json", "--episodes", "1", "--workers", "1"]) == 0
    recs = json.loads(capsys.readouterr().out)
    assert [r["scenario"] for r in recs] == ["sw-6x6-2", "sw-6x6-3", "sw-8x8-2", "sw-8x8-3"]
    png = tmp_path / "x.png"
    assert main(["show", str(p), "--out", str(png), "--episode", "5"]) == 0 and png.exists()
    import gymnasium as gym

    import tidyplan.gym  # noqa: F401  (registers the environment)

    env = gym.make("tidyplan/Cleanup-v0", scenario=str(p), episode=3)
    assert env.unwrapped.world.scenario == tp.load_instances(p)[3]


# ----------------------------------------------------------------------------- 2. floors that cannot fit
def test_huge_floor_refused_before_allocating(write_yaml):
    tracemalloc.start()
    e = refusal(write_yaml, "grid: {size: [100000, 100000]}\nreceptacles: [a, b]\nrandom: {objects: 3}\n")
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert e.field == "grid.size" and "GiB" in e.detail and "limit of" in e.detail and "smaller grid.size" in e.detail
    assert peak < 20 * 2**20


def test_floor_limit_is_the_documented_constant(write_yaml, monkeypatch):
    monkeypatch.setattr(limits, "MAX_MODEL_BYTES", limits.estimate_bytes(50, 50, 2) - 1)
    e = refusal(write_yaml, "grid: {size: 50}\nreceptacles: [a]\nrandom: {objects: 2}\n")
    assert e.field == "grid.size" and "50x50" in e.detail
    monkeypatch.setattr(limits, "MAX_MODEL_BYTES", limits.estimate_bytes(50, 50, 2))
    assert len(tp.load_instances(write_yaml("grid: {size: 50}\nreceptacles: [a]\nrandom: {objects: 2}\n"))) == 1


def test_huge_rect_checked_before_expanding(write_yaml):
    tracemalloc.start()
    e = refusal(write_yaml, BASE + "obstacles: [{rect: [0, 0, 100000, 100000]}]\n")
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert e.field == "obstacles[0]" and "outside the 10x8 grid" in e.detail
    assert peak < 20 * 2**20


def test_large_random_floor_is_drawn_on_arrays(write_yaml):
    """A 2000x2000 random floor: no Python object per cell (a list of 4M cells alone is ~300 MB)."""
    p = write_yaml("grid: {size: 2000}\nreceptacles: [a, b]\nobstacles: [{rect: [0, 5, 1500, 5]}]\n"
                   "random: {objects: 3, toss: 1, seed: 2}\n")
    tracemalloc.start()
    (sc,) = tp.load_instances(p)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert sc.n_objects == 3 and len(sc.obstacles) == 1501
    assert peak < 150 * 2**20


def test_obstacle_cells_keep_file_order():
    sf = tp.parse_scenario({"grid": {"size": 6}, "receptacles": {"a": [5, 5]}, "robot": {"start": [0, 0]},
                            "obstacles": [[3, 3], {"rect": [2, 2, 3, 3]}, [1, 4]],
                            "objects": [{"at": [0, 5], "primitive": "toss", "receptacle": "a"}]})
    assert sf.obstacle_cells == ((3, 3), (2, 2), (2, 3), (3, 2), (1, 4))


# ----------------------------------------------------------------------------- 3. constructors
def small(**kw):
    base = dict(width=5, height=5, start=(0, 0), receptacles=(("bin", (4, 4)),),
                objects=(tp.ObjectSpec((2, 2), "toss", "bin"),))
    base.update(kw)
    return tp.Scenario(**base)


@pytest.mark.parametrize("kw, field, words", [
    (dict(objects=(tp.ObjectSpec((6, 0), "toss", "bin"),)), "objects[0].cell", "outside the 5x5 grid"),
    (dict(objects=(tp.ObjectSpec((4, 4), "toss", "bin"),)), "objects[0].cell", "already taken by receptacles[0]"),
    (dict(objects=(tp.ObjectSpec((2, 2), "toss", "sink"),)), "objects[0].receptacle", "'sink' is not a receptacle"),
    (dict(objects=(tp.ObjectSpec((2, 2), "throw", "bin"),)), "objects[0].primitive", "'toss' or 'place'"),
    (dict(obstacles=((2, 2),)), "objects[0].cell", "obstacle"),
    (dict(obstacles=((7, 2),)), "obstacles[0]", "outside"),
    (dict(start=(4, 4)), "start", "already taken"),
    (dict(v_peak=float("inf")), "v_peak", "finite"),
    (dict(cell_m=1e-320), "cell_m", "at least 0.001"),
    (dict(reach=10**9), "reach", "less than or equal to 100"),
    (dict(t_toss=-1.0), "t_toss", "greater than or equal to 0"),
    (dict(width=0), "width/height", "1.."),
    (dict(width=100000, height=100000), "width/height", "GiB"),
    (dict(mc_episodes=10**9), "mc_episodes", "10000"),
    (dict(seed=-1), "seed", "0..4294967295"),
    (dict(receptacles=(("bin", (4, 4)), ("bin", (3, 4)))), "receptacles[1]", "distinct"),
])
def test_scenario_constructor_validates_like_a_file(kw, field, words):
    with pytest.raises(tp.ScenarioError) as ei:
        small(**kw)
    assert ei.value.field == field and words in ei.value.detail


def test_replace_revalidates_and_valid_scenario_passes():
    sc = small()
    assert tp.World.from_scenario(sc).n_objects == 1
    with pytest.raises(tp.ScenarioError, match="outside"):
        replace(sc, start=(5, 0))


def test_world_checks_its_arrays():
    w = tp.World.from_scenario(small())
    with pytest.raises(tp.ScenarioError, match="static_free"):
        replace(w, static_free=np.ones(3, dtype=bool))
    with pytest.raises(tp.ScenarioError, match="start"):
        replace(w, start=25)
    with pytest.raises(tp.ScenarioError, match="Scenario"):
        tp.World.from_scenario("scenarios/small.yaml")


# ----------------------------------------------------------------------------- 4./5. names and keys
def test_misspelt_planner_and_parameter(write_yaml, capsys):
    e = refusal(write_yaml, BASE + "planners: [greedy, mtcs]\n")
    assert e.field == "planners[1]" and "unknown planner 'mtcs'" in e.detail and "did you mean 'mcts'" in e.detail
    e = refusal(write_yaml, BASE + "planners: [greedy, vi, {name: mcts, rolout: 3}]\n")
    assert e.field == "planners[2].rolout" and "unknown parameter of mcts; did you mean 'rollout'?" in e.detail
    assert "expected one of:" in e.detail and "c, max_depth" in e.detail
    rc = main(["validate", str(write_yaml(BASE + "planners: [mtcs]\n"))])
    assert rc == 2 and "planners[0]" in capsys.readouterr().err


def test_bad_planner_values_refused_at_load(write_yaml):
    e = refusal(write_yaml, BASE + "planners: [{name: vi, method: blah}]\n")
    assert e.field == "planners[0].method" and "blah" in e.detail and "one of 'layered', 'sweep'" in e.detail
    e = refusal(write_yaml, BASE + "planners: [{name: mcts, budgets: [{iterations: 0}]}]\n")
    assert e.field == "planners[0].budgets[0].iterations"


@pytest.mark.parametrize("old, new, field, hint", [
    ("primitive: toss", "primative: toss", "objects[0].primative", "did you mean 'primitive'?"),
    ("receptacles:", "recepticles:", "recepticles", "did you mean 'receptacles'?"),
    ("robot: {start", "robot: {strat: [1, 1], start", "robot.strat", "did you mean 'start'?"),
])
def test_misspelt_key_is_named_first(write_yaml, old, new, field, hint):
    e = refusal(write_yaml, BASE.replace(old, new, 1))
    assert e.field == field and "unknown key" in e.detail and hint in e.detail and "expected one of:" in e.detail
    assert "missing" not in e.detail


def test_misspelt_budget_key_at_its_place(write_yaml):
    e = refusal(write_yaml, BASE + "planners: [greedy, {name: mcts, budget: {secs: 1}}]\n")
    assert e.field == "planners[1].budget.secs"
    assert "did you mean 'seconds'?" in e.detail and "iterations, seconds" in e.detail


# ----------------------------------------------------------------------------- 6. imports
def test_file_module_class_imports_nothing_without_opt_in(write_yaml, capsys):
    sys.modules.pop("this", None)
    p = write_yaml(BASE + "planners: [greedy, 'this:X']\n")
    e = refusal(write_yaml, BASE + "planners: [greedy, 'this:X']\n")
    assert e.field == "planners[1]" and "would import module 'this'" in e.detail and "--allow-import" in e.detail
    assert main(["validate", str(p)]) == 2 and main(["run", str(p)]) == 2
    assert "this" not in sys.modules
    assert "would import module 'this'" in capsys.readouterr().err


def test_opt_in_imports_and_validate_says_what(write_yaml, tmp_path, capsys):
    (tmp_path / "hardening_plugin.py").write_text(
        "from dataclasses import dataclass\nimport tidyplan as tp\n\n@dataclass\nclass P(tp.GreedyPlanner):\n    k: int = 1\n")
    sys.path.insert(0, str(tmp_path))
    try:
        p = write_yaml(BASE + "planners: [{name: 'hardening_plugin:P', k: 2}]\n")
        assert main(["validate", str(p)]) == 2 and "hardening_plugin" not in sys.modules
        assert main(["validate", str(p), "--allow-import"]) == 0
        assert "imports (allowed by --allow-import): hardening_plugin" in capsys.readouterr().out
        bad = write_yaml(BASE + "planners: [{name: 'hardening_plugin:P', kk: 2}]\n", "bad.yaml")
        with pytest.raises(tp.ScenarioError) as ei:
            tp.load_instances(bad, allow_import=True)
        e = ei.value
        assert e.field == "planners[0].kk" and "did you mean 'k'?" in e.detail
    finally:
        sys.path.remove(str(tmp_path))
        sys.modules.pop("hardening_plugin", None)


def test_resolve_planner_gate():
    with pytest.raises(tp.UnknownPlannerError, match="not allowed"):
        tp.resolve_planner("this:X", allow_import=False)
    assert tp.resolve_planner("greedy", allow_import=False) is tp.GreedyPlanner


# ----------------------------------------------------------------------------- 7. values and YAML
ROBOT = "robot: {start: [1, 1]}"


@pytest.mark.parametrize("text, field, words", [
    (BASE.replace(ROBOT, "robot: {start: [1, 1], v_peak: .inf}"), "robot.v_peak", "finite"),
    (BASE.replace(ROBOT, "robot: {start: [1, 1], v_peak: 1.0e-320}"), "robot.v_peak", "at least 0.001"),
    (BASE.replace(ROBOT, "robot: {start: [1, 1], t_toss: .inf}"), "robot.t_toss", "finite"),
    (BASE.replace(ROBOT, "robot: {start: [1, 1], t_pick: .nan}"), "robot.t_pick", "finite"),
    (BASE.replace(ROBOT, "robot: {start: [1, 1], reach: 1000000000}"), "robot.reach", "less than or equal to 100"),
    (BASE.replace(ROBOT, "robot: {start: [1, 1], reach: 1.0e+9}"), "robot.reach", "valid integer"),
    (BASE.replace(ROBOT, "robot: {start: [1, 1], reach: true}"), "robot.reach", "valid integer"),
    (BASE.replace(ROBOT, "robot: {start: [1, 1], reach: '3'}"), "robot.reach", "valid integer"),
    (BASE.replace(ROBOT, "robot: {start: [1, true]}"), "robot.start", "two integers"),
    (BASE.replace("size: [10, 8]", "size: [10, 8], cell_m: 1.0e+308"), "grid.cell_m", "less than or equal to 100"),
    (BASE.replace("size: [10, 8]", "size: [10, 8], cell_m: 1.0e308"), "grid.cell_m", "signed exponent"),
    (BASE + "dynamics: {slip: 0.1, episodes: 1000000000}\n", "dynamics.episodes", "10000"),
    (BASE + "dynamics: {slip: 0.1, seed: -3}\n", "dynamics.seed", "greater than or equal to 0"),
    ("grid: {size: 9}\nreceptacles: [a]\nrandom: {objects: 2, episodes: 1000000000}\n", "random.episodes", "10000"),
    ("grid: {size: 9}\nreceptacles: [a]\nrandom: {objects: 2, seed: 100000000000}\n", "random.seed", "4294967295"),
    ("grid: {size: 9}\nreceptacles: [a]\nrandom: {objects: 2, seed: 4294967295, episodes: 2}\n", "random.seed",
     "seed + episodes"),
    ("grid: {size: 1}\nreceptacles: [a]\nrandom: {objects: 1}\n", "random.objects", "need 3 free cell(s)"),
    ("name: " + "x" * 100000 + "\n" + BASE, "name", "at most 200 characters"),
    (BASE + "planners: [{name: greedy, budget: {seconds: 0}}]\n", "planners[0].budget.seconds", "greater than 0"),
    (BASE + "planners: [{name: greedy, budget: {seconds: .inf}}]\n", "planners[0].budget.seconds", "finite"),
    (BASE + "planners: [{name: greedy, budget: {iterations: -5}}]\n", "planners[0].budget.iterations",
     "greater than or equal to 1"),
])
def test_values_out_of_range(write_yaml, text, field, words):
    e = refusal(write_yaml, text)
    assert e.field == field and words in e.detail
    assert len(e.detail) < 400  # never echoes megabytes of input


@pytest.mark.parametrize("text, words", [
    (BASE + "robot: {start: [2, 2]}\n", "duplicate key 'robot' (first at line 2"),
    (BASE.replace("{at: [5, 5], primitive: toss,", "{at: [5, 5], primitive: toss, at: [1, 2],"), "duplicate key 'at'"),
    ("[" * 5000 + "]" * 5000, "nested more than"),
    ("a: &a [1, 2, 3, 4, 5, 6, 7, 8, 9]\n" + "".join(
        f"{c}: &{c} [{', '.join([f'*{p}'] * 9)}]\n" for p, c in zip("abcdefg", "bcdefgh")), "expands to more than"),
    ("a: &a [x, *a]\n", "recursive"),
    ("!!python/object/apply:os.system ['echo pwned']\n", "unsupported YAML tag '!!python/object/apply:os.system'"),
    (BASE + "random: !!python/object:collections.OrderedDict {}\n", "unsupported YAML tag"),
    (BASE + "1: 2\n", "not a name"),
    (BASE + "big: 1" + "0" * 5000 + "\n", "more than 4300 digits"),
])
def test_yaml_refusals_are_one_line(write_yaml, text, words):
    e = refusal(write_yaml, text)
    assert words in e.detail and e.field.startswith(("line ", "")) and len(str(e)) < 600


def test_recursive_alias_has_a_position(write_yaml):
    assert refusal(write_yaml, "a: &a [x, *a]\n").field.startswith("line 1")


def test_file_size_cap(write_yaml, monkeypatch):
    monkeypatch.setattr(limits, "MAX_FILE_BYTES", 1000)
    import tidyplan.model.safe_yaml as safe_yaml
    monkeypatch.setattr(safe_yaml, "MAX_FILE_BYTES", 1000)
    e = refusal(write_yaml, BASE + "#" * 2000 + "\n")
    assert "over the limit" in e.detail


def test_cli_seed_and_episodes_ranges(write_yaml, capsys):
    p = write_yaml("grid: {size: 9}\nreceptacles: [a]\nrandom: {objects: 2}\n")
    for argv, fld in ((["--seed", "-1"], "--seed"), (["--episodes", "1000000000"], "--episodes"),
                      (["--seed", "99999999999"], "--seed")):
        assert main(["validate", str(p)] + argv) == 2
        err = capsys.readouterr().err
        assert fld in err and "Traceback" not in err
    assert main(["show", str(p), "--out", "never.png", "--seed", "1", "--episode", "99999999999"]) == 2
    assert "--episode" in capsys.readouterr().err


def test_explicit_objects_with_random_start_never_start_on_an_object(write_yaml):
    text = "grid: {size: [3, 2]}\nreceptacles: {a: [0, 0]}\nobjects:\n" + "".join(
        f"  - {{at: [{x}, {y}], primitive: toss, receptacle: a}}\n" for x, y in ((1, 0), (2, 0), (0, 1), (1, 1)))
    for seed in range(8):
        (sc,) = tp.load_instances(write_yaml(text), seed=seed)
        assert sc.start == (2, 1)


RAND = """\
name: rand1
grid: {size: 12}
receptacles: [drawer, closet, bin]
obstacles: [{rect: [3, 3, 8, 3]}, [3, 3], {rect: [1, 5, 2, 9]}]
random: {objects: 5, toss: 2, seed: 11, episodes: 6}
"""
CORRIDOR = """\
name: rand2
grid: {size: [9, 3]}
receptacles: [bin]
robot: {start: [0, 1]}
obstacles: [[4, 0], [4, 2]]
random: {objects: 3, toss: 1, seed: 0, episodes: 30}
"""


@pytest.mark.parametrize("source, pins, n", [
    ("large.yaml", ["78f1da2c6e4039e1", "22306a3215b429eb", "78e7dd2439e08aa4"], 5),
    ("budgets.yaml", ["4f55f0ee43525eb9", "f6c8953ff016cf8b", "b7c5c2d901f1e09e"], 5),
    ("paper.yaml", ["11f5a1197f72b07a", "c226d1f7f5499698", "ab150147aa54745e"], 120),
    (RAND, ["efd139d603b88c9d", "cfba9b4a5178608f", "d8f7e155fac070ed"], 6),
    (CORRIDOR, ["fee2b296c454b4e3", "bc6ed6f6b7b96349", "8c23707801f55ecd"], 30),
])
def test_random_draws_unchanged_by_array_drawing(write_yaml, source, pins, n):
    """Content hashes of the instances drawn by the list-of-cells loader before this change."""
    from tidyplan.study.runner import scenario_hash

    p = ROOT / "scenarios" / source if source.endswith(".yaml") else write_yaml(source)
    insts = tp.load_instances(p)
    assert len(insts) == n and [scenario_hash(s) for s in insts[:3]] == pins
