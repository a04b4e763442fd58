"""The scale benchmark's row and table functions (benchmarks/bench_scale.py, issue 20): a tiny floor
through the same row function the benchmark's child processes run, and its summary columns."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_scale", ROOT / "benchmarks" / "bench_scale.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_a_tiny_floor_through_the_row_function(bench):
    rows = [bench.measure("24/6", label, seed=seed, warm=False) for label in ("greedy", "ordering@2") for seed in (1, 2)]
    for r in rows:
        assert r["t_total"] > 0 and r["plan_s"] >= 0 and r["cpu_s"] >= 0 and r["peak_mb"] > 0
    assert rows[2]["budget_s"] == 2.0 and rows[0]["budget_s"] is None and rows[0]["model"] == "-"
    summary = bench.summarize(rows)
    assert [(s["floor"], s["planner"], s["seeds"]) for s in summary] == [("24/6", "greedy", 2), ("24/6", "ordering@2", 2)]
    greedy, ordering = summary
    want = sum(o["t_total"] / g["t_total"] - 1 for g, o in zip(rows[:2], rows[2:])) / 2
    assert ordering["vs_greedy"] == pytest.approx(want) and ordering["vs_greedy"] <= 1e-9
    assert greedy["vs_greedy"] is None and greedy["over_s"] is None
    assert ordering["over_s"] == pytest.approx(max(r["plan_s"] for r in rows[2:]) - 2.0)
    assert ordering["gap"] is not None and 0 <= ordering["gap"] <= 1


def _row(planner, seed, t_total, plan_s, budget_s, **kw):
    row = dict(floor="500/500", planner=planner, seed=seed, t_total=t_total, plan_s=plan_s, cpu_s=plan_s,
               budget_s=budget_s, gap=None, model="ports", peak_mb=300.0, draw_s=1.0, world_s=0.1, feas_s=0.5,
               replay_s=0.1, load=2.0)
    row.update(kw)
    return row


def test_the_summary_keeps_the_worst_overrun_and_flags_a_breach(bench):
    rows = [_row("greedy", 1, 100.0, 0.5, None), _row("greedy", 2, 200.0, 0.5, None),
            _row("lkh@10", 1, 99.0, 10.2, 10.0), _row("lkh@10", 2, 190.0, 10.8, 10.0, gap=0.02),
            dict(floor="500/500", planner="ortools@10", seed=1, note="killed after 1800 s")]
    greedy, lkh, ortools = bench.summarize(rows)
    assert lkh["over_s"] == pytest.approx(0.8) and lkh["breach"]  # 10.8 s > 10 s + 5%
    assert lkh["vs_greedy"] == pytest.approx((-0.01 - 0.05) / 2) and lkh["gap"] == pytest.approx(0.02)
    assert ortools["t_total"] is None and ortools["notes"] == ["killed after 1800 s"]
    text = bench.tables([greedy, lkh, ortools])
    assert max(len(line) for line in text.splitlines()) <= 80
    assert "+0.80!" in text and "-3.00%" in text and "killed after 1800 s" in text and "ports" in text
