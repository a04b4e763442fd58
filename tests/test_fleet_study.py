"""The fleet study's floor (issue 21 item 7): scenarios/fleet.yaml is the furnished 100x100 home
with 60 objects, 3 robots and baskets of 3 that the issue's targets and bench_fleet.py use."""

from pathlib import Path

import tidyplan as tp
from tidyplan.cli.app import main

FLEET = Path(__file__).resolve().parents[1] / "scenarios" / "fleet.yaml"


def test_fleet_yaml_is_the_issues_furnished_home():
    (sc,) = tp.load_instances(FLEET)
    assert (sc.width, sc.height) == (100, 100) and sc.n_objects == 60 and sc.is_fleet
    assert len(sc.robots) == 3 and all(r.capacity == 3 for r in sc.robots)
    assert len(sc.obstacles) > 0  # furnished
    fw = tp.FleetWorld.from_scenario(sc)
    assert len(set(fw.starts.tolist())) == 3


def test_fleet_yaml_validates(capsys):
    assert main(["validate", str(FLEET)]) == 0
