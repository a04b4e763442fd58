"""Issue 25, finding 1 and 5: a run that fails is a record (valid false, failure, failure_kind),
never the end of a study; summaries are over the valid runs and say how many failed; a 0 s
instance has defined figures. The failing planners are test planners registered for one test."""

import json
from dataclasses import dataclass, replace

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.cli.app import main
from tidyplan.errors import StepLimitError, StrandedError, TidyplanError
from tidyplan.model.actions import PICK0
from tidyplan.planners import base
from tidyplan.planners.greedy import GreedyPlanner
from tidyplan.study.executors import LocalExecutor
from tidyplan.study.failures import failure_note, stranded_objects
from tidyplan.study.runner import RunTask, execute, summarise
from tidyplan.study.store import ResultStore
from tidyplan.study.suite import prepare_study, run_study

TINY = """\
name: tiny
grid: {size: 4}
robot: {start: [0, 0]}
receptacles: {bin: [3, 3]}
objects: [{at: [2, 1], primitive: toss, receptacle: bin}]
"""
RANDOM = """\
name: rnd
grid: {size: 6}
receptacles: [bin, drawer]
random: {objects: 2, toss: 1, seed: 4, episodes: 3}
"""


class Boom(tp.Planner):
    """Fails on purpose, the way a planner's own check would (a TidyplanError)."""

    def plan(self, mdp, budget=None):
        raise TidyplanError("cannot reach the drawer on the known floor")


class Crash(tp.Planner):
    def plan(self, mdp, budget=None):
        raise ValueError("max() arg is an empty sequence")


class Illegal(tp.Planner):
    """Picks object 0 from the start, out of reach: the simulator rejects the plan."""

    def plan(self, mdp, budget=None):
        return tp.Plan(np.array([PICK0], dtype=np.int64))


class Interrupted(tp.Planner):
    def plan(self, mdp, budget=None):
        raise KeyboardInterrupt


class OddEpisodesFail(tp.Planner):
    """Greedy, except that it fails on odd-numbered episodes."""

    def plan(self, mdp, budget=None):
        if mdp.world.scenario.episode % 2:
            raise TidyplanError("odd episode")
        return GreedyPlanner().plan(mdp, budget)


class _Pace:
    """A controller that walks east and west forever (legal, never finishing)."""

    plan_s, replans = 0.0, 0

    def __init__(self):
        self.k = 0

    def act(self, view):
        self.k += 1
        return 2 if self.k % 2 else 6  # E, W

    def notify(self, deviated):
        pass


class Pacer(tp.Planner):
    def plan(self, mdp, budget=None):  # pragma: no cover - only its controller is used
        raise AssertionError

    def controller(self, mdp, budget=None):
        return _Pace()


class _FailsSecond(_Pace):
    """Moves once, then raises (as a re-planning controller does when nothing can be reached)."""

    def act(self, view):
        self.k += 1
        if self.k > 1:
            raise TidyplanError("no object can be reached; the scenario is infeasible")
        return 2


class FailsAfterAMove(Pacer):
    def controller(self, mdp, budget=None):
        return _FailsSecond()


class _Refuses:
    def act(self, view):
        raise TidyplanError("known object 0's receptacle cannot be reached on the known floor")


@dataclass
class BlindAlley(tp.Planner):
    """Acts under observe:, but its controller raises at the first decision."""

    crash: bool = False

    def plan(self, mdp, budget=None):  # pragma: no cover
        raise AssertionError

    def observing_controller(self, map_world, observe, budget=None):
        if self.crash:
            class _Crash:
                def act(self, view):
                    raise ValueError("tour endgame: empty candidate list")
            return _Crash()
        return _Refuses()


TEST_PLANNERS = {"t_boom": Boom, "t_crash": Crash, "t_illegal": Illegal, "t_interrupt": Interrupted,
                 "t_odd": OddEpisodesFail, "t_pacer": Pacer, "t_fails_after_move": FailsAfterAMove,
                 "t_blind": BlindAlley}


@pytest.fixture(autouse=True)
def test_planners(monkeypatch):
    base.available_planners()  # the built-ins first
    for name, cls in TEST_PLANNERS.items():
        monkeypatch.setitem(base._REGISTRY, name, cls)
        monkeypatch.setattr(cls, "name", name, raising=False)


def _records(write_yaml, text, planners):
    study = prepare_study(write_yaml(text + f"planners: {planners}\n"))
    return run_study(study, LocalExecutor(1))


