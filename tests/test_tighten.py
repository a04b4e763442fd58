"""Landmark bounds on the model's far legs (``search.tighten``): every raised entry stays a lower
bound of its leg, and the search no longer prefers the legs through a wall.

Before it, the static port model kept octile bounds for all but each object's ``k_near`` nearest
objects; the search then chose legs through walls (their exact neighbours round a wall cost the
detour), and on 400x400/1000 its order after 8000 iterations was worse on the real floor than an
order searched on plain octile distances: a larger budget (which builds the port model) returned a
worse plan than a smaller one (which searches octile distances).
"""

import numpy as np
import pytest

import tidyplan as tp
from test_peers_scale import _world as _walled  # bench_scale's floor: three wall segments
from test_static_scale import TOL, _check_model, _floor
from tidyplan.search.bounds import static
from tidyplan.search.evaluate import OrderEvaluator
from tidyplan.search.landmarks import landmark_fields
from tidyplan.search.tighten import tighten


@pytest.mark.parametrize("size,n_obj,seed,k_near", [(24, 12, 1, 1), (26, 14, 2, 2), (30, 16, 5, 1)])
def test_raised_entries_stay_lower_bounds_and_reach_the_landmark_bound(size, n_obj, seed, k_near):
    world = _floor(size, n_obj, seed)
    ev = OrderEvaluator(world)
    sm = static.build_static(world, ev.comp, k_near)
    before = sm.OO.copy()
    lm = landmark_fields(world.static_free, ev.comp, world.width, world.height, world.reach, world.rec_cell, True)
    raised = tighten(sm, lm, ev.comp)
    assert raised > 0
    assert (sm.OO >= before).all() and int((sm.OO > before).sum()) == raised
    assert (sm.OO[sm.OO_exact] == before[sm.OO_exact]).all()  # exact entries are kept
    _check_model(world, sm)  # exact where claimed, never above the static distance elsewhere
    n = world.n_objects
    for i in range(n):
        for j in range(n):
            for a in range(sm.obj_np[i]):
                for b in range(sm.obj_np[j]):
                    bound = np.abs(lm[sm.obj_ports[i, a]] - lm[sm.obj_ports[j, b]]).max()
                    assert sm.OO[i, j, a, b] >= bound - TOL


def test_the_searched_order_is_priced_close_to_its_real_plan_on_a_walled_floor():
    # 200x200 with three walls (landmarks from 40,000 cells up), 100 objects; an iteration budget
    # (no clock decides anything). Before the landmark bounds the model priced the searched order
    # 1.68% below its exact plan (it had gone through the walls); now within 0.5%.
    world = _walled(200, 100, 1)
    plan = tp.make_planner("ordering", lower_bound=False, polish_evals=0).plan(tp.CleanupMDP(world),
                                                                              tp.Budget(iterations=300))
    st = plan.stats
    assert st["model"] == "ports" and st["landmark_legs"]["raised"] > 0
    travel = (st["t_total"] - world.t_handling) / world.s_per_cell
    assert tp.simulate(world, plan.actions).t_total == pytest.approx(st["t_total"], rel=1e-9)
    assert st["surrogate_best"] <= travel + 1e-6  # the model is a lower bound of the plan
    assert st["surrogate_best"] >= 0.99 * travel
