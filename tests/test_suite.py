"""The suite runner: budget ladders, --out records, resuming a killed study, executors agree."""

import json

import pytest

import tidyplan as tp
from tidyplan.cli.app import main
from tidyplan.study.executors import LocalExecutor
from tidyplan.study.runner import enrich, summarise
from tidyplan.study.store import ResultStore
from tidyplan.study.suite import prepare_study, run_study
from tidyplan.study.sweep import fit_growth, load_sweep, sweep_rows

from conftest import GOLDEN

LADDER = """\
name: ladder
grid: {size: 9}
receptacles: [drawer, bin]
random: {objects: 3, toss: 1, seed: 5, episodes: 2}
planners: [greedy, {name: greedy, label: greedy2, budgets: [{iterations: 1}, {iterations: 10}, {seconds: 1}]}]
"""


def comparable(records):
    keep = ("scenario", "episode", "planner", "budget_label", "t_total", "t_travel", "t_handling", "optimal", "valid",
            "scenario_hash", "n_actions", "refused")
    return sorted(tuple(r.as_dict()[k] for k in keep) for r in records)


def test_budget_ladder_expands_one_run_per_budget(write_yaml):
    study = prepare_study(write_yaml(LADDER))
    labels = [(t.label, t.budget_label) for t in study.tasks[:4]]
    assert labels == [("greedy", "default"), ("greedy2", "it=1"), ("greedy2", "it=10"), ("greedy2", "s=1")]
    assert len(study.tasks) == 2 * 4
    recs = run_study(study, LocalExecutor(1))
    rows = summarise(recs)
    assert {(r["planner"], r["budget_label"]) for r in rows} == {("greedy", "default"), ("greedy2", "it=1"),
                                                               ("greedy2", "it=10"), ("greedy2", "s=1")}
    d = enrich(recs)
    assert all(x["improvement_pct"] == pytest.approx(0.0) and x["gap_pct"] == pytest.approx(0.0) for x in d)


def test_run_out_writes_records_csv_and_plots(write_yaml, tmp_path, capsys):
    p = write_yaml(LADDER)
    out = tmp_path / "res"
    assert main(["run", str(p), "--out", str(out), "--workers", "1"]) == 0
    lines = (out / "records.jsonl").read_text().splitlines()
    assert len(lines) == 8
    rec = json.loads(lines[0])
    assert rec["tidyplan_version"] == tp.__version__ and len(rec["scenario_hash"]) == 16 and rec["seed"] == 5
    csv_lines = (out / "records.csv").read_text().splitlines()
    assert len(csv_lines) == 9 and "improvement_pct" in csv_lines[0] and "gap_pct" in csv_lines[0]
    for stem in ("budget_curves", "improvement"):
        assert (out / f"{stem}.png").stat().st_size > 0 and (out / f"{stem}.svg").stat().st_size > 0
    # re-running with the same --out runs nothing new
    assert main(["run", str(p), "--out", str(out), "--workers", "1"]) == 0
    assert len((out / "records.jsonl").read_text().splitlines()) == 8


class Dies(Exception):
    pass


class DyingExecutor:
    """Yields k records, then dies as a killed process would (mid-study)."""

    def __init__(self, k):
        self.k = k

    def run(self, tasks):
        for i, t in enumerate(LocalExecutor(1).run(tasks)):
            if i == self.k:
                raise Dies()
            yield t


def test_killed_and_restarted_study_has_one_record_per_run(write_yaml, tmp_path):
    p = write_yaml(LADDER)
    store = ResultStore(tmp_path / "out")
    study = prepare_study(p)
    with pytest.raises(Dies):
        run_study(study, DyingExecutor(3), out=store)
    assert len(store.load()) == 3
    # a torn last line (killed mid-write) is dropped, not fatal
    with store.jsonl.open("a") as f:
        f.write('{"scenario": "lad')
    seen = []
    recs = run_study(study, LocalExecutor(1), out=store, on_record=lambda r, cached: seen.append(cached))
    assert seen.count(True) == 3 and seen.count(False) == 5
    keys = [json.loads(line)["scenario_hash"] + json.loads(line)["planner"] + json.loads(line)["budget_label"]
            for line in store.jsonl.read_text().splitlines()]
    assert len(keys) == len(set(keys)) == len(study.tasks) == len(recs)
    fresh = run_study(study, LocalExecutor(1))
    assert comparable(fresh) == comparable(recs)


def test_process_pool_records_equal_in_process(write_yaml):
    study = prepare_study(write_yaml(LADDER))
    assert comparable(run_study(study, LocalExecutor(2))) == comparable(run_study(study, LocalExecutor(1)))


def test_dask_local_cluster_records_equal_local(write_yaml):
    distributed = pytest.importorskip("distributed")
    from tidyplan.study.executors import DaskExecutor

    study = prepare_study(write_yaml(LADDER))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            dask_recs = run_study(study, DaskExecutor(client))
    assert comparable(dask_recs) == comparable(run_study(study, LocalExecutor(1)))


def test_sweep_records_fits_and_refusals(write_yaml, tmp_path, capsys):
    p = write_yaml("name: sw\ngrid: {size: 5}\nreceptacles: [drawer, bin]\n"
                   "sweep: {size: [8, 12], objects: [2, 4], seeds: 2}\nplanners: [greedy]\n")
    sfs = load_sweep(p)
    assert [s.name for s in sfs] == ["sw-8x8-2", "sw-8x8-4", "sw-12x12-2", "sw-12x12-4"]
    out = tmp_path / "s"
    assert main(["sweep", str(p), "--out", str(out), "--workers", "1"]) == 0
    text = capsys.readouterr().out
    assert "fitted growth" in text and "cells^" in text
    assert len((out / "records.jsonl").read_text().splitlines()) == 8
    assert (out / "scaling_size.png").exists() and (out / "scaling_objects.svg").exists()
    rows = sweep_rows(ResultStore(out).load())
    assert len(rows) == 4 and all(r["runs"] == 2 for r in rows)
    fits = fit_growth(rows, "t_total")
    assert fits["greedy"]["objects"] > 0  # more objects take longer to clean


def test_sweep_requires_sweep_section(capsys):
    assert main(["sweep", str(GOLDEN / "golden-00.yaml"), "--out", "/tmp/never"]) == 2
    assert "sweep" in capsys.readouterr().err
