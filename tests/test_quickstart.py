"""The README's quick start and the docs' example commands, run as a new user runs them: the
console script, in a fresh directory holding the shipped scenarios, on an 80-column terminal.
Each must exit 0 and print output that reads whole: no traceback, nothing cut with an ellipsis,
no table line over 80 columns (plain text is never hard-wrapped when piped).

Where a documented command takes minutes, the test adds a flag that keeps its shape but not its
cost (``--episodes 1``, a small ``--budget``, ``--planner greedy``); the comment says which. Every
command here finishes in well under 30 s on the project's 2-core CI machine.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import assert_reads_whole

ROOT = Path(__file__).parents[1]
WIDTH = 80

COMMANDS = {
    # README quick start, exactly (about 15 s on 2 cores: 5 floors x (ordering + mcts at 2 s) / 2 workers)
    "readme-quickstart": (["run", "scenarios/large.yaml"], ["large (5 instances)", "ordering", "mcts"]),
    "readme-planners": (["planners"], ["greedy", "ortools"]),
    "readme-planner-detail": (["planners", "mcts"], ["default budget", "exact_max_work"]),
    "readme-validate": (["validate", "scenarios/large.yaml"], ["all feasible"]),
    "readme-reproduce": (["reproduce"], ["250.69", "374.67"]),
    # README: the paper's six settings, 20 instances each; one instance each here
    "readme-paper": (["run", "scenarios/paper.yaml", "--episodes", "1"], ["paper-10-3-1", "vi"]),
    "readme-warmup": (["warmup", "--planner", "greedy"], ["numba cache"]),
    # docs/studies.md section 1 (minutes at the file's 0.05-5 s ladder): one floor at 0.05 s
    "studies-budgets": (["run", "scenarios/budgets.yaml", "--out", "budgets/", "--budget", "0.05s", "--episodes", "1"],
                        ["budgets (1 instance)", "rtdp"]),
    # docs/studies.md section 2 (11.5 min with four planners): greedy alone
    "studies-sweep": (["sweep", "scenarios/sweep.yaml", "--out", "sweep/", "--planner", "greedy"],
                      ["fitted growth", "cells^"]),
    "studies-animate": (["animate", "scenarios/small.yaml", "--planner", "vi", "--vs", "greedy", "--out",
                         "small-vi-vs-greedy.gif"], ["vi: t_total 133.98 s", "greedy: t_total 196.97 s"]),
    "studies-show": (["show", "scenarios/large.yaml", "--out", "large.png"], ["wrote large.png"]),
    "stochastic": (["run", "scenarios/stochastic.yaml", "--planner", "greedy"], ["greedy"]),
    "help": (["--help"], ["warmup", "planners"]),
    **{f"help-{c}": ([c, "--help"], ["usage:"]) for c in
       ("run", "sweep", "animate", "show", "validate", "reproduce", "planners", "warmup")},
}


def _console_script() -> str:
    beside = Path(sys.executable).parent / "tidyplan"
    found = str(beside) if beside.exists() else shutil.which("tidyplan")
    if not found:
        pytest.skip("the tidyplan console script is not installed")
    return found


@pytest.fixture(scope="module")
def user_dir(tmp_path_factory):
    """A fresh directory with a copy of the shipped scenarios, as a new user's checkout has."""
    d = tmp_path_factory.mktemp("newuser")
    shutil.copytree(ROOT / "scenarios", d / "scenarios")
    return d


def _reads_whole(text: str) -> None:
    assert_reads_whole(text, WIDTH)  # tables fit; plain text is one line per message when piped


#: Commands that run whole studies for tens of seconds: the slow tier.
SLOW_COMMANDS = {"readme-quickstart"}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW_COMMANDS else n for n in COMMANDS])
def test_documented_command_reads_whole(name, user_dir):
    argv, expect = COMMANDS[name]
    env = dict(os.environ, COLUMNS=str(WIDTH), PYTHONPATH=str(ROOT))  # this checkout's tidyplan
    res = subprocess.run([_console_script(), *argv], cwd=user_dir, env=env, capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stderr
    _reads_whole(res.stdout)
    for line in res.stderr.splitlines():  # notes on stderr are single lines; none may be a traceback
        assert "Traceback" not in line and "…" not in line
    for word in expect:
        assert word in res.stdout, f"{word!r} missing from:\n{res.stdout}"
