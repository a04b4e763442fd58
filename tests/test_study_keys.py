"""Issue 25, finding 2: results are never mixed up. Two entries that would share a record key
(label, budget) are refused at load; a label never passes one planner off as another (the
reference included); budget labels are exact; record keys hold the planner's configuration, and
old stores (records without it) still resume."""

import json

import pytest

from tidyplan.cli.app import main
from tidyplan.errors import ScenarioError
from tidyplan.model.scenario import BudgetModel, PlannerSpec, budget_label
from tidyplan.study.files import load_scenarios
from tidyplan.study.executors import LocalExecutor
from tidyplan.study.runner import RunTask
from tidyplan.study.store import ResultStore
from tidyplan.study.suite import prepare_study, run_study

TINY = """\
name: tiny
grid: {size: 5}
robot: {start: [0, 0]}
receptacles: {bin: [4, 4], drawer: [0, 4]}
objects:
  - {at: [2, 1], primitive: toss, receptacle: bin}
  - {at: [3, 3], primitive: place, receptacle: drawer}
"""
OBSERVE = TINY + "observe: {radius: 2}\n"


def _error(write_yaml, text) -> str:
    with pytest.raises(ScenarioError) as ei:
        load_scenarios(write_yaml(text))
    msg = str(ei.value)
    assert "\n" not in msg
    return msg


def test_two_unlabelled_entries_of_one_planner_are_refused(write_yaml):
    msg = _error(write_yaml, OBSERVE + "planners: [frontier, {name: pomcp, paired: 0}, {name: pomcp, paired: 300}]\n")
    assert msg.endswith("planners[2]: 'pomcp' is already the label of planners[1], so their records would be mixed "
                        "up; give each entry its own label (e.g. label: pomcp-3)")


def test_same_label_twice_at_one_budget_is_refused_other_budgets_are_fine(write_yaml):
    msg = _error(write_yaml, TINY + "planners: [{name: ordering, label: o, budget: {seconds: 1}}, "
                                    "{name: mcts, label: o, budget: {seconds: 1}}]\n")
    assert "planners[1]: 'o' at budget s=1 is already the label of planners[0]" in msg
    (sf,) = load_scenarios(write_yaml(TINY + "planners: [{name: ordering, budget: {seconds: 1}}, "
                                             "{name: ordering, budget: {seconds: 2}}]\n"))
    assert len(sf.planners) == 2
    msg = _error(write_yaml, TINY + "planners: [{name: ordering, budgets: [{seconds: 1}, {seconds: 1}]}]\n")
    assert msg.endswith("planners[0].budgets: budget s=1 is listed twice; drop one")


@pytest.mark.parametrize("text, label", [(OBSERVE + "planners: [{name: tour, label: frontier}]\n", "frontier"),
                                         (TINY + "planners: [{name: ordering, label: greedy}]\n", "greedy"),
                                         (TINY + "planners: [greedy, {name: ordering, label: mcts}]\n", "mcts")])
def test_a_label_never_shadows_another_planner(write_yaml, text, label):
    msg = _error(write_yaml, text)
    assert f".label: '{label}' is the name of another planner; a label must not pass" in msg


def test_labelled_entries_run_apart_and_json_shows_each(write_yaml, capsys):
    path = write_yaml(TINY + "planners: [greedy, {name: ordering, label: o1, seed: 1}, {name: ordering, label: o2, seed: 2}]\n")
    assert main(["run", str(path), "--json", "--workers", "1"]) == 0
    recs = json.loads(capsys.readouterr().out)
    assert [(r["planner"], r["params"]) for r in recs] == [("greedy", {}), ("o1", {"seed": 1}), ("o2", {"seed": 2})]
    assert len({(r["scenario_hash"], r["planner"], r["budget_label"]) for r in recs}) == 3


