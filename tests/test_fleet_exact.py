"""The exact fleet reference (issue 21 item 4): its optimum equals a brute force over every job
sequence of every assignment on tiny floors (both collision modes, both objectives), its size
estimate bounds the count of those sequences, its bound never exceeds the optimum, and a fleet too big
is refused up front with its size (an upper bound of the count: places of one receptacle's
objects, which happen together, are counted one by one)."""

import itertools
import math

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.fleet.baseline import Run, fleet_baseline
from tidyplan.fleet.exact import _Bound, fleet_exact, sequence_count
from tidyplan.fleet.judge import judge
from tidyplan.fleet.tiny import tiny_fleet, tiny_fleets


def _scripts(fw, r, objs):
    """Every job sequence of robot ``r`` for the objects ``objs`` (written out here, apart from
    the search): picks while its basket has room, places of a carried receptacle's objects."""
    wd, cap = fw.world, int(fw.capacity[r])

    def go(left, held):
        if not left and not held:
            yield []
            return
        if len(held) < cap:
            for i in sorted(left):
                rest = held if wd.obj_toss[i] else held | {i}
                for tail in go(left - {i}, rest):
                    yield [i] + tail
        for m in sorted({int(wd.obj_rec[i]) for i in held}):
            for tail in go(left, frozenset(i for i in held if wd.obj_rec[i] != m)):
                yield [-1 - m] + tail

    return list(go(frozenset(objs), frozenset()))


def _brute_force(fw):
    """(best judged objective, number of job sequences) over every assignment and every job
    sequence, each executed by the path layer and judged."""
    best, count = math.inf, 0
    for owner in itertools.product(range(fw.n_robots), repeat=fw.n_objects):
        per = [_scripts(fw, r, [i for i in range(fw.n_objects) if owner[i] == r]) for r in range(fw.n_robots)]
        for scripts in itertools.product(*per):
            count += 1
            run = Run(fw, ranking=tuple(range(fw.n_robots)), scripts=scripts)
            try:
                run.advance()
            except tp.TidyplanError:
                continue  # a deadlock no repair resolves: not a plan
            res = judge(fw, run.plan(), strict=False)
            if res.valid and sum(x.objects for x in res.robots) == fw.n_objects:
                best = min(best, res.t_total)
    return best, count


def test_the_optimum_equals_brute_force_on_tiny_floors():
    floors = tiny_fleets(11, 16, n_max=4, size=(3, 6))
    assert {(fw.collisions, fw.objective) for fw in floors} == {(c, o) for c in ("ignore", "avoid")
                                                                for o in ("makespan", "sum")}
    beats_greedy = 0
    for fw in floors:
        plan, res, stats = fleet_exact(fw)
        want, count = _brute_force(fw)
        assert res.t_total == pytest.approx(want, abs=1e-9)
        assert judge(fw, plan).t_total == res.t_total and count <= stats["sequences"] == sequence_count(fw)
        if max(fw.capacity) == 1:  # one place per object: the estimate is the count
            assert count == stats["sequences"]
        assert _Bound(fw).of(Run(fw, open_ended=True)) <= res.t_total + 1e-9
        try:
            beats_greedy += res.t_total < judge(fw, fleet_baseline(fw)).t_total - 1e-9
        except tp.PlannerRefusedError:
            pass
    assert beats_greedy >= 3  # the reference is not the greedy plan in disguise


def test_the_search_cuts_most_of_the_tree():
    """Six objects: the bound cuts the tree to a small share of its job sequences."""
    (fw,) = [f for f in tiny_fleets(3, 30, n_max=6, size=(5, 9)) if f.n_objects == 6][:1]
    _, res, stats = fleet_exact(fw)
    assert stats["leaves"] < stats["sequences"] / 20 and stats["cut"] > 0 and res.valid


def test_a_fleet_too_big_is_refused_up_front_with_its_size():
    rng = np.random.default_rng(0)
    while True:
        try:
            fw = tiny_fleet(rng, "avoid", "makespan", n_max=9, size=(7, 9))
        except tp.ScenarioError:
            continue
        if sequence_count(fw) > 2_000_000:
            break
    with pytest.raises(tp.PlannerRefusedError, match=r"exact: this fleet has about [\d,]+ job sequences .*max_sequences"):
        fleet_exact(fw)
