"""The warm-up (tidyplan/study/warmup.py, issues 24 and 25): it covers every built-in planner in
every mode it acts in, so no timed run compiles or loads a kernel; the compile notice appears
exactly when numba compiles; ``tidyplan warmup`` says what it did and refuses unknown names."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import tidyplan as tp
import tidyplan.study.warmup as warmup
from tidyplan.cli.app import main
from tidyplan.planners.base import _REGISTRY, available_planners

from conftest import GOLDEN

ROOT = Path(__file__).parents[1]
NOTICE = "compiling kernels, first run only"


def _env(cache_dir: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=f"{ROOT}{os.pathsep}{ROOT / 'tests'}", NUMBA_CACHE_DIR=str(cache_dir))
    env.pop("NUMBA_DISABLE_JIT", None)
    return env


# ----------------------------------------------------------------------------- coverage of the task list
def test_every_builtin_planner_has_a_warmup_entry():
    available_planners()
    builtins = {n for n, cls in _REGISTRY.items() if cls.__module__.startswith("tidyplan.")}
    assert "tour" in builtins and set(warmup.builtin_planners()) == builtins
    missing = sorted(builtins - set(warmup.WARMUP_PARAMS))
    assert not missing, f"built-in planners without a WARMUP_PARAMS entry in tidyplan/study/warmup.py: {missing}"
    assert set(warmup.OPTIONAL) <= builtins


def test_warmup_tasks_cover_every_planner_in_every_mode_with_distinct_keys():
    tasks = warmup.warmup_tasks()
    keys = [t.key for t in tasks]
    assert len(keys) == len(set(keys)), "two warm-up runs share a done-key: one of them would be skipped"
    covered = {(planner, mode) for planner, _params, mode, _floor in keys}
    expected = set()
    for name in warmup.builtin_planners():
        if name in warmup.OPTIONAL:
            continue
        observing = callable(getattr(_REGISTRY[name], "observing_controller", None))
        for mode in ("plain", "noise") + (("observe", "observe+noise") if observing else ()):
            expected.add((name, mode))
    assert covered == expected
    for t in tasks:  # each run is in the mode its key says
        sc, mode = t.task.scenario, t.key[2]
        assert (sc.observe is not None) == mode.startswith("observe")
        assert sc.dynamics.deterministic == (mode in ("plain", "observe"))
        assert t.task.planner == t.key[0] and repr(sorted(t.task.params.items())) == t.key[1]
    assert {"pomcp", "tour"} <= {k[0] for k in keys if k[2] == "observe"}


def test_warm_up_runs_every_task_once_observe_ones_included(monkeypatch):
    import tidyplan.study.runner as runner

    ran = []
    monkeypatch.setattr(runner, "execute", lambda task: ran.append(task))
    monkeypatch.setattr(warmup, "_done", set())
    warmup.warm_up(["frontier", "tour", "mypkg:NotBuiltIn"])
    modes = {(t.planner, t.scenario.observe is not None, t.scenario.dynamics.deterministic) for t in ran}
    for name in ("frontier", "tour"):
        assert {(name, False, True), (name, False, False), (name, True, True), (name, True, False)} <= modes
    assert {t.planner for t in ran} == {"frontier", "tour"}  # names that are not built in are not run
    n = len(ran)
    assert n == len(warmup.warmup_tasks(["frontier", "tour"]))
    warmup.warm_up(["tour"])
    assert len(ran) == n  # idempotent within a process


def test_optional_planners_are_warmed_only_when_named():
    names = {t.key[0] for t in warmup.warmup_tasks()}
    assert not names & set(warmup.OPTIONAL)
    assert {t.key[0] for t in warmup.warmup_tasks(["ortools"])} == {"ortools"}


# ----------------------------------------------------------------------------- the compile notice
_NOTICE_SCRIPT = textwrap.dedent("""\
    import sys
    import numpy as np
    from rich.console import Console
    from tidyplan.cli.app import _cold_note
    from tidyplan.study.warmup import kernel_counts

    err = Console(stderr=True, emoji=False)
    _cold_note(err)
    print("---", flush=True)
    from tidyplan.model.rng import rng_next
    rng_next(np.zeros(1, np.uint64))
    print("rng", kernel_counts().compiled, kernel_counts().loaded, flush=True)
    sys.stderr.flush()
    if sys.argv[1] == "second":  # the cache holds rng_next only: a kernel not in it still compiles
        _cold_note(err)
        from tidyplan.model.observe import line_clear
        line_clear(np.zeros(9, np.bool_), 3, 0, 0, 2, 2)
        print("line_clear", kernel_counts().compiled, flush=True)
    """)


def test_compile_notice_exactly_when_numba_compiles(tmp_path):
    """A cold cache directory says it once; the same kernel loaded from the cache does not; a
    kernel the cache does not hold yet does (the old check only asked whether any file existed)."""
    cache = tmp_path / "numba-cache"
    script = tmp_path / "notice.py"
    script.write_text(_NOTICE_SCRIPT)

    def run(arg):
        p = subprocess.run([sys.executable, str(script), arg], env=_env(cache), capture_output=True, text=True,
                           timeout=120)
        assert p.returncode == 0, p.stderr
        return p.stdout, p.stderr

    out, err = run("first")
    assert err.count(NOTICE) == 1 and "rng 1 0" in out
    out, err = run("second")
    assert "rng 0 1" in out and "line_clear 1" in out  # rng_next loaded, line_clear compiled
    assert err.count(NOTICE) == 1  # for line_clear, not for loading rng_next


def test_run_prints_the_notice_when_its_warm_up_compiles(monkeypatch, capsys):
    import numba.core.event as ev

    from tidyplan.model.rng import rng_next

    def compiling_warm_up(names=None):  # what numba broadcasts when it compiles a kernel
        with ev.trigger_event("numba:compile", data={"dispatcher": rng_next}):
            pass
        return 0.0

    argv = ["run", str(GOLDEN / "golden-00.yaml"), "--json", "--workers", "1"]
    monkeypatch.setattr(warmup, "warm_up", compiling_warm_up)
    assert main(argv) == 0
    assert capsys.readouterr().err.count(f"{NOTICE}: about {warmup.COLD_ESTIMATE_S} s of CPU") == 1
    monkeypatch.setattr(warmup, "warm_up", lambda names=None: 0.0)  # loads only: no compile event
    assert main(argv) == 0
    assert NOTICE not in capsys.readouterr().err
    warmup.on_first_compile(None)


# ----------------------------------------------------------------------------- tidyplan warmup
def test_warmup_command_says_compiled_or_loaded_and_where(monkeypatch, capsys):
    import numba

    counts = iter([warmup.KernelCounts(0, 0, ()), warmup.KernelCounts(5, 2, ("/c/model_x", "/c/search_y")),
                   warmup.KernelCounts(5, 2, ()), warmup.KernelCounts(5, 9, ())])
    calls = []
    monkeypatch.setattr(warmup, "kernel_counts", lambda: next(counts))
    monkeypatch.setattr(warmup, "warm_up", lambda names=None: calls.append(names) or 1.25)
    monkeypatch.setattr(numba.config, "CACHE_DIR", "/c")
    assert main(["warmup", "-p", "greedy"]) == 0
    out = " ".join(capsys.readouterr().out.split())  # the console wraps at its width
    assert calls == [["greedy"]]
    assert "compiled 5 kernel(s) and loaded 2 from numba's cache for greedy in 1.2 s" in out
    assert "numba cache: /c" in out
    assert main(["warmup"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert calls[-1] is None and "compiled" not in out
    assert "loaded 7 kernel(s) from numba's cache for every built-in planner in 1.2 s (nothing to compile)" in out


def test_cache_location_names_the_folders_numba_uses(monkeypatch):
    import numba

    monkeypatch.setattr(numba.config, "CACHE_DIR", "")
    pkg = str(Path(tp.__file__).parent)
    beside = [f"{pkg}/model/__pycache__", f"{pkg}/search/__pycache__"]
    assert warmup.cache_location(beside) == f"__pycache__ folders beside the modules under {pkg}"
    user = ["/home/u/.cache/numba/model_ab12", "/home/u/.cache/numba/search_cd34"]
    assert warmup.cache_location(user) == "/home/u/.cache/numba (tidyplan's own folders are not writable)"
    monkeypatch.setattr(numba.config, "CACHE_DIR", "/tmp/nb")
    assert warmup.cache_location(beside) == "/tmp/nb"


def test_warmup_refuses_unknown_planner_names(monkeypatch, capsys):
    calls = []
    monkeypatch.setattr(warmup, "warm_up", lambda names=None: calls.append(names) or 0.0)
    assert main(["warmup", "-p", "greedy", "-p", "nosuchplanner"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("tidyplan: error: --planner nosuchplanner: not a built-in planner")
    assert "expected one of: " in err[0] and "tour" in err[0] and calls == []
    assert main(["warmup", "-p", "frontir"]) == 2
    assert "did you mean 'frontier'?" in capsys.readouterr().err


def test_warmup_for_real_on_greedy(capsys):
    assert main(["warmup", "--planner", "greedy"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "for greedy in" in out and "numba cache: " in out


# ----------------------------------------------------------------------------- nothing compiles in a timed run
@pytest.mark.slow
def test_no_timed_run_compiles_or_loads_after_warm_up(tmp_path):
    """With a fresh cache (compiling everything), then with that cache warm (loading everything):
    after ``warm_up()``, no run of any built-in planner in any mode enters numba's compiler,
    on floors other than the warm-up's (larger ones included)."""
    cache = tmp_path / "numba-cache"
    for phase in ("cold", "warm"):
        p = subprocess.run([sys.executable, "-m", "_warmup_check"], cwd=ROOT, env=_env(cache), capture_output=True,
                           text=True, timeout=3000)
        assert p.returncode == 0, p.stderr[-3000:]
        report = json.loads(p.stdout.strip().splitlines()[-1])
        assert report["runs"] >= 2 * len(warmup.builtin_planners()), report
        assert report["offenders"] == {}, f"{phase} cache: {report['offenders']}"
        if phase == "cold":
            assert report["compiled"] > 100, report  # the cold case did compile, in warm-up
        else:
            assert report["compiled"] == 0 and report["loaded"] > 20, report  # it loaded them, in warm-up
