"""Shared fixtures: the golden scenarios (copied from the project contract into tests/data)."""

import json
import os
from pathlib import Path

import pytest
from hypothesis import settings

# Every property test is deterministic (the same examples on every run and machine) and keeps no
# example database between runs; a test's own @settings override only the fields it names.
settings.register_profile("tidyplan", derandomize=True, database=None)
settings.load_profile("tidyplan")


def pytest_configure(config):
    """Under pytest-xdist, compile (or load) tidyplan's kernels once in the controlling process
    before the workers start: on a cold numba cache each worker then loads them instead of
    compiling the same kernels side by side. One process (``-n 0``) compiles as the tests go."""
    if getattr(config, "workerinput", None) is not None or not getattr(config.option, "numprocesses", None):
        return
    if config.option.collectonly or os.environ.get("TIDYPLAN_TEST_NO_WARMUP"):
        return
    from tidyplan.study.warmup import warm_up

    warm_up()


DATA = Path(__file__).parent / "data"
GOLDEN = DATA / "golden"
GOLDEN_FIGURES = json.loads((GOLDEN / "figures.json").read_text())


def golden_ids():
    return [f["file"] for f in GOLDEN_FIGURES]


@pytest.fixture
def write_yaml(tmp_path):
    """Write YAML text to a file in tmp_path and return its path."""

    def _write(text: str, name: str = "scenario.yaml") -> Path:
        p = tmp_path / name
        p.write_text(text)
        return p

    return _write


def table_lines(text: str) -> list[str]:
    """The lines of the tables in a command's output: rich pads every line of a table (its title
    included) to the table's width, so a table is the run of equally long lines around its header
    rule (a line of ``─`` only). Plain text is not hard-wrapped off a terminal, so only these
    lines must fit the width."""
    lines = text.splitlines()
    keep: set[int] = set()
    for i, ln in enumerate(lines):
        if ln and set(ln) == {"─"}:
            lo = hi = i
            while lo > 0 and len(lines[lo - 1]) == len(ln):
                lo -= 1
            while hi + 1 < len(lines) and len(lines[hi + 1]) == len(ln):
                hi += 1
            keep.update(range(lo, hi + 1))
    return [lines[i] for i in sorted(keep)]


def assert_reads_whole(text: str, width: int = 80) -> None:
    """No table line wider than ``width``, nothing cut with an ellipsis, no traceback."""
    assert "…" not in text and "Traceback" not in text, text
    long = [ln for ln in table_lines(text) if len(ln) > width]
    assert not long, f"table lines over {width} columns: {long}"
