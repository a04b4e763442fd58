"""Fuzzing the loader (issue 11's "done when"): thousands of mutated scenario files, derandomized.

Starting from the documented examples (scenarios/*.yaml, the README's example, the golden files)
each case deletes keys, swaps types, plants huge / negative / NaN / infinite numbers, unicode and
very long strings, misspells keys, moves items onto other kinds of item, empties lists, and, at the
text level, adds anchors and alias bombs, duplicate keys, ``!!python/object`` tags, deep nesting
and truncation. Every case must be a valid result or one clean ``ScenarioError`` line naming the
file (and, through the CLI, exit status 2 with no traceback); never another exception, a hang
(an alarm per case) or more than 1 GB of memory.
"""

import copy
import io
import re
import resource
import signal
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tidyplan as tp
from tidyplan.cli.app import main
from tidyplan.model.instances import scenario_instances
from tidyplan.model.scenario import load_scenarios

ROOT = Path(__file__).parents[1]
README_EXAMPLE = re.search(r"## Scenario files\n\n```yaml\n(.*?)```", (ROOT / "README.md").read_text(), re.S).group(1)
SEED_TEXTS = [README_EXAMPLE] + [p.read_text() for p in sorted((ROOT / "scenarios").glob("*.yaml"))] + [
    p.read_text() for p in sorted((ROOT / "tests" / "data" / "golden").glob("*.yaml"))]
SEEDS = [d for t in SEED_TEXTS for d in yaml.safe_load_all(t) if isinstance(d, dict)]

NASTY = [None, True, False, 0, -1, 1, 2, 3, 7, 10**12, -10**9, 2**64, 1e308, -1e308, float("nan"), float("inf"),
         float("-inf"), 1e-320, 0.5, -0.0, "", "x" * 5000, "ünïcødé ✓ 𝔘", "\x00\t", "1e9", "3", "greedy", "mtcs",
         "this:X", [], {}, [0], [1, 2, 3], [[1, 2]], [-1, -1], [10**9, 10**9], {"rect": [0, 0, 10**6, 10**6]},
         {"rect": [0, 0, 2, 2]}, [[[[[]]]]], {"at": [1, 1], "primitive": "toss", "receptacle": "bin"},
         {"iterations": 0}, {"seconds": -1}, {"name": "mcts", "rolout": 3}, [3, 3], [100000, 100000], [1, 1]]
TYPOS = {"primitive": "primative", "receptacles": "recepticles", "seconds": "secs", "objects": "objets",
         "start": "strat", "size": "sise", "rect": "rekt", "episodes": "episdoes", "budget": "budjet"}
EPISODE_CAP = 2
DRAW_CELLS = 40_000   # instances are drawn (feasibility included) for floors up to 200x200
MAX_RSS_KB = 1 << 20  # 1 GiB more than the process had already used when this module was imported
BASE_RSS_KB = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


class Hang(Exception):
    pass


def _alarm(signum, frame):
    raise Hang("a loader case ran for more than 30 s")


def paths_of(node, prefix=()):
    """Every (path, container) in a parsed document, containers first."""
    out = [prefix]
    if isinstance(node, dict):
        for k, v in node.items():
            out += paths_of(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node[:8]):
            out += paths_of(v, prefix + (i,))
    return out


def get(node, path):
    for p in path:
        node = node[p]
    return node


@st.composite
def mutated_data(draw):
    data = copy.deepcopy(draw(st.sampled_from(SEEDS)))
    for _ in range(draw(st.integers(1, 3))):
        paths = paths_of(data)
        path = draw(st.sampled_from(paths))
        if not path:
            continue
        parent, key = get(data, path[:-1]), path[-1]
        op = draw(st.sampled_from(["delete", "nasty", "nasty", "typo", "other_item", "empty", "scale", "extra"]))
        if op == "delete":
            del parent[key]
        elif op == "nasty":
            parent[key] = copy.deepcopy(draw(st.sampled_from(NASTY)))
        elif op == "typo" and isinstance(parent, dict):
            parent[TYPOS.get(key, str(key)[::-1] or "x")] = parent.pop(key)
        elif op == "other_item":  # a subtree of another kind in this place
            parent[key] = copy.deepcopy(get(data, draw(st.sampled_from(paths))))
        elif op == "empty":
            parent[key] = [] if isinstance(parent[key], list) else {} if isinstance(parent[key], dict) else ""
        elif op == "scale" and isinstance(parent[key], (int, float)) and not isinstance(parent[key], bool):
            parent[key] = parent[key] * draw(st.sampled_from([-1, 0, 2, 1000, 10**6, 10**15]))
        elif op == "extra" and isinstance(parent, dict):
            parent[draw(st.sampled_from(["colour", "x" * 300, "ñ", "planners", "sweep", "dynamics"]))] = 1
    return data