# ----------------------------------------------------------------------------- failures are records
def test_failing_planners_are_records_and_the_study_goes_on(write_yaml):
    recs = _records(write_yaml, TINY, "[greedy, t_boom, t_crash, t_illegal]")
    by = {r.planner: r for r in recs}
    assert set(by) == {"greedy", "t_boom", "t_crash", "t_illegal"}
    assert by["greedy"].valid and by["greedy"].failure is None and by["greedy"].t_total > 0
    expect = {"t_boom": ("planner error", "cannot reach the drawer on the known floor"),
              "t_crash": ("planner crash", "ValueError: max() arg is an empty sequence"),
              "t_illegal": ("invalid plan", "invalid plan from planner 't_illegal': step 0 (pick(0))")}
    for name, (kind, text) in expect.items():
        r = by[name]
        assert (r.valid, r.t_total, r.failure_kind) == (False, None, kind), name
        assert text in r.failure and "\n" not in r.failure
        assert (r.scenario, r.episode, r.planner_name) == ("tiny", 0, name)
        json.dumps(r.as_dict())  # JSON-serialisable


def test_keyboard_interrupt_is_not_a_failure(write_yaml):
    study = prepare_study(write_yaml(TINY + "planners: [t_interrupt]\n"))
    task = next(t for t in study.tasks if t.planner == "t_interrupt")
    with pytest.raises(KeyboardInterrupt):
        execute(task)


def test_failed_records_round_trip_through_the_store(write_yaml, tmp_path):
    study = prepare_study(write_yaml(TINY + "planners: [greedy, t_boom, t_crash]\n"))
    store = ResultStore(tmp_path / "out")
    recs = run_study(study, LocalExecutor(1), out=store)
    assert [r.as_dict() for r in store.load()] == [r.as_dict() for r in recs]
    again = run_study(study, LocalExecutor(1), out=store)  # resumed: nothing recomputed
    assert store.jsonl.read_text().count("\n") == 3 and [r.as_dict() for r in again] == [r.as_dict() for r in recs]


def test_summary_is_over_valid_runs_and_counts_failures(write_yaml):
    recs = _records(write_yaml, RANDOM, "[greedy, t_odd]")
    odd = [r for r in recs if r.planner == "t_odd"]
    assert [r.failure_kind for r in odd] == [None, "planner error", None]
    row = next(r for r in summarise(recs) if r["planner"] == "t_odd")
    assert (row["runs"], row["valid"], row["failed"], row["refused"]) == (3, 2, 1, 0)
    assert row["mean"] == pytest.approx(np.mean([r.t_total for r in odd if r.valid]))
    assert row["improvement_pct"] == pytest.approx(0.0)  # greedy's plans, on the valid episodes only
    assert failure_note(recs) == ("1 of 6 runs failed (1 planner error); means, CIs and comparisons are over the "
                                  "valid runs only.")


def test_cli_table_counts_failures_and_names_them(write_yaml, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "200")
    path = write_yaml(RANDOM + "planners: [greedy, t_odd, t_illegal]\n")
    assert main(["run", str(path), "--workers", "1"]) == 0
    cap = capsys.readouterr()
    out, err = " ".join(cap.out.split()), " ".join(cap.err.split())
    assert "3 (1 failed)" in out and "3 (3 failed)" in out
    assert "4 of 9 runs failed (3 invalid plan, 1 planner error); means, CIs and comparisons are over the valid runs only." in out
    assert "failed (planner error): t_odd [default] on rnd episode 1: odd episode" in err
    assert "failed (invalid plan (a planner bug: please report it)): t_illegal" in err
    assert "Traceback" not in cap.err


def test_cli_json_holds_the_failure(write_yaml, capsys):
    assert main(["run", str(write_yaml(TINY + "planners: [t_boom]\n")), "--json", "--workers", "1"]) == 0
    recs = {r["planner"]: r for r in json.loads(capsys.readouterr().out)}
    assert recs["t_boom"]["valid"] is False and recs["t_boom"]["failure_kind"] == "planner error"
    assert recs["greedy"]["valid"] is True and recs["greedy"]["failure"] is None


# ----------------------------------------------------------------------------- closed loop: step limit, noise
NOISY = TINY + "dynamics: {grasp_fail: 0.01, episodes: 2, seed: 0}\n"


def test_step_limit_is_a_record_that_does_not_blame_the_planner(write_yaml):
    (r,) = [r for r in _records(write_yaml, NOISY, "[greedy, t_pacer]") if r.planner == "t_pacer"]
    assert (r.valid, r.failure_kind, r.stats["failed_episode"]) == (False, "step limit", 0)
    assert r.failure.startswith("Monte Carlo episode 0 of 2: episode not finished after 1640 actions (the step "
                                "limit) under noise") and "planner 't_pacer' cannot finish" in r.failure
    assert "invalid plan" not in r.failure


