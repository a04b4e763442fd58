"""Hypothesis strategies for small random scenarios (feasible ones are filtered by the tests)."""

from hypothesis import strategies as st

import tidyplan as tp


@st.composite
def tiny_scenarios(draw, min_side=3, max_side=7, max_objects=3, max_obstacles=6, reach=(1, 1)):
    w = draw(st.integers(min_side, max_side))
    h = draw(st.integers(min_side, max_side))
    n_obj = draw(st.integers(1, max_objects))
    n_rec = draw(st.integers(1, 2))
    n_obs = draw(st.integers(0, max_obstacles))
    cells = draw(st.lists(st.tuples(st.integers(0, w - 1), st.integers(0, h - 1)), min_size=1 + n_rec + n_obj + n_obs,
                          max_size=1 + n_rec + n_obj + n_obs, unique=True))
    start, recs, objs, obs = cells[0], cells[1:1 + n_rec], cells[1 + n_rec:1 + n_rec + n_obj], cells[1 + n_rec + n_obj:]
    names = [f"r{i}" for i in range(n_rec)]
    objects = tuple(
        tp.ObjectSpec(c, draw(st.sampled_from(["toss", "place"])), draw(st.sampled_from(names))) for c in objs
    )
    return tp.Scenario(width=w, height=h, start=start, receptacles=tuple(zip(names, recs)), objects=objects,
                       obstacles=tuple(obs), reach=draw(st.integers(*reach)),
                       v_peak=draw(st.sampled_from([0.45, 1.0])), cell_m=draw(st.sampled_from([1.0, 0.5])))


def feasible(sc: tp.Scenario) -> bool:
    return tp.feasibility_report(tp.World.from_scenario(sc)) == ([], [])


def dense_floor(seed: int) -> tp.Scenario:
    """A dense random floor under ``observe:`` (issue 25's stranding study): 4x4 to 8x8 cells, up
    to a quarter of them objects and a fifth obstacles, reach 1 or 2, sight radius reach or reach + 1
    (occlusion on 70% of floors, the count known on 70%). Not always feasible: filter with
    ``feasible`` (what ``tidyplan validate`` checks)."""
    import numpy as np

    from tidyplan.model.observe import Observe

    rng = np.random.default_rng(seed)
    w, h = int(rng.integers(4, 9)), int(rng.integers(4, 9))
    C = w * h
    reach = int(rng.integers(1, 3))
    radius = reach + int(rng.integers(0, 2))
    n_rec = int(rng.integers(1, 3))
    n_obj = int(rng.integers(2, max(3, C // 4) + 1))
    n_obs = min(int(rng.integers(0, max(1, C // 5) + 1)), C - 1 - n_rec - n_obj)
    cells = rng.permutation(C)[:1 + n_rec + n_obj + n_obs]
    xy = [(int(c % w), int(c // w)) for c in cells]
    start, recs, objs, obs = xy[0], xy[1:1 + n_rec], xy[1 + n_rec:1 + n_rec + n_obj], xy[1 + n_rec + n_obj:]
    names = [f"r{i}" for i in range(n_rec)]
    objects = tuple(tp.ObjectSpec(c, "toss" if rng.random() < 0.4 else "place", names[int(rng.integers(n_rec))])
                    for c in objs)
    observe = Observe(radius=radius, occlusion=bool(rng.random() < 0.7), count_known=bool(rng.random() < 0.7))
    return tp.Scenario(width=w, height=h, start=start, receptacles=tuple(zip(names, recs)), objects=objects,
                       obstacles=tuple(obs), reach=reach, observe=observe)
