"""Every parameter of every built-in planner has a declared range, checked in one place for the
scenario file and for the API (issue 25)."""

import dataclasses
import math

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.cli.app import main
from tidyplan.errors import PlannerParameterError
from tidyplan.planners.params import INT64_MAX, SEED_MAX, param_of

BASE = "grid: {size: 6}\nreceptacles: {box: [5, 5]}\nobjects: [{at: [1, 3], primitive: toss, receptacle: box}]\n"

BUILTIN = tp.available_planners()


def fields(name):
    return [f for f in dataclasses.fields(tp.resolve_planner(name)) if f.init]


@pytest.mark.parametrize("name", BUILTIN)
def test_every_field_declares_a_bounding_range(name):
    for f in fields(name):
        p = param_of(f)
        assert p is not None, f"{name}.{f.name} declares no range"
        assert p.accepts(f.default), f"{name}.{f.name}: its default {f.default!r} is outside {p.describe()}"
        if p.kind == "int":
            assert -INT64_MAX - 1 <= p.lo <= p.hi <= INT64_MAX
            assert not p.accepts(True) and not p.accepts(1.5) and not p.accepts(p.hi + 1)
        elif p.kind == "float":
            assert not p.accepts(math.nan) and not p.accepts(True) and not p.accepts("1")
            assert p.inf or not p.accepts(math.inf)
        elif p.kind == "choice":
            assert p.choices and all(isinstance(c, str) for c in p.choices) and not p.accepts(object())
        elif p.kind == "bool":
            assert not p.accepts(1) and not p.accepts("true")
        else:
            assert p.kind == "custom" and p.check is not None and p.text
            assert not p.accepts(math.nan) and not p.accepts([1, 2])
        if f.name == "seed":
            assert (p.lo, p.hi) == (0, SEED_MAX)


@pytest.mark.parametrize("name, kw, where", [
    ("mcts", {"c": math.nan}, "mcts.c: expected a finite number >= 0, got nan"),
    ("mcts", {"max_depth": 0}, "mcts.max_depth: expected an integer in 1..100000 or None, got 0"),
    ("ordering", {"exact_max_s": -1}, "ordering.exact_max_s: expected a finite number >= 0, got -1"),
    ("ordering", {"t1": 0.0}, "ordering.t1: expected a finite number > 0, got 0.0"),
    ("pomcp", {"seed": -2}, "pomcp.seed: expected an integer in 0..2**63 - 1, got -2"),
    ("pomcp", {"paired": 10**9}, "pomcp.paired: expected an integer in 0..100000, got 1000000000"),
    ("rtdp", {"heuristic": "nope"}, "rtdp.heuristic: expected one of 'zero', 'max_leg', 'relaxed'"),
    ("vi", {"gamma": 1.5}, "vi.gamma: expected a finite number in (0, 1], got 1.5"),
    ("lkh", {"max_runs": True}, "lkh.max_runs: expected an integer in 1..2**63 - 1, got True"),
])
def test_out_of_range_through_the_api(name, kw, where):
    with pytest.raises(PlannerParameterError) as ei:
        tp.make_planner(name, **kw)
    assert str(ei.value).startswith(where)
    assert isinstance(ei.value, ValueError) and isinstance(ei.value, tp.UnknownPlannerError)
    with pytest.raises(ValueError, match=rf"^{name}\."):
        tp.resolve_planner(name)(**kw)  # direct construction is checked the same way


def test_direct_construction_is_checked():
    with pytest.raises(ValueError, match=r"^mcts\.c: expected a finite number >= 0, got nan"):
        tp.MCTSPlanner(c=math.nan)
    with pytest.raises(ValueError, match=r"^mcts\.width: expected an integer in 1\.\.10000, got 2\.0"):
        tp.MCTSPlanner(width=2.0)
    assert tp.MCTSPlanner(c=np.float64(0.5), seed=np.int64(3)).c == 0.5  # numpy scalars are numbers


@pytest.mark.parametrize("name", [n for n in BUILTIN if any(f.name == "seed" for f in fields(n))])
def test_seeds_are_int64_everywhere(name):
    assert tp.make_planner(name, seed=2**63 - 1).seed == 2**63 - 1
    for bad in (-1, 2**63, 1.2e15):
        with pytest.raises(PlannerParameterError, match=rf"^{name}\.seed: expected an integer in 0\.\.2\*\*63 - 1"):
            tp.make_planner(name, seed=bad)


def test_pomcp_takes_the_largest_seed():
    """Its particle stream used to overflow (OverflowError) on seeds past about 2.3e15."""
    from tidyplan.study.po_episode import map_world

    from tidyplan.model.observe import Observe

    sc = tp.Scenario(width=6, height=5, start=(0, 0), receptacles=(("bin", (5, 4)),),
                     objects=(tp.ObjectSpec((3, 2), "toss", "bin"),), observe=Observe(radius=2))
    ctl = tp.make_planner("pomcp", seed=2**63 - 1).observing_controller(map_world(sc), sc.observe,
                                                                      tp.Budget(iterations=5))
    assert ctl is not None


@pytest.mark.parametrize("entry, field, detail", [
    ("{name: mcts, c: -1}", "planners[0].c", "expected a finite number >= 0, got -1 (mcts)"),
    ("{name: ordering, exact_max_s: -1}", "planners[0].exact_max_s", "expected a finite number >= 0, got -1"),
    ("{name: pomcp, seed: -2}", "planners[0].seed", "expected an integer in 0..2**63 - 1, got -2"),
    ("{name: pomcp, paired: 1000000000}", "planners[0].paired", "expected an integer in 0..100000"),
    ("{name: mcts, rollout: [1, 2]}", "planners[0].rollout", "expected 'auto', 'greedy'"),
    ("{name: rtdp, max_states: 2.5}", "planners[0].max_states", "expected an integer in 1..2**63 - 1, got 2.5"),
])
def test_out_of_range_in_a_file(write_yaml, entry, field, detail):
    p = write_yaml(BASE + f"planners: [greedy, {entry}]\n")
    with pytest.raises(tp.ScenarioError) as ei:
        tp.load_instances(p)
    e = ei.value
    assert e.file == str(p) and e.field == field.replace("[0]", "[1]") and detail in e.detail
    assert "\n" not in str(e)
    assert main(["validate", str(p)]) == 2


def test_planners_name_shows_the_ranges(capsys):
    assert main(["planners", "mcts"]) == 0
    out = capsys.readouterr().out
    assert "float >= 0" in out and "int 1..100000 | None" in out and "'jobs' | 'primitive'" in out
