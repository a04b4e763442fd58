"""Exact order evaluation at scale (issue 20, item 3): legs decided without a search
(``order_kernels.leg_box``) give the costs of full Dijkstra legs, and their plans replay to them."""

from __future__ import annotations

import numpy as np
import pytest

import tidyplan as tp
from tidyplan.search import OrderEvaluator, reference_cost


def _floor(seed: int, size: int = 40, n_obj: int = 12, n_obs: int = 80, reach: int = 1) -> tp.World:
    """A random open floor with scattered furniture: most legs are decided by ``leg_box``, some
    (blocked on their straight runs) by A*."""
    rng = np.random.default_rng(seed)
    obstacles = sorted({(int(x), int(y)) for x, y in zip(rng.integers(0, size, n_obs), rng.integers(0, size, n_obs))})
    data = {
        "grid": {"size": size},
        "receptacles": ["drawer", "closet", "bin"],
        "obstacles": [list(c) for c in obstacles] + [{"rect": [size // 4, size // 2, 3 * size // 4, size // 2]}],
        "random": {"objects": n_obj, "toss": n_obj // 2, "seed": seed, "episodes": 1},
        "robot": {"reach": reach},
    }
    (sc,) = tp.scenario_instances(tp.parse_scenario(data))
    return tp.World.from_scenario(sc)


@pytest.mark.parametrize("seed", range(6))
def test_costs_equal_full_dijkstra_legs_and_plans_replay(seed):
    world = _floor(seed, reach=1 + seed % 2)
    ev = OrderEvaluator(world)
    rng = np.random.default_rng(seed)
    for _ in range(4):
        order = rng.permutation(world.n_objects)
        ref = reference_cost(world, order)  # a full paths.dijkstra field per leg
        cost = ev.cost(order)
        assert (np.isinf(ref) and np.isinf(cost)) or cost == pytest.approx(ref, rel=1e-12, abs=1e-9)
        travel, actions = ev.plan(order)
        if actions is None:
            assert np.isinf(ref)
            continue
        res = tp.simulate(world, actions)
        assert res.valid
        assert res.t_total == pytest.approx(travel * world.s_per_cell + world.t_handling, rel=1e-12, abs=1e-6)
