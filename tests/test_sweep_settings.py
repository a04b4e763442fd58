"""Sweeps as an explicit list of settings (issue 20, item 6): ``sweep: {settings: [{size, objects,
cell_m}, ...]}`` beside the size x objects cross product, its errors (file, field, fix), the sweep
table's new columns (CPU seconds, peak memory, against greedy, certified gap), the growth fits
on cells and objects, and the shipped ``scenarios/scale.yaml``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import tidyplan as tp
from tidyplan.cli.app import main
from tidyplan.study.store import ResultStore
from tidyplan.study.sweep import fit_growth, load_sweep, sweep_rows

ROOT = Path(__file__).resolve().parents[1]

HEAD = "name: sw\ngrid: {size: 5}\nreceptacles: [drawer, bin]\n"
SETTINGS = HEAD + ("sweep: {settings: [{size: 12, objects: 3}, {size: 20, objects: 4, cell_m: 0.05}, "
                   "{size: 16, objects: 5}], seeds: 2}\nplanners: [greedy]\n")


def test_settings_expand_in_the_file_order_each_with_its_cell_size(write_yaml):
    sfs = load_sweep(write_yaml(SETTINGS))
    assert [s.name for s in sfs] == ["sw-12x12-3", "sw-20x20-4-0.05m", "sw-16x16-5"]
    assert [(s.size, s.random.objects, s.grid.cell_m, s.random.episodes) for s in sfs] == [
        ((12, 12), 3, 1.0, 2), ((20, 20), 4, 0.05, 2), ((16, 16), 5, 1.0, 2)]
    insts = tp.load_instances(write_yaml(SETTINGS))
    assert [(sc.width, sc.n_objects, sc.cell_m) for sc in insts] == [
        (12, 3, 1.0), (12, 3, 1.0), (20, 4, 0.05), (20, 4, 0.05), (16, 5, 1.0), (16, 5, 1.0)]


def test_the_cross_product_is_unchanged(write_yaml):
    sfs = load_sweep(write_yaml(HEAD + "sweep: {size: [8, 12], objects: [2, 4], seeds: 1}\n"))
    assert [s.name for s in sfs] == ["sw-8x8-2", "sw-8x8-4", "sw-12x12-2", "sw-12x12-4"]


@pytest.mark.parametrize("sweep,field,words", [
    ("{settings: [{size: 12, objects: 3}], size: [8]}", "sweep.size", "not both"),
    ("{size: [12]}", "sweep.objects", "required field is missing"),
    ("{objects: [3]}", "sweep.size", "settings:"),
    ("{settings: [{size: 12, objects: 3, cel_m: 0.05}]}", "sweep.settings[0].cel_m", "did you mean 'cell_m'"),
    ("{settings: [{size: 12}]}", "sweep.settings[0].objects", "required field is missing"),
    ("{settings: [{size: 12, objects: 3}, {size: 12, objects: 300}]}", "sweep.settings[1].objects",
     "use at most"),
    ("{settings: [{size: 12, objects: 3}, {size: 12, objects: 3}]}", "sweep.settings[1]", "same setting as settings[0]"),
    ("{settings: [{size: 12, objects: 3, cell_m: -1}]}", "sweep.settings[0].cell_m", "greater than 0"),
    ("{settings: [{size: 100000, objects: 3}]}", "sweep.settings[0].size", "use a smaller sweep.settings[0].size"),
    ("{settings: []}", "sweep.settings", "at least 1"),
])
def test_bad_settings_name_the_field_and_the_fix(write_yaml, capsys, sweep, field, words):
    p = write_yaml(HEAD + f"sweep: {sweep}\n")
    with pytest.raises(tp.ScenarioError) as ei:
        tp.load_instances(p)
    assert ei.value.file == str(p) and ei.value.field == field and words in ei.value.detail
    assert main(["validate", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{p}: {field}: " in err and "Traceback" not in err


def test_an_infeasible_setting_is_named_with_its_cell_size(write_yaml):
    walls = "obstacles: [{rect: [2, 0, 2, 8]}, {rect: [5, 0, 5, 8]}, {rect: [0, 4, 8, 4]}]\n"  # boxed-in rooms
    p = write_yaml("grid: {size: 9}\nreceptacles: [drawer]\n" + walls
                   + "sweep: {settings: [{size: 12, objects: 2}, {size: 9, objects: 10, cell_m: 0.5}], seeds: 1}\n")
    with pytest.raises(tp.ScenarioError) as ei:
        tp.load_instances(p)
    assert ei.value.field == "sweep.settings[1]"
    assert ei.value.detail.startswith("size 9, 10 objects at 0.5 m: no feasible instance")


def test_sweep_cli_writes_records_plots_and_the_new_columns(write_yaml, tmp_path, capsys):
    p = write_yaml(SETTINGS.replace("planners: [greedy]", "planners: [greedy, {name: ordering, budget: {iterations: 20}}]")
                   .replace("seeds: 2", "seeds: 1"))
    out = tmp_path / "s"
    assert main(["sweep", str(p), "--out", str(out), "--workers", "1"]) == 0
    text = capsys.readouterr().out
    assert "vs greedy" in text and "gap" in text and "cells^" in text and "cell m" in text
    for name in ("records.jsonl", "records.csv", "scaling_size.png", "scaling_objects.png"):
        assert (out / name).exists(), name
    recs = ResultStore(out).load()
    assert len(recs) == 6 and all(isinstance(r.stats["cpu_s"], float) for r in recs)
    rows = sweep_rows(recs, {s.name: s.grid.cell_m for s in load_sweep(p)})
    assert [(r["planner"], r["size"], r["cell_m"]) for r in rows][:3] == [
        ("greedy", 12, 1.0), ("greedy", 16, 1.0), ("greedy", 20, 0.05)]
    greedy = {r.scenario_hash: r.t_total for r in recs if r.planner == "greedy"}
    for row in rows:
        mine = [r for r in recs if r.planner == row["planner"].split(" [")[0] and r.grid[0] == row["size"]]
        assert row["runs"] == len(mine) == 1 and row["cells"] == row["size"] ** 2
        if row["planner"] == "greedy":
            assert row["vs_greedy"] is None
        else:
            want = mine[0].t_total / greedy[mine[0].scenario_hash] - 1
            assert row["vs_greedy"] == pytest.approx(want)
            assert row["vs_greedy"] <= 1e-9  # ordering starts from greedy's plan: never worse
            assert row["gap"] == pytest.approx(mine[0].certified_gap)


def test_run_records_carry_cpu_seconds_and_a_per_run_peak(tmp_path):
    """The peak is the run's own (reset before it), not the worker's lifetime peak."""
    from tidyplan.study.resources import RunResources

    with RunResources() as big:
        block = bytearray(200 * 2**20)  # 200 MB touched
        block[:: 4096] = b"x" * len(block[:: 4096])
    del block
    with RunResources() as small:
        pass
    if big.peak_mb is None:
        pytest.skip("this kernel cannot reset the peak resident size")
    assert big.peak_mb - small.peak_mb > 150
    assert big.cpu_s >= 0 and small.cpu_s >= 0


def _row(planner, cells, objects, plan_s):
    return {"planner": planner, "size": int(cells ** 0.5), "cells": cells, "objects": objects, "plan_s": plan_s}


def test_growth_is_fitted_per_planner_on_cells_and_objects():
    rows = [_row("a", c, n, 1e-6 * c ** 0.5 * n) for c, n in ((1e4, 40), (4e4, 150), (1e6, 40), (1e6, 1000))]
    rows += [_row("b", c, n, 1e-3 * n ** 2) for c, n in ((1e4, 40), (4e4, 150), (1e6, 40), (1e6, 1000))]
    fits = fit_growth(rows, "plan_s", ("cells", "objects"))
    assert fits["a"] == pytest.approx({"cells": 0.5, "objects": 1.0})
    assert fits["b"] == pytest.approx({"cells": 0.0, "objects": 2.0}, abs=1e-9)
    # settings along a line (objects = cells / 250): no separate exponents to report
    line = [_row("c", c, int(c / 250), 1e-6 * c) for c in (1e4, 4e4, 1e6)]
    assert fit_growth(line, "plan_s", ("cells", "objects")) == {}


def test_the_shipped_scale_study_spans_the_issue_floors():
    sfs = load_sweep(ROOT / "scenarios" / "scale.yaml")
    pts = [(s.size[0], s.random.objects, s.grid.cell_m) for s in sfs]
    assert pts[0] == (100, 40, 1.0) and (1000, 1000, 0.05) in pts and (400, 1000, 1.0) in pts
    assert all(s.random.episodes == 1 for s in sfs)
    assert [p.label for p in sfs[0].planners] == ["greedy", "ordering", "lkh", "ortools"]
    assert [b.seconds for b in sfs[0].planners[1].budget_ladder()] == [2, 10]


def test_a_tiny_scale_study_runs_end_to_end(tmp_path, capsys):
    """scale.yaml's planners on two tiny settings, at a 0.05 s budget."""
    pytest.importorskip("elkai")
    pytest.importorskip("ortools")
    data = (ROOT / "scenarios" / "scale.yaml").read_text()
    head, _, rest = data.partition("  settings:\n")
    _, _, tail = rest.partition("  toss_fraction:")
    tiny = tmp_path / "tiny.yaml"
    tiny.write_text(head + "  settings:\n    - {size: 10, objects: 3}\n    - {size: 14, objects: 4, cell_m: 0.05}\n"
                    "  toss_fraction:" + tail)
    assert main(["sweep", str(tiny), "--out", str(tmp_path / "o"), "--workers", "1", "--budget", "0.05s"]) == 0
    recs = [json.loads(x) for x in (tmp_path / "o" / "records.jsonl").read_text().splitlines()]
    assert len(recs) == 8 and all(r["valid"] for r in recs)  # --budget replaces the ordering ladder
    assert {r["planner"] for r in recs} == {"greedy", "ordering", "lkh", "ortools"}
    assert "ortools [s=0.05]" in capsys.readouterr().out