def test_budget_labels_are_exact_and_readable():
    assert budget_label(BudgetModel(seconds=0.05)) == "s=0.05"
    assert budget_label(BudgetModel(seconds=2.0)) == "s=2"
    assert budget_label(BudgetModel(seconds=0.05000001)) == "s=0.05000001"
    assert budget_label(BudgetModel(seconds=12345.67)) == "s=12345.67"  # :g would say 12345.7
    assert budget_label(BudgetModel(iterations=1000, seconds=0.5)) == "it=1000,s=0.5"


def test_close_budgets_are_two_runs(write_yaml):
    study = prepare_study(write_yaml(TINY + "planners: [{name: ordering, budgets: [{seconds: 0.05}, "
                                            "{seconds: 0.05000001}]}]\n"))
    assert [t.budget_label for t in study.tasks] == ["default", "s=0.05", "s=0.05000001"]
    assert len({t.key for t in study.tasks}) == 3


def test_keys_hold_the_configuration_and_plain_keys_are_unchanged(write_yaml):
    sc = prepare_study(write_yaml(TINY)).tasks[0].scenario
    plain = RunTask(sc, "greedy", "greedy", {}, None, "default")
    assert plain.key[3] == ""  # what a record without planner_name/params has: old stores resume
    a = RunTask(sc, "ordering", "o", {"seed": 1}, None, "default")
    b = RunTask(sc, "ordering", "o", {"seed": 2}, None, "default")
    c = RunTask(sc, "mcts", "o", {"seed": 1}, None, "default")
    assert len({a.key, b.key, c.key}) == 3


def test_changed_parameters_under_one_label_are_rerun_not_resumed(write_yaml, tmp_path):
    store = ResultStore(tmp_path / "out")
    one = prepare_study(write_yaml(TINY + "planners: [{name: ordering, label: o, seed: 1}]\n", "a.yaml"))
    two = prepare_study(write_yaml(TINY + "planners: [{name: ordering, label: o, seed: 2}]\n", "b.yaml"))
    run_study(one, LocalExecutor(1), out=store)
    recs = run_study(two, LocalExecutor(1), out=store)
    assert [r.params for r in recs if r.planner == "o"] == [{"seed": 2}]
    assert store.jsonl.read_text().count("\n") == 3  # greedy once, o twice (one per configuration)


def test_old_store_records_resume_for_plain_entries(write_yaml, tmp_path):
    study = prepare_study(write_yaml(TINY + "planners: [greedy, ordering]\n"))
    store = ResultStore(tmp_path / "out")
    run_study(study, LocalExecutor(1), out=store)
    old = []
    for line in store.jsonl.read_text().splitlines():
        d = json.loads(line)
        del d["planner_name"], d["params"], d["failure"], d["failure_kind"]  # as written before these fields
        old.append(json.dumps(d) + "\n")
    store.jsonl.write_text("".join(old))
    seen = []
    run_study(study, LocalExecutor(1), out=store, on_record=lambda r, cached: seen.append(cached))
    assert seen == [True, True] and store.jsonl.read_text() == "".join(old)


def test_budget_override_that_merges_two_entries_is_refused(write_yaml, capsys):
    path = write_yaml(TINY + "planners: [{name: ordering, budget: {seconds: 1}}, {name: ordering, budget: {seconds: 2}}]\n")
    assert main(["run", str(path), "--budget", "3s", "--workers", "1"]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert "'ordering' at budget s=3 is already the label of planner 2 of 3 as run (ordering)" in err


def test_repeated_cli_planner_runs_once(write_yaml):
    study = prepare_study(write_yaml(TINY), ["greedy", "ordering", "ordering"])
    assert [t.label for t in study.tasks] == ["greedy", "ordering"]


def test_api_specs_are_checked_too(write_yaml):
    (sf,) = load_scenarios(write_yaml(TINY))
    sf = sf.model_copy(update={"planners": [PlannerSpec("ordering", {"seed": 1}), PlannerSpec("ordering", {"seed": 2})]})
    with pytest.raises(ScenarioError, match="'ordering' is already the label of"):
        prepare_study("api", scenarios=[sf])