BOMB = "bomb0: &b0 [1, 2, 3, 4, 5, 6, 7, 8, 9]\n" + "".join(
    f"bomb{i}: &b{i} [{', '.join([f'*b{i - 1}'] * 9)}]\n" for i in range(1, 8))


@st.composite
def mutated_text(draw):
    text = yaml.safe_dump(draw(mutated_data()), allow_unicode=True, sort_keys=False, width=200)
    op = draw(st.sampled_from(["none", "none", "none", "dup", "bomb", "tag", "deep", "cut", "alias", "docs", "tab"]))
    if op == "dup":
        line = draw(st.sampled_from([ln for ln in text.splitlines() if ln and not ln.startswith(" ")] or ["a: 1"]))
        text += line + "\n"
    elif op == "bomb":
        text = BOMB + text
    elif op == "tag":
        text = text.replace(": ", ": !!python/object/apply:os.system ", 1)
    elif op == "deep":
        text += "deep: " + "[" * draw(st.integers(30, 3000)) + "]" * 3000 + "\n"
    elif op == "cut":
        text = text[: draw(st.integers(0, len(text)))]
    elif op == "alias":
        text = "anchor: &a {size: [5, 5]}\n" + text.replace("grid:", "grid: *a\nold_grid:", 1)
    elif op == "docs":
        text = text + "---\n" + text
    elif op == "tab":
        text = text.replace("  ", "\t", 1)
    return text


def check_case(tmp_path, text: str) -> None:
    p = tmp_path / "case.yaml"
    p.write_text(text, encoding="utf-8")
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(30)
    try:
        try:
            sfs = load_scenarios(p)
            for sf in sfs:
                points = sf.sweep.points(sf.grid.cell_m) if sf.sweep is not None else []
                big = max((q[0] ** 2 for q in points), default=0) if sf.sweep is not None else sf.size[0] * sf.size[1]
                if big <= DRAW_CELLS and (sf.sweep is None or len(points) <= 16):
                    insts = scenario_instances(sf, episodes=EPISODE_CAP if sf.sweep is None else 1, path=str(p))
                    assert insts and all(isinstance(s, tp.Scenario) for s in insts)
        except tp.ScenarioError as e:
            msg = str(e)
            assert e.file.startswith(str(p)), msg
            assert "\n" not in msg and len(msg) < 500 + len(str(p)), msg[:1000]
            assert "Traceback" not in msg
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - BASE_RSS_KB < MAX_RSS_KB


FUZZ = settings(derandomize=True, max_examples=2500, deadline=None, database=None,
                suppress_health_check=list(HealthCheck))


@pytest.mark.slow
@FUZZ
@given(text=mutated_text())
def test_loader_survives_mutated_files(tmp_path_factory, text):
    check_case(tmp_path_factory.getbasetemp(), text)


@settings(derandomize=True, max_examples=100, deadline=None, database=None, suppress_health_check=list(HealthCheck))
@given(text=mutated_text(), command=st.sampled_from(["validate", "run"]))
def test_cli_survives_mutated_files(tmp_path_factory, text, command):
    p = tmp_path_factory.getbasetemp() / "cli_case.yaml"
    p.write_text(text, encoding="utf-8")
    argv = ["validate", str(p), "--episodes", "1"]
    if command == "run":
        try:  # run only small floors (greedy, one episode): this is about the loader, not planning
            sfs = load_scenarios(p)
            small = all(sf.sweep is None and sf.size[0] * sf.size[1] <= 10_000 for sf in sfs)
        except tp.ScenarioError:
            small = True
        if small:
            argv = ["run", str(p), "--planner", "greedy", "--episodes", "1", "--workers", "1", "--json"]
    out, err = io.StringIO(), io.StringIO()
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(60)
    try:
        with redirect_stdout(out), redirect_stderr(err):
            rc = main(argv)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    e = err.getvalue()
    assert rc in (0, 2), e[:1000]
    assert "Traceback" not in e
    if rc == 2:
        lines = [ln for ln in e.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("tidyplan: error: ") and str(p) in lines[0], e[:1000]
        assert out.getvalue() == ""


def test_fuzz_seeds_are_the_documented_examples():
    assert len(SEEDS) >= 1 + 6 + 12
    for t in SEED_TEXTS[:1]:
        assert "receptacles" in t


@pytest.mark.parametrize("text", [BOMB + "grid: {size: 5}\n", "a: " + "[" * 100000 + "]" * 100000])
def test_fuzz_text_extremes(tmp_path, text):
    check_case(tmp_path, text)
