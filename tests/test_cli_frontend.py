"""The first-contact command line: tables that fit 80 columns, python -m, module:Class from the
cwd, --budget, planners NAME, and the notes a user needs (resumed, ignored --episodes, missing
ffmpeg up front); warmup and the cold-compile notice are in test_warmup.py."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import tidyplan as tp
from tidyplan.cli.app import main
from tidyplan.cli.budget import override_budgets, parse_budget
from tidyplan.errors import TidyplanError
from tidyplan.cli.planner_info import UNDOCUMENTED, docstring_params, planner_params
from tidyplan.model.scenario import BudgetModel, PlannerSpec

from conftest import GOLDEN, assert_reads_whole, table_lines

ROOT = Path(__file__).parents[1]
SMALL = ROOT / "scenarios" / "small.yaml"
STOCHASTIC = Path(__file__).parent / "data" / "stochastic-small.yaml"
RANDOM = """\
grid: {size: 10}
receptacles: [drawer, bin]
random: {objects: 3, toss: 1, seed: 2, episodes: 2}
"""


def _reads_whole(text: str, width: int = 80) -> None:
    """Tables no wider than the terminal, nothing cut with an ellipsis, no traceback."""
    assert_reads_whole(text, width)
    assert table_lines(text), "no table in the output"


@pytest.fixture
def cols80(monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")


# ----------------------------------------------------------------------------- tables at 80 columns
def test_run_summary_fits_80_columns_with_whole_numbers(cols80, capsys):
    assert main(["run", str(SMALL), "--workers", "1"]) == 0
    out = capsys.readouterr().out
    _reads_whole(out)
    # the figures are printed whole: greedy 196.97 s, optimum 133.98 s, 31.98% better, 47.01% gap
    for figure in ("196.97", "133.98", "+31.98%", "47.01%", "ordering", "mcts"):
        assert figure in out
    assert "mean t_total" in out


def test_stochastic_summary_fits_80_and_wide_terminal_shows_more(monkeypatch, capsys):
    monkeypatch.setenv("COLUMNS", "80")
    assert main(["run", str(STOCHASTIC), "--planner", "greedy", "--workers", "1"]) == 0
    narrow = capsys.readouterr().out
    _reads_whole(narrow)
    assert "153.03" in narrow and "Not shown at this width" in narrow
    monkeypatch.setenv("COLUMNS", "200")
    assert main(["run", str(STOCHASTIC), "--planner", "greedy", "--workers", "1"]) == 0
    wide = capsys.readouterr().out
    _reads_whole(wide, 200)
    assert "cert. gap" in wide and "CRN Δ s" in wide and "Not shown" not in wide


def test_sweep_table_fits_80_columns(cols80, write_yaml, tmp_path, capsys):
    p = write_yaml("name: sw\ngrid: {size: 5}\nreceptacles: [drawer, bin]\n"
                   "sweep: {size: [8, 12], objects: [2, 3], seeds: 1}\n"
                   "planners: [greedy, {name: ordering, budget: {seconds: 0.05}}]\n")
    assert main(["sweep", str(p), "--out", str(tmp_path / "s"), "--workers", "1"]) == 0
    out = capsys.readouterr().out
    _reads_whole(out)
    assert "ordering [s=0.05]" in out  # not eaten as rich markup
    assert "fitted growth" in out and "cells^" in out


def test_reproduce_and_planners_fit_80_columns(cols80, capsys):
    assert main(["reproduce"]) == 0
    out = capsys.readouterr().out
    _reads_whole(out)
    for figure in ("250.69", "232.47", "191.52", "374.67"):
        assert figure in out
    assert main(["planners"]) == 0
    out = capsys.readouterr().out
    _reads_whole(out)
    assert all(name in out for name in ("greedy", "vi", "rtdp", "ordering", "mcts", "ortools"))
    assert main(["planners", "mcts"]) == 0
    out = capsys.readouterr().out
    assert_reads_whole(out, 80)  # a list of parameters, each wrapped to the width (no table)
    assert all(len(ln) <= 80 for ln in out.splitlines() if ln.startswith("  "))
    assert "max_depth = None  [int 1..100000 | None]" in out and "20000 iterations" in out


# ----------------------------------------------------------------------------- planners NAME
@pytest.mark.parametrize("name", ["greedy", "vi", "rtdp", "ordering", "mcts", "ortools"])
def test_parameter_listing_names_are_the_dataclass_fields(name):
    cls = tp.resolve_planner(name)
    fields = [f.name for f in dataclasses.fields(cls) if f.init]
    listed = planner_params(cls)
    assert [p.name for p in listed] == fields
    for p, f in zip(listed, (f for f in dataclasses.fields(cls) if f.init)):
        assert p.default == repr(f.default)
        assert p.help  # a docstring line or "(undocumented)", never empty


def test_docstring_parameter_lines_are_parsed():
    doc = """Summary.

    Parameters:
        alpha: first thing,
            continued here.
        t0, t1: two temperatures.
        a / b: a pair.
        not_a_field: ignored later.

    Budget: a paragraph after the section.
    """
    got = docstring_params(doc)
    assert got["alpha"] == "first thing, continued here."
    assert got["t0"] == got["t1"] == "two temperatures."
    assert got["a"] == got["b"] == "a pair."
    assert "Budget" not in got or got["Budget"] != got["alpha"]

    @dataclasses.dataclass
    class P(tp.Planner):
        """X.

        Parameters:
            alpha: the documented one.
        """

        alpha: int = 1
        beta: float = 2.0

    helps = {p.name: p.help for p in planner_params(P)}
    assert helps == {"alpha": "the documented one.", "beta": UNDOCUMENTED}


def test_planner_detail_shows_budget_and_iteration_meaning(capsys, monkeypatch):
    cls = tp.resolve_planner("ordering")
    monkeypatch.setattr(cls, "iteration_means", "one LNS ruin-and-recreate step", raising=False)
    assert main(["planners", "ordering"]) == 0
    out = capsys.readouterr().out
    assert "default budget: 2 s" in out and "one iteration: one LNS ruin-and-recreate step" in out
    assert "exact_max_s" in out and "polish_window" in out
    assert main(["planners", "nosuch"]) == 2
    assert "unknown planner 'nosuch'" in capsys.readouterr().err


def test_planner_detail_shows_a_fleet_default_budget_where_it_differs(capsys):
    assert main(["planners", "mcts"]) == 0
    out = capsys.readouterr().out
    assert "default budget: 20000 iterations" in out
    assert "default budget for fleets: 2000 iterations, 2 s" in out
    assert main(["planners", "ordering"]) == 0
    assert "for fleets" not in capsys.readouterr().out


# ----------------------------------------------------------------------------- --budget
def test_parse_budget():
    assert parse_budget("2s") == BudgetModel(seconds=2.0)
    assert parse_budget("5000it") == BudgetModel(iterations=5000)
    assert parse_budget("0.5s,5000it") == BudgetModel(iterations=5000, seconds=0.5)
    assert parse_budget(" 100it , 1s ") == BudgetModel(iterations=100, seconds=1.0)
    for bad in ("2", "2x", "s", "0s", "0it", "1.5it", "2s,3s", "-1s", ""):
        with pytest.raises(TidyplanError, match="--budget"):
            parse_budget(bad)


def test_override_budgets_rewrites_the_planner_list():
    ladder = (BudgetModel(seconds=0.05), BudgetModel(seconds=5))
    file_specs = [PlannerSpec("greedy"), PlannerSpec("mcts", {"c": 2.0}, budgets=ladder, label_="m"),
                  PlannerSpec("ordering", budget=BudgetModel(seconds=3))]
    b = BudgetModel(seconds=2.0)
    got = override_budgets(file_specs, [], b)
    assert got[0] == PlannerSpec("greedy")  # the reference keeps its (ignored) default
    assert got[1] == PlannerSpec("mcts", {"c": 2.0}, budget=b, budgets=None, label_="m")
    assert got[1].budget_ladder() == (b,) and got[2].budget_ladder() == (b,)
    assert override_budgets(file_specs, ["ordering"], b) == [PlannerSpec("ordering", budget=b)]
    assert override_budgets(None, [], b) == [PlannerSpec("greedy")]


def test_run_budget_flag_reaches_the_records(capsys):
    rc = main(["run", str(GOLDEN / "golden-01.yaml"), "-p", "ordering", "--budget", "0.2s,300it", "--json",
               "--workers", "1"])
    assert rc == 0
    recs = json.loads(capsys.readouterr().out)
    by = {r["planner"]: r for r in recs}
    assert by["ordering"]["budget"] == {"iterations": 300, "seconds": 0.2}
    assert by["ordering"]["budget_label"] == "it=300,s=0.2"
    assert by["greedy"]["budget_label"] == "default"


def test_bad_budget_is_one_line_exit_2(capsys):
    assert main(["run", str(GOLDEN / "golden-01.yaml"), "--budget", "fast"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and "--budget 'fast'" in err and "2s,5000it" in err and len(err.strip().splitlines()) == 1


# ----------------------------------------------------------------------------- notes on stderr
def test_episodes_ignored_for_explicit_files_is_said(capsys):
    assert main(["run", str(GOLDEN / "golden-00.yaml"), "--episodes", "5", "--json"]) == 0
    _, err = capsys.readouterr()
    lines = [ln for ln in err.splitlines() if "ignored" in ln]
    assert lines == ["warning: --episodes 5 ignored: golden-00 has explicit objects (one instance)"]


def test_episodes_on_random_files_is_not_warned(write_yaml, capsys):
    assert main(["run", str(write_yaml(RANDOM)), "--episodes", "1", "--json"]) == 0
    assert "ignored" not in capsys.readouterr().err


def test_resumed_run_says_how_many_runs_it_skipped(tmp_path, capsys):
    argv = ["run", str(GOLDEN / "golden-00.yaml"), "-p", "vi", "--out", str(tmp_path / "o"), "--workers", "1"]
    assert main(argv) == 0
    assert "resumed:" not in capsys.readouterr().err
    assert main(argv) == 0
    assert f"resumed: 2 of 2 runs already in {tmp_path / 'o'}" in capsys.readouterr().err


def test_mp4_without_ffmpeg_fails_before_any_planning(monkeypatch, tmp_path, capsys):
    from tidyplan.planners import base
    from tidyplan.viz import animate as anim

    monkeypatch.setattr(anim, "_ffmpeg_available", lambda: False)
    planned = []
    monkeypatch.setattr(base, "make_planner", lambda *a, **k: planned.append(a))
    rc = main(["animate", str(SMALL), "--planner", "vi", "--out", str(tmp_path / "a.mp4")])
    assert rc == 2 and planned == []
    assert "ffmpeg" in capsys.readouterr().err


# ----------------------------------------------------------------------------- python -m, module:Class
def _env() -> dict:
    env = dict(os.environ, COLUMNS="80", PYTHONPATH=str(ROOT))  # this checkout's code, not the cwd
    env.pop("NUMBA_DISABLE_JIT", None)
    return env


def test_python_dash_m_tidyplan(tmp_path):
    res = subprocess.run([sys.executable, "-m", "tidyplan", "--version"], cwd=tmp_path, env=_env(),
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and res.stdout.strip() == f"tidyplan {tp.__version__}"


def _console_script() -> Path:
    script = Path(sys.executable).parent / "tidyplan"
    if not script.exists():
        pytest.skip("the tidyplan console script is not installed beside this python")
    return script


def test_module_class_planner_imports_from_the_current_directory(tmp_path):
    pkg = tmp_path / "mypkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "planners.py").write_text(textwrap.dedent('''\
        from dataclasses import dataclass

        import tidyplan as tp


        @dataclass
        class Same(tp.Planner):
            """Plans exactly what greedy plans."""

            def plan(self, mdp, budget=None):
                return tp.make_planner("greedy").plan(mdp, budget)
        '''))
    (tmp_path / "s.yaml").write_text((GOLDEN / "golden-00.yaml").read_text())
    res = subprocess.run([str(_console_script()), "run", "s.yaml", "--planner", "mypkg.planners:Same", "--json",
                          "--workers", "1"], cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    recs = {r["planner"]: r for r in json.loads(res.stdout)}
    assert recs["mypkg.planners:Same"]["t_total"] == pytest.approx(recs["greedy"]["t_total"])


# ----------------------------------------------------------------------------- import and version
def test_import_tidyplan_is_lazy_and_complete():
    code = ("import sys, tidyplan as tp; heavy = [m for m in sys.modules if m.split('.')[0] in "
            "('numba', 'matplotlib', 'gymnasium', 'ortools') or m.startswith('tidyplan.planners')]; "
            "print(heavy); missing = [n for n in tp.__all__ if getattr(tp, n, None) is None]; print(missing); "
            "import tidyplan.model.simulate; print(callable(tp.simulate) and tp.simulate.__module__)")
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=_env(), capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    heavy, missing, sim = res.stdout.splitlines()
    assert heavy == "[]" and missing == "[]" and sim == "tidyplan.model.simulate"


def test_version_is_written_once():
    import tomllib

    from tidyplan import _version

    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" not in meta["project"] and "version" in meta["project"]["dynamic"]
    assert meta["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "tidyplan._version.__version__"}
    assert tp.__version__ == _version.__version__
