"""The plug-in API: registry, module:Class, entry points, and the example in docs/plugins.md."""

import re
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.cli.app import main

from conftest import GOLDEN

DOC = Path(__file__).parents[1] / "docs" / "plugins.md"


def doc_example_module(tmp_path):
    code = re.search(r"## A complete example.*?```python\n(.*?)```", DOC.read_text(), re.S).group(1)
    pkg = tmp_path / "doc_plugin.py"
    pkg.write_text(code)
    sys.path.insert(0, str(tmp_path))
    return "doc_plugin"


def test_doc_example_plugin_runs_through_module_class(tmp_path, capsys):
    mod = doc_example_module(tmp_path)
    try:
        cls = tp.resolve_planner(f"{mod}:IndexOrderPlanner")
        (sc,) = tp.load_instances(GOLDEN / "golden-01.yaml")
        world = tp.World.from_scenario(sc)
        plan = cls().plan(tp.CleanupMDP(world))
        res = tp.simulate(world, plan.actions)
        assert res.valid and res.t_total > 0
        rc = main(["run", str(GOLDEN / "golden-01.yaml"), "--planner", f"{mod}:IndexOrderPlanner", "--json"])
        out = capsys.readouterr().out
        assert rc == 0 and f"{mod}:IndexOrderPlanner" in out
    finally:
        sys.path.remove(str(tmp_path))
        sys.modules.pop(mod, None)


def test_params_and_budget_from_scenario_file(tmp_path, capsys):
    mod = doc_example_module(tmp_path)
    try:
        text = (GOLDEN / "golden-01.yaml").read_text() + textwrap.dedent(f"""\
            planners:
              - {{name: "{mod}:IndexOrderPlanner", reverse: true, budget: {{seconds: 2}}}}
            """)
        p = tmp_path / "s.yaml"
        p.write_text(text)
        import json

        # the file names module:Class, so it needs the opt-in (issue 14: files import nothing by default)
        assert main(["run", str(p), "--json", "--allow-import"]) == 0
        recs = json.loads(capsys.readouterr().out)
        mine = [r for r in recs if r["planner"].endswith("IndexOrderPlanner")]
        assert mine[0]["stats"]["order"] == [3, 2, 1, 0]
        assert {r["planner"] for r in recs} == {"greedy", f"{mod}:IndexOrderPlanner"}
    finally:
        sys.path.remove(str(tmp_path))
        sys.modules.pop(mod, None)


def test_register_planner_and_make_planner():
    @tp.register_planner("test_fixed")
    class Fixed(tp.Planner):
        def __init__(self, k=1):
            self.k = k

        def plan(self, mdp, budget=None):
            return tp.Plan(np.array([], dtype=np.int64))

    assert "test_fixed" in tp.available_planners()
    assert tp.make_planner("test_fixed", k=3).k == 3
    with pytest.raises(tp.UnknownPlannerError, match="bad parameters"):
        tp.make_planner("test_fixed", nope=1)


def test_entry_point_planners_are_found(monkeypatch):
    from tidyplan.planners import base

    class EP:
        name = "ep_greedy"

        def load(self):
            return tp.GreedyPlanner

    monkeypatch.setattr(base, "_entry_points", lambda: {"ep_greedy": EP()})
    assert "ep_greedy" in tp.available_planners()
    assert tp.resolve_planner("ep_greedy") is tp.GreedyPlanner


def test_unknown_and_bad_module_class():
    with pytest.raises(tp.UnknownPlannerError, match="unknown planner"):
        tp.resolve_planner("definitely_not_a_planner")
    with pytest.raises(tp.UnknownPlannerError, match="cannot load"):
        tp.resolve_planner("no_such_module_xyz:Foo")
    with pytest.raises(tp.UnknownPlannerError, match="not a planner class"):
        tp.resolve_planner("json:dumps")


def test_budget_meter_with_fake_clock():
    t = [0.0]
    b = tp.Budget(iterations=5, seconds=1.0, clock=lambda: t[0])
    m = b.start()
    assert not m.exhausted()
    m.tick(4)
    assert not m.exhausted()
    t[0] = 1.0
    assert m.exhausted()
    m2 = tp.Budget(iterations=2, clock=lambda: 0.0).start()
    m2.tick(2)
    assert m2.exhausted()
