"""The yardstick's statistics under observe: paired (CRN) differences to frontier over the same
true layouts and outcome streams, and the regret's Monte Carlo CI (tidyplan/study/runner.py)."""

from dataclasses import replace

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.model.dynamics import Dynamics
from tidyplan.model.observe import Observe
from tidyplan.planners.base import Budget
from tidyplan.study.runner import RunTask, _ci95, execute, summarise

IT = Budget(iterations=200)


def layouts(k: int, **kw) -> list[tp.Scenario]:
    """``k`` true layouts of a walled 14x10 room (objects drawn with seed i)."""
    out = []
    for i in range(k):
        rng = np.random.default_rng(i)
        free = [(x, y) for x in range(14) for y in range(10) if x != 6 or y >= 7]
        free = [c for c in free if c not in ((1, 1), (0, 9), (13, 0))]
        pick = rng.choice(len(free), size=4, replace=False)
        objs = tuple(tp.ObjectSpec(free[j], "toss" if n % 2 else "place", "bin" if n < 2 else "box")
                     for n, j in enumerate(pick))
        out.append(tp.Scenario(width=14, height=10, start=(1, 1), receptacles=(("bin", (0, 9)), ("box", (13, 0))),
                               objects=objs, obstacles=tuple((6, y) for y in range(7)), observe=Observe(radius=2),
                               episode=i, **kw))
    return out


def run(scs, names=("frontier", "frontier_ordering", "coverage")):
    return [execute(RunTask(sc, n, n, {}, IT.as_dict(), "it=200")) for sc in scs for n in names]


def test_paired_difference_and_regret_ci_over_layouts():
    recs = run(layouts(5))
    rows = {r["planner"]: r for r in summarise(recs)}
    by = {n: [r for r in recs if r.planner == n] for n in ("frontier", "coverage")}
    diffs = np.array([c.t_total - f.t_total for c, f in zip(by["coverage"], by["frontier"])])
    assert rows["coverage"]["crn_diff"] == pytest.approx(diffs.mean())
    assert rows["coverage"]["crn_ci95"] == pytest.approx(_ci95(diffs))
    assert rows["frontier"]["crn_diff"] == 0.0 and rows["frontier"]["crn_ci95"] == 0.0
    reg = np.array([r.regret for r in by["coverage"]])
    assert rows["coverage"]["regret"] == pytest.approx(reg.mean())
    assert rows["coverage"]["regret_ci95"] == pytest.approx(_ci95(reg)) and rows["coverage"]["regret_ci95"] > 0


def test_noise_pairs_episode_by_episode():
    scs = [replace(sc, dynamics=Dynamics(slip=0.1), mc_episodes=3, mc_seed=11) for sc in layouts(2)]
    recs = run(scs, ("frontier", "frontier_ordering"))
    rows = {r["planner"]: r for r in summarise(recs)}
    f = [x for r in recs if r.planner == "frontier" for x in r.stats["mc"]["t_totals"]]
    o = [x for r in recs if r.planner == "frontier_ordering" for x in r.stats["mc"]["t_totals"]]
    d = np.array(o) - np.array(f)
    assert len(d) == 6 and rows["frontier_ordering"]["crn_diff"] == pytest.approx(d.mean())
    assert rows["frontier_ordering"]["crn_ci95"] == pytest.approx(_ci95(d))
    c = {r.scenario_hash: r.clairvoyant for r in recs}
    reg = [t / c[r.scenario_hash] - 1 for r in recs if r.planner == "frontier" for t in r.stats["mc"]["t_totals"]]
    assert rows["frontier"]["regret_ci95"] == pytest.approx(_ci95(np.array(reg)))


def test_summary_table_shows_regret_ci_and_fits_80_columns():
    from rich.console import Console

    from tidyplan.cli.app import _summary_tables

    recs = run(layouts(3))
    console = Console(width=80, record=True, file=open("/dev/null", "w"))
    tables, note = _summary_tables(console, recs)
    for t in tables:
        console.print(t)
    text = console.export_text()
    assert all(len(line) <= 80 for line in text.splitlines())
    assert "regret" in text and "CRN Δ" in text and "±" in text.split("regret")[-1]
    rows = {r["planner"]: r for r in summarise(recs)}
    cov = rows["coverage"]
    assert f"{100 * cov['regret']:.1f}±{100 * cov['regret_ci95']:.1f}%" in text
    assert "frontier" in note
