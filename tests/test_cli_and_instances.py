"""`tidyplan run/validate/planners` and the random-instance contract (episode k uses seed + k)."""

import json
from pathlib import Path

import pytest

import tidyplan as tp
from tidyplan.cli.app import main

from conftest import GOLDEN

ROOT = Path(__file__).parents[1]
RANDOM = """\
grid: {size: 12}
receptacles: [drawer, closet, bin]
obstacles: [{rect: [3, 3, 8, 3]}]
random: {objects: 5, toss: 2, seed: 11, episodes: 3}
"""

RECORD_FIELDS = {"scenario", "episode", "planner", "t_total", "t_travel", "t_handling", "plan_s", "optimal", "valid"}


def test_run_json_records(capsys):
    assert main(["run", str(GOLDEN / "golden-00.yaml"), "--json"]) == 0
    recs = json.loads(capsys.readouterr().out)
    assert len(recs) == 1
    r = recs[0]
    assert RECORD_FIELDS <= set(r)
    assert r["planner"] == "greedy" and r["valid"] is True and r["optimal"] is False
    assert r["t_total"] == pytest.approx(86.952060277, abs=1e-6)
    assert r["t_total"] == pytest.approx(r["t_travel"] + r["t_handling"])


def test_run_table(capsys):
    assert main(["run", str(ROOT / "scenarios" / "small.yaml")]) == 0
    out = capsys.readouterr().out
    assert "greedy" in out and "mean t_total" in out


def test_random_instances_are_reproducible(write_yaml):
    p = write_yaml(RANDOM)
    a = tp.load_instances(p)
    b = tp.load_instances(p)
    assert a == b and len(a) == 3
    assert [s.episode for s in a] == [0, 1, 2]
    assert len({s.objects for s in a}) == 3  # different episodes differ
    assert all(s.n_objects == 5 and s.n_toss == 2 for s in a)
    # episode k uses seed + k: episode 1 of seed 11 is episode 0 of seed 12
    (c,) = tp.load_instances(p, seed=12, episodes=1)
    assert c.objects == a[1].objects and c.start == a[1].start and c.receptacles == a[1].receptacles
    for s in a:
        assert tp.feasibility_report(tp.World.from_scenario(s)) == ([], [])
        cells = [s.start] + [c for _, c in s.receptacles] + [o.cell for o in s.objects] + list(s.obstacles)
        assert len(cells) == len(set(cells))


def test_infeasible_draws_are_redrawn(write_yaml):
    # A corridor world where many random draws wall things in; every returned instance is feasible.
    p = write_yaml("grid: {size: [9, 3]}\nreceptacles: [bin]\nobstacles: [[4, 0], [4, 2]]\n"
                   "random: {objects: 3, toss: 1, seed: 0, episodes: 8}\n")
    for s in tp.load_instances(p):
        assert tp.feasibility_report(tp.World.from_scenario(s)) == ([], [])


def test_cli_seed_and_episodes(write_yaml, capsys):
    p = write_yaml(RANDOM)
    assert main(["run", str(p), "--json", "--seed", "4", "--episodes", "2"]) == 0
    recs = json.loads(capsys.readouterr().out)
    assert [(r["episode"], r["seed"]) for r in recs] == [(0, 4), (1, 4)]


def test_validate_and_planners(capsys):
    assert main(["validate", str(ROOT / "scenarios" / "large.yaml")]) == 0
    assert "all feasible" in capsys.readouterr().out
    assert main(["planners"]) == 0
    assert "greedy" in capsys.readouterr().out


def test_help_is_complete(capsys):
    for argv in (["--help"], ["run", "--help"], ["validate", "--help"]):
        with pytest.raises(SystemExit) as ei:
            main(argv)
        assert ei.value.code == 0
    out = capsys.readouterr().out
    for word in ("run", "validate", "planners", "--planner", "--json", "--seed", "--episodes"):
        assert word in out


def test_multi_document_file(write_yaml, capsys):
    text = (GOLDEN / "golden-00.yaml").read_text() + "---\n" + (GOLDEN / "golden-01.yaml").read_text()
    p = write_yaml(text)
    assert [s.name for s in tp.load_instances(p)] == ["golden-00", "golden-01"]
    assert main(["run", str(p), "--json"]) == 0
    assert [r["scenario"] for r in json.loads(capsys.readouterr().out)] == ["golden-00", "golden-01"]


@pytest.mark.parametrize("name", ["small.yaml", "large.yaml", "paper.yaml"])
def test_shipped_scenarios_validate(name):
    assert tp.load_instances(ROOT / "scenarios" / name, episodes=1)
