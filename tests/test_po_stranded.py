"""Issue 25: no partial-observability planner picks a place object it cannot put down.

The layouts are dense random floors (``tests.strategies.dense_floor``, 4x4..8x8, radius reach ..
reach + 1) that ``tidyplan validate`` calls feasible. On the code before the fix, ``tour`` and
``pomcp`` lifted place objects whose receptacle was already out of reach on the known floor (a
known object in the way; pomcp priced its place legs on the object-free map), and every planner
could be stranded by an object seen only after the lift, with a bare ``TidyplanError``.
"""

from pathlib import Path

import numpy as np
import pytest

from tidyplan.errors import StrandedError
from tidyplan.model.actions import PICK0
from tidyplan.model.instances import load_instances
from tidyplan.model.paths import reachable_mask
from tidyplan.model.world import World
from tidyplan.planners.base import Budget, make_planner
from tidyplan.study.po_episode import map_world, run_po_episode
from tidyplan.study.po_exact import prior_layouts
from tests.strategies import dense_floor, feasible

PLANNERS = ("frontier", "frontier_ordering", "coverage", "tour", "pomcp")
BUDGET = Budget(iterations=30)
#: layouts where the old code picked a place object its known floor could not carry to the receptacle
KNOWN_ILLEGAL = (("tour", 10), ("tour", 83), ("pomcp", 10), ("pomcp", 83), ("pomcp", 85), ("pomcp", 131),
                 ("pomcp", 236))
#: layouts where the truth strands the first place object lifted (an unseen object blocks its only way;
#: since issue 23 the tidy step lifts at a chance of at most ``STRAND_RISK``, and these are such lifts)
TRUE_STRANDS = (("frontier", 392), ("frontier_ordering", 392), ("coverage", 392))
#: layouts that stranded these planners before issue 23's check in their tidy step (they lifted a
#: place object whose only way an unseen object could close): dense floors, and h2's layout 270
LIFTED_AT_ONCE = (("frontier", 3), ("frontier_ordering", 3), ("tour", 179))
H2 = Path(__file__).parents[1] / "scenarios" / "small-homes" / "h2-6x4-wall-r2.yaml"


def leg_exists(m: World, free: np.ndarray, robot: int, cell: int, rec: int) -> bool:
    """With the object on ``cell`` lifted, can the robot reach a cell that reaches ``rec``?"""
    free = free.copy()
    free[cell] = True
    comp = reachable_mask(free, m.width, m.height, robot)
    return bool(comp[m.reach_cells(rec, free)].any())


class LegCheck:
    """Wrap a controller: every pick of a place object must leave its receptacle reachable on the
    known floor (the view's other objects on the floor blocking, unseen cells free)."""

    def __init__(self, inner, sc):
        self.inner, self.map, self.truth = inner, map_world(sc), World.from_scenario(sc)
        self.plan_s, self.replans, self.picks, self.view = 0.0, 0, 0, None

    def known_floor(self, view) -> np.ndarray:
        free = self.map.static_free.copy()
        for o, st in zip(view.objects, view.status):
            if st == 0:
                free[o.cell] = False
        return free

    def act(self, view, budget=None):
        self.view = view
        a = self.inner.act(view, budget)
        if a >= PICK0 and not view.objects[a - PICK0].toss:
            o = view.objects[a - PICK0]
            assert leg_exists(self.map, self.known_floor(view), view.cell, o.cell, int(self.map.rec_cell[o.receptacle]))
            self.picks += 1
        return a

    def notify(self, deviated):
        self.inner.notify(deviated)

    def truly_stranded(self) -> bool:
        """No way to the carried object's receptacle on the true floor (noise-free: the objects not
        known yet lie where the instance put them)."""
        view, t = self.view, self.truth
        free = self.known_floor(view)
        known_cells = {o.cell for o in view.objects}
        free[[int(c) for c in t.obj_cell if int(c) not in known_cells]] = False
        rec = int(self.map.rec_cell[view.objects[view.carried].receptacle])
        comp = reachable_mask(free, t.width, t.height, view.cell)
        return not comp[t.reach_cells(rec, free)].any()


def episode(name, seed):
    sc = dense_floor(seed)
    assert feasible(sc)
    spy = LegCheck(make_planner(name).observing_controller(map_world(sc), sc.observe, BUDGET), sc)
    return spy, lambda: run_po_episode(World.from_scenario(sc), spy, np.random.default_rng(0), planner=name)


@pytest.mark.parametrize("name,seed", KNOWN_ILLEGAL)
def test_no_place_object_is_picked_whose_receptacle_the_known_floor_cuts_off(name, seed):
    spy, run = episode(name, seed)
    res = run()
    assert res.t_total > 0 and spy.picks > 0


@pytest.mark.parametrize("name,seed", TRUE_STRANDS)
def test_a_floor_that_truly_strands_the_robot_is_a_clear_stranded_error(name, seed):
    spy, run = episode(name, seed)
    with pytest.raises(StrandedError, match=rf"^{name}: stranded carrying known object \d+ \(place, for 'r\d'\): "
                                            r"objects seen after it was lifted block every way"):
        run()
    assert spy.view.carried >= 0 and spy.truly_stranded()  # the claim is true of the truth


def test_pomcp_finishes_the_floor_that_strands_the_planners_that_lift_at_once():
    """Issue 23: pomcp lifted the place object of dense floor 3 while an unseen object could (and
    did) close its only way, and stranded like frontier; it now lifts a place object only where the
    unseen objects cannot close every way, or only at a small chance (``strand_risk``)."""
    spy, run = episode("pomcp", 3)
    res = run()
    assert res.t_total > 0 and spy.picks > 0


@pytest.mark.parametrize("name,seed", LIFTED_AT_ONCE)
def test_the_tidy_step_waits_to_lift_a_place_object_the_unseen_objects_could_strand(name, seed):
    """Issue 23: frontier's and tour's tidy step (``ExploreController.safe_jobs``) now keeps
    exploring while the unseen objects could close a place object's every way; these floors
    stranded them before (``StrandedError``)."""
    spy, run = episode(name, seed)
    res = run()
    assert res.t_total > 0 and spy.picks > 0


@pytest.mark.parametrize("name", ("frontier", "tour"))
def test_frontier_and_tour_finish_the_small_home_layout_that_stranded_them(name):
    """Issue 23: on h2 (6x4, a wall, radius 2) layout 270 the place object's only way past the wall
    runs by cells an unseen object could hold; before the check both planners lifted it, an
    object seen later closed that way, and the episode stranded."""
    lay = prior_layouts(load_instances(H2)[0])[270]
    ctl = make_planner(name).observing_controller(map_world(lay), lay.observe, None)
    res = run_po_episode(World.from_scenario(lay), ctl, np.random.default_rng(0), planner=name)
    assert res.t_total > 0


@pytest.mark.slow
@pytest.mark.parametrize("name", PLANNERS)
def test_on_400_dense_floors_every_failure_is_a_true_strand(name):
    failed = 0
    for seed in range(400):
        sc = dense_floor(seed)
        if not feasible(sc):
            continue
        spy, run = episode(name, seed)
        try:
            run()
        except StrandedError:
            failed += 1
            assert spy.truly_stranded(), seed
    assert failed <= 8  # measured: 1 (coverage) to 7 of the 383 feasible floors
