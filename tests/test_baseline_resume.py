"""The robot's search from a receptacle's reaching cell resumes the last search from there
(``search.baseline_kernels._resume`` on ``wavefront`` checkpoints) and still makes the plan of one
full distance field per decision (``tests/reference_greedy.py``), whether every kept search fits
or one slot is shared by all of a floor's reaching cells."""

from collections import Counter

import numpy as np
import pytest

import tidyplan as tp
import tidyplan.search.baseline as baseline
from reference_greedy import reference_baseline
from test_greedy_exact import outcome, random_scenario, walled_scenario
from tidyplan.search.baseline import baseline_actions


@pytest.mark.parametrize("keep", [32, 1])
@pytest.mark.parametrize("size, objects, seed, cell_m, reach", [(60, 400, 1, 1.0, 1), (80, 500, 2, 0.05, 1),
                                                               (70, 300, 3, 0.5, 2)])
def test_resumed_searches_make_the_full_field_plan_on_crowded_walled_floors(monkeypatch, keep, size, objects, seed,
                                                                           cell_m, reach):
    monkeypatch.setattr(baseline, "MAX_KEEP", keep)
    world = tp.World.from_scenario(walled_scenario(size, objects, seed, cell_m, reach))
    counts = Counter()
    assert baseline_actions(tp.CleanupMDP(world), counts=counts) == reference_baseline(tp.CleanupMDP(world))
    assert counts["resumed"] > (objects // 5 if keep > 1 else 5)  # the kept searches were used, not just kept


@pytest.mark.parametrize("keep", [32, 1])
def test_resumed_searches_make_the_full_field_plan_on_random_floors(monkeypatch, keep):
    # packed floors: lifted objects open cells right next to the kept searches' settled cells,
    # diagonal moves open where a lifted object was a corner, and objects get skipped
    monkeypatch.setattr(baseline, "MAX_KEEP", keep)
    rng = np.random.default_rng(23)
    counts = Counter()
    for _ in range(60):
        world = tp.World.from_scenario(random_scenario(rng, max_side=24))
        ref = outcome(lambda: reference_baseline(tp.CleanupMDP(world)))
        assert outcome(lambda: baseline_actions(tp.CleanupMDP(world), counts=counts)) == ref
    assert counts["resumed"] > (100 if keep > 1 else 50)


def test_no_kept_search_is_the_plain_baseline(monkeypatch):
    monkeypatch.setattr(baseline, "MAX_KEEP", 0)
    world = tp.World.from_scenario(walled_scenario(60, 300, 4))
    counts = Counter()
    assert baseline_actions(tp.CleanupMDP(world), counts=counts) == reference_baseline(tp.CleanupMDP(world))
    assert counts["resumed"] == 0