def test_step_limit_error_is_an_episode_failure_not_an_invalid_plan():
    err = StepLimitError.after(10, "x", tp.Dynamics(slip=0.5), 3)
    assert isinstance(err, tp.EpisodeFailedError) and not isinstance(err, tp.InvalidPlanError)
    assert err.kind == "step limit" and err.noisy and "3 of them went astray" in str(err)


def _pocket_instance(write_yaml, slip):
    """A 5x5 floor whose object at [4, 4] is walled in by obstacles: nothing can ever reach it
    (made by hand; a file with it would be refused as infeasible)."""
    (sc,) = tp.load_instances(write_yaml(f"""\
name: pocket
grid: {{size: 5}}
robot: {{start: [0, 0]}}
receptacles: {{bin: [0, 4]}}
obstacles: [[3, 3], [3, 4], [4, 3]]
objects: [{{at: [2, 0], primitive: toss, receptacle: bin}}]
dynamics: {{slip: {slip}, grasp_fail: 0.01, episodes: 1, seed: 0}}
"""))
    obj = replace(sc.objects[0], cell=(4, 4))
    return replace(sc, objects=(obj,))


@pytest.mark.parametrize("slip, kind", [(0.9, "stranded by noise"), (0.0, "planner error")])
def test_noise_that_strands_an_episode_is_named(write_yaml, slip, kind):
    sc = _pocket_instance(write_yaml, slip)
    rec = execute(RunTask(sc, "t_fails_after_move", "t_fails_after_move", {}, None, "default"))
    assert (rec.valid, rec.failure_kind) == (False, kind)
    if slip:  # the first move slipped (a deviation), and the object can never be done
        assert rec.failure.startswith("noise (dynamics:) stranded the episode: object(s) that can never be done: "
                                      "object 0")
        assert "now at [4, 4]" in rec.failure and "the scenario is infeasible" in rec.failure
    else:  # no deviation: noise did nothing, so the planner is to blame
        assert rec.failure == "no object can be reached; the scenario is infeasible"


def test_stranded_objects_judges_the_true_state(write_yaml):
    sc = _pocket_instance(write_yaml, 0.5)
    world = tp.World.from_scenario(sc)
    status = np.zeros(1, dtype=np.int8)
    assert "object 0" in stranded_objects(world, world.start, -1, status, world.obj_cell)
    free = world.obj_cell.copy()
    free[0] = world.cell(2, 2)
    assert stranded_objects(world, world.start, -1, status, free) is None
    assert issubclass(StrandedError, TidyplanError)


# ----------------------------------------------------------------------------- observe:
OBSERVE = """\
name: po
grid: {size: 5}
robot: {start: [0, 0]}
receptacles: {bin: [4, 4]}
objects: [{at: [2, 2], primitive: toss, receptacle: bin}]
observe: {radius: 2}
"""


def test_observe_failures_are_records(write_yaml):
    recs = _records(write_yaml, OBSERVE, "[frontier, t_blind, {name: t_blind, label: t_blind_crash, crash: true}]")
    by = {r.planner: r for r in recs}
    assert by["frontier"].valid and by["frontier"].regret is not None
    assert by["t_blind"].failure_kind == "planner error" and "cannot be reached" in by["t_blind"].failure
    assert by["t_blind_crash"].failure_kind == "planner crash"
    assert by["t_blind_crash"].failure == "ValueError: tour endgame: empty candidate list"
    assert by["t_blind_crash"].params == {"crash": True} and by["t_blind_crash"].planner_name == "t_blind"
    row = next(r for r in summarise(recs) if r["planner"] == "t_blind")
    assert row["mean"] is None and row["regret"] is None and row["failed"] == 1


# ----------------------------------------------------------------------------- a 0 s instance
ZERO = """\
name: zero
grid: {size: 4}
robot: {start: [1, 1], t_toss: 0, t_pick: 0}
receptacles: {bin: [3, 3]}
objects:
  - {at: [0, 0], primitive: toss, receptacle: bin}
  - {at: [2, 2], primitive: toss, receptacle: bin}
planners: [greedy, ordering]
"""


def test_zero_second_instance_has_defined_figures(write_yaml, capsys):
    recs = run_study(prepare_study(write_yaml(ZERO)), LocalExecutor(1))
    assert [r.t_total for r in recs] == [0.0, 0.0]
    rows = {r["planner"]: r for r in summarise(recs)}
    assert rows["ordering"]["improvement_pct"] == 0.0 and rows["ordering"]["gap_pct"] == 0.0
    assert main(["run", str(write_yaml(ZERO)), "--workers", "1"]) == 0
    cap = capsys.readouterr()
    assert "+0.00%" in cap.out and "Traceback" not in cap.err
