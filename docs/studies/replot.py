"""Redraw the study figures in docs/studies/ from the records committed beside them (seconds, no
planning): ``python docs/studies/replot.py``. The records come from the commands in
docs/studies.md; the figures are what those commands draw from them."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from tidyplan.study.runner import Record
from tidyplan.study.sweep import fit_growth, sweep_rows
from tidyplan.viz import plot_budget_curves, plot_improvement, plot_scaling

HERE = Path(__file__).parent


def _num(v: str):
    return None if v in ("", "None") else float(v)


def _rows(path: Path) -> list[dict]:
    """The enriched rows of a records.csv, typed as the CLI hands them to the plots."""
    out = []
    with path.open() as f:
        for r in csv.DictReader(f):
            d = dict(r)
            d["episode"] = int(r["episode"])
            for k in ("t_total", "t_travel", "t_handling", "plan_s", "improvement_pct", "gap_pct", "lb_gap_pct"):
                d[k] = _num(r[k])
            d["optimal"] = r["optimal"] == "True"
            d["refused"] = r["refused"] or None
            out.append(d)
    return out


def _records(rows: list[dict]) -> list[Record]:
    keep = {"scenario", "episode", "planner", "t_total", "t_travel", "t_handling", "plan_s", "optimal",
            "budget_label", "refused", "scenario_hash"}
    return [Record(**{k: v for k, v in d.items() if k in keep}, valid=not d["refused"],
                   n_objects=int(d["n_objects"]), grid=tuple(int(v) for v in d["grid"].split("x")),
                   stats=json.loads(d["stats"] or "{}")) for d in rows]


def main() -> None:
    budgets = _rows(HERE / "budgets-records.csv")
    plot_budget_curves(budgets, HERE / "budget_curves", metric="t_total")
    plot_budget_curves(budgets, HERE / "budget_gap", metric="gap")
    plot_improvement(budgets, HERE / "improvement")
    rows = sweep_rows(_records(_rows(HERE / "sweep-records.csv")))
    fits = fit_growth(rows, "plan_s")
    for x in ("size", "objects"):
        plot_scaling(rows, HERE / f"scaling_{x}", x=x, fits={p: f[x] for p, f in fits.items() if x in f})
    for svg in HERE.glob("*.svg"):  # the docs show the PNGs
        svg.unlink()


if __name__ == "__main__":
    main()
