"""Budgets on a shared machine: the CLI's warning for a run that returned past its seconds budget
and grace (``stats.budget.within`` false), with the planner's ``budget overrun`` cut where it gave
one; LKH-3's CPU-second limit scaled by the CPU share the process gets."""

from __future__ import annotations

import io

from rich.console import Console

from tidyplan.cli.app import _print_overruns
from tidyplan.study.records import Record


def _record(within, cut, used_s=5.47):
    return Record(scenario="scale-1000-1000", episode=0, planner="ordering", t_total=1.0, t_travel=0.5,
                  t_handling=0.5, plan_s=used_s, optimal=False, valid=True, budget_label="2s",
                  stats={"budget": {"requested_s": 2.0, "used_s": used_s, "within": within, "cut": cut}})


def test_an_overrun_is_one_warning_line_with_the_planners_reason():
    out = io.StringIO()
    err = Console(file=out, width=400, highlight=False, emoji=False)
    why = "budget overrun: the first valid plan (quick legs (first plan)) took 5.40 s, more than the 2 s budget allows"
    _print_overruns(err, [_record(False, ["static port model", why]), _record(True, [], used_s=2.0),
                          _record(False, [], used_s=2.3)])
    lines = out.getvalue().splitlines()
    assert lines == [f"warning: ordering [2s] on scale-1000-1000 episode 0 used 5.47 s of a 2 s budget: {why}",
                     "warning: ordering [2s] on scale-1000-1000 episode 0 used 2.30 s of a 2 s budget "
                     "(past the grace of max(0.05 s, 5%))"]


def test_lkh_time_limit_counts_the_cpu_share_a_shared_machine_gives():
    """LKH-3's TIME_LIMIT counts CPU seconds: a process that got almost no CPU per wall second (here:
    asleep) must not hand LKH the wall seconds left as CPU seconds (on a loaded 2-core machine a
    CPU second took several wall seconds, and lkh@10 returned after 10.6-15 s). An injected clock
    has no CPU seconds to compare with: its share is 1."""
    import time

    from tidyplan import Budget
    from tidyplan.planners.peers.lkh_planner import lkh_time_limit

    meter = Budget(seconds=10.0).start()
    time.sleep(0.2)  # wall seconds without CPU seconds
    assert meter.cpu_share() < 0.5
    limit = float(lkh_time_limit(meter, 0.0).split("=")[1])
    assert limit < 0.5 * 0.9 * meter.remaining()
    fake = Budget(seconds=10.0, clock=lambda: 0.0).start()
    assert fake.cpu_share() == 1.0
    assert float(lkh_time_limit(fake, 1.0).split("=")[1]) == 0.9 * 9.0


def test_lkh_time_limit_is_split_among_the_runs_of_a_call():
    """LKH-3's TIME_LIMIT holds for each run: a call of 4 runs at main's limit (the whole share
    each) took 18.4 s of a 10 s budget on 500x500/500 (timing run cheap, the sized call not)."""
    from tidyplan import Budget
    from tidyplan.planners.peers.lkh_planner import lkh_time_limit

    fake = Budget(seconds=10.0, clock=lambda: 0.0).start()
    assert float(lkh_time_limit(fake, 1.0, runs=4).split("=")[1]) == 0.9 * 9.0 / 4
