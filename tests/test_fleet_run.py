"""``tidyplan run`` on a fleet file (SPEC 9): greedy runs the fleet baseline, judged by the fleet
judge; records carry makespan, t_sum and per-robot figures; other planners refuse."""

import json
from pathlib import Path

import pytest

import tidyplan as tp
from tidyplan.cli.app import main
from tidyplan.study.records import record_from_json

from test_scenario_errors import BASE

FLEET_SMALL = Path(__file__).resolve().parents[1] / "scenarios" / "fleet-small.yaml"


def run_json(capsys, *argv):
    assert main(["run", *map(str, argv), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_fleet_small_runs_greedy_and_records_the_fleet_figures(capsys):
    recs = run_json(capsys, FLEET_SMALL)
    assert len(recs) == 3 and all(r["valid"] and r["planner"] == "greedy" for r in recs)
    for r in recs:
        assert r["t_total"] == r["makespan"] == max(d["finish"] for d in r["robots"])
        assert r["t_sum"] == pytest.approx(sum(d["finish"] for d in r["robots"]))
        assert len(r["robots"]) == 3 and sum(d["objects"] for d in r["robots"]) == r["n_objects"] == 10
        assert r["t_travel"] == pytest.approx(sum(d["t_travel"] for d in r["robots"]))
        back = record_from_json(r)
        assert back.makespan == r["makespan"] and back.robots == r["robots"]


def test_the_text_output_names_makespan_and_t_sum(capsys):
    assert main(["run", str(FLEET_SMALL)]) == 0
    out = capsys.readouterr().out
    assert out.count("makespan") == 3 and "t_sum" in out and "robots' finish/objects" in out


def test_other_planners_refuse_fleets(capsys):
    recs = run_json(capsys, FLEET_SMALL, "--planner", "vi", "--episodes", "1")
    (r,) = [r for r in recs if r["planner"] == "vi"]
    assert r["refused"] and "only greedy" in r["refused"] and r["t_total"] is None


def test_sum_objective_and_ignore(write_yaml, capsys):
    text = FLEET_SMALL.read_text().replace("objective: makespan", "objective: sum")
    (avoid,) = run_json(capsys, write_yaml(text), "--episodes", "1")
    assert avoid["valid"] and avoid["t_total"] == avoid["t_sum"] > avoid["makespan"]
    (ignore,) = run_json(capsys, write_yaml(text.replace("collisions: avoid", "collisions: ignore"), "i.yaml"),
                         "--episodes", "1")
    assert ignore["valid"] and ignore["stats"]["collisions"] == "ignore" and avoid["stats"]["collisions"] == "avoid"


def test_a_fleet_of_one_with_capacity_one_gives_todays_figure(write_yaml, capsys):
    text = BASE + "  - {at: [7, 1], primitive: place, receptacle: bin}\n"
    (plain,) = run_json(capsys, write_yaml(text))
    (fleet,) = run_json(capsys, write_yaml(text + "fleet: {robots: 1}\n", "f.yaml"))
    assert fleet["t_total"] == fleet["makespan"] == fleet["t_sum"] == plain["t_total"]
    assert plain["makespan"] is None and fleet["scenario_hash"] != plain["scenario_hash"]


def test_single_robot_entry_points_refuse_a_fleet_instead_of_ignoring_it(capsys, tmp_path):
    """The single-robot model (its planners, Gym, export) refuses a SPEC 9 instance with one line,
    rather than planning for robot 0 alone (animate draws fleets: tests/test_fleet_frontends.py)."""
    sc = tp.load_instances(FLEET_SMALL, episodes=1)[0]
    with pytest.raises(tp.PlannerRefusedError, match="SPEC 9"):
        tp.CleanupMDP(tp.World.from_scenario(sc))
    import gymnasium as gym

    import tidyplan.gym  # noqa: F401  (registers the environments)

    with pytest.raises(tp.PlannerRefusedError, match="SPEC 9"):
        gym.make("tidyplan/Cleanup-v0", scenario=str(FLEET_SMALL))
    for argv in (["export", str(FLEET_SMALL), "--planner", "greedy", "--format", "json"],):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "SPEC 9" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
