"""Shared fixtures: the golden scenarios (copied from the project contract into tests/data)."""

import json
from pathlib import Path

import pytest
from hypothesis import settings

# Every property test is deterministic (the same examples on every run and machine) and keeps no
# example database between runs; a test's own @settings override only the fields it names.
settings.register_profile("tidyplan", derandomize=True, database=None)
settings.load_profile("tidyplan")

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
