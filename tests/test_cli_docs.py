"""What the docs and ``tidyplan planners`` say agrees with the code: the planners that act under
``observe:``, the obstacle limit, and one-line planner descriptions that are whole sentences."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tidyplan.cli.app import main
from tidyplan.cli.planner_info import summary_line
from tidyplan.model import limits as L
from tidyplan.planners.base import available_planners, resolve_planner
from tidyplan.planners.explore import observing_planners

ROOT = Path(__file__).parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


@pytest.mark.parametrize("name", available_planners())
def test_no_planner_description_is_cut_mid_sentence(name):
    line = summary_line(resolve_planner(name))
    assert line and line[-1] in ".!?", f"{name}: {line!r}"
    assert "``" not in line and "\n" not in line


def test_docs_list_the_planners_that_act_under_observe():
    real = observing_planners()
    lists = []
    for doc in DOCS:
        text = doc.read_text()
        # the refusal as the code prints it, quoted in the docs
        lists += [(doc.name, m[1].split(", ")) for m in re.finditer(r"use one of: ((?:\w+, )*\w+)", text)]
        # prose: "... that can act ...: `a`, `b`, ..."
        lists += [(doc.name, re.findall(r"`(\w+)`", m[1]))
                  for m in re.finditer(r"can act\b[^:.]*:\s*((?:`\w+`(?:,\s*)?)+)", text)]
    assert len(lists) >= 3, lists
    wrong = [(doc, names) for doc, names in lists if sorted(names) != real]
    assert not wrong, f"the planners that act under observe: are {real}; the docs say {wrong}"


def test_tidyplan_planners_prints_the_observing_set(capsys):
    assert main(["planners"]) == 0
    assert f"these act on what the robot has seen: {', '.join(observing_planners())}." in capsys.readouterr().out


def test_docs_state_the_obstacle_limit_of_the_code():
    text = (ROOT / "docs" / "scenarios.md").read_text()
    row = next(ln for ln in text.splitlines() if ln.startswith("| `obstacles` |"))
    assert f"at most {L.MAX_OBSTACLE_ENTRIES:,} entries covering at most {L.MAX_OBSTACLE_CELLS:,} cells" in row
