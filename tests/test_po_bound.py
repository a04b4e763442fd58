"""The sweep bound (tidyplan.model.po_bound) and po_bound in the study summary (docs/observability.md)."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.model.observe import Observe
from tidyplan.model.po_bound import seen_growth, sweep_bound
from tidyplan.planners.po_vi.dp import BeliefDP
from tidyplan.study.po_episode import clairvoyant, map_world
from tidyplan.study.po_exact import prior_layouts
from tidyplan.study.records import Record
from tidyplan.study.runner import po_bound, summarise

HOMES = sorted((Path(__file__).parents[1] / "scenarios" / "small-homes").glob("*.yaml"))
QUICK = ("h2-6x4-wall-r2", "h3-6x6-table-r2", "h6-8x8-rooms-r3")


def optimum(sc) -> float:
    toss = sum(o.primitive == "toss" for o in sc.objects)
    return BeliefDP(map_world(sc), sc.observe, len(sc.objects), toss).root_value()


def check_home(path: Path) -> None:
    sc = tp.load_instances(path)[0]
    opt = optimum(sc)
    b = sweep_bound(sc)
    assert 0 < b.t_total <= opt + 1e-9, (path.name, b, opt)
    lays = prior_layouts(sc)
    mean_clair = float(np.mean([clairvoyant(lay)[0] for lay in lays]))
    assert all(clairvoyant(lay)[1] for lay in lays)  # proven: a valid bound
    assert max(b.t_total, mean_clair) <= opt + 1e-9


@pytest.mark.parametrize("path", [p for p in HOMES if p.stem in QUICK], ids=lambda p: p.stem)
def test_bounds_never_exceed_the_exact_optimum_quick_homes(path):
    check_home(path)


@pytest.mark.slow
@pytest.mark.parametrize("path", [p for p in HOMES if p.stem not in QUICK], ids=lambda p: p.stem)
def test_bounds_never_exceed_the_exact_optimum_every_small_home(path):
    check_home(path)


def test_seen_growth_is_monotone_sound_and_ends_with_everything_seen():
    sc = tp.load_instances(HOMES[0])[0]
    m = map_world(sc)
    L, s, N = seen_growth(m, sc.observe)
    assert L[0] == 0 and np.all(np.diff(L) > 0) and np.all(np.diff(s) >= 0) and s[-1] == N
    # one real path: walking east along the bottom row sees no more than s allows at each length
    from tidyplan.model.belief import reachable_support
    from tidyplan.model.observe import map_sight

    table, _ = map_sight(m.static_free, m.width, m.height, m.start, sc.observe, m.reach)
    cand = reachable_support(m.static_free, m.width, m.height, m.start, m.reach)
    seen = np.zeros(m.n_cells, bool)
    for x in range(m.width - 1):
        seen[table.cells(m.cell(x, 0))] = True
        assert (seen & cand).sum() <= s[np.searchsorted(L, x + 1e-9, side="right") - 1]


def test_the_bound_is_exact_on_a_corridor():
    """On a 12x1 corridor with radius 1 walking east is the best policy, and the bound's travel is
    its exact expectation for one object: the bound is tight where it should be."""
    sc = tp.Scenario(width=12, height=1, start=(0, 0), receptacles=(("bin", (11, 0)),),
                     objects=(tp.ObjectSpec((5, 0), "toss", "bin"),), observe=Observe(radius=1, occlusion=False))
    b = sweep_bound(sc)
    # candidates x = 1..10 (the bin at 11 is not one); walking east, the object at x is seen from x - 1
    spc = map_world(sc).s_per_cell
    exact = np.mean([max(0, x - 1) * spc for x in range(1, 11)]) + 4.0
    assert b.n_candidates == 10 and b.t_total == pytest.approx(exact)


def _rec(planner, t, h="a", sweep=10.0, clair=12.0, opt=True):
    return Record(scenario="s", episode=0, planner=planner, t_total=t, t_travel=t, t_handling=0.0, plan_s=0.0,
                  optimal=False, valid=True, scenario_hash=h, clairvoyant=clair, clairvoyant_optimal=opt,
                  regret=t / clair - 1, sweep_bound=sweep, stats={"po": {"t_totals": [t], "clairvoyant_lb": None}})


def test_summary_reports_po_bound_gap_and_share_closed():
    recs = [_rec("frontier", 30.0), _rec("pomcp", 20.0), _rec("frontier", 40.0, "b"), _rec("pomcp", 30.0, "b")]
    assert po_bound(recs) == (12.0, "clairvoyant")
    rows = {r["planner"]: r for r in summarise(recs)}
    assert rows["pomcp"]["po_bound"] == 12.0 and rows["pomcp"]["bound_gap"] == pytest.approx(25 / 12 - 1)
    assert rows["pomcp"]["gap_closed"] == pytest.approx((35 - 25) / (35 - 12))
    assert rows["frontier"]["gap_closed"] == 0.0
    # a clairvoyant figure that is not proven (and no certified bound) leaves the sweep bound alone
    recs = [replace(r, clairvoyant_optimal=False) for r in recs]
    assert po_bound(recs) == (10.0, "sweep")


def test_wide_summary_table_shows_the_bound_columns_and_names_the_bound():
    """Every observe: record carries its sweep bound; a wide run table shows vs po_bound and gap
    closed per planner, and its note names each scenario's po_bound and how it was obtained."""
    from rich.console import Console

    from tidyplan.cli.app import _summary_tables
    from tidyplan.planners.base import Budget
    from tidyplan.study.runner import RunTask, execute

    base = tp.Scenario(width=5, height=5, start=(0, 0), receptacles=(("bin", (4, 4)),),
                       objects=(tp.ObjectSpec((3, 1), "toss", "bin"),), observe=Observe(radius=1))
    scs = [replace(base, objects=(tp.ObjectSpec(xy, "toss", "bin"),), episode=i)
           for i, xy in enumerate([(3, 1), (1, 4), (4, 2)])]
    it = Budget(iterations=50).as_dict()
    recs = [execute(RunTask(sc, n, n, {}, it, "it=50")) for sc in scs for n in ("frontier", "tour")]
    assert all(r.sweep_bound == pytest.approx(sweep_bound(scs[0]).t_total) for r in recs)
    console = Console(width=250, record=True, file=open("/dev/null", "w"))
    tables, note = _summary_tables(console, recs)
    for t in tables:
        console.print(t)
    text = console.export_text()
    rows = {r["planner"]: r for r in summarise(recs)}
    bound, how = po_bound(recs)
    assert "vs po_bound" in text and "gap closed" in text
    assert f"{100 * rows['tour']['bound_gap']:+.1f}%" in text
    assert f"po_bound: {scs[0].name} {bound:.1f} s ({how})" in note
