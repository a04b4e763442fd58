"""Random tiny fleets: the floors the exact reference (``tidyplan.fleet.exact``) is sized for,
shared by its tests and ``benchmarks/bench_fleet_exact.py``."""

from __future__ import annotations

import numpy as np

from tidyplan.fleet.world import FleetWorld, check_fleet_feasible
from tidyplan.model.scenario import Fleet, ObjectSpec, RobotSpec, Scenario


def tiny_fleet(rng: np.random.Generator, collisions: str, objective: str, n_min: int = 1, n_max: int = 4,
               size: tuple = (3, 6)) -> FleetWorld:
    """Two robots (baskets of 1 or 2) on a floor of ``size[0]..size[1] - 1`` cells a side with a
    few obstacles, a bin and a box, ``n_min..n_max`` objects (30% toss). Raises ``ScenarioError``
    when the floor drawn is infeasible (draw again)."""
    w, h = int(rng.integers(*size)), int(rng.integers(*size))
    n = int(rng.integers(n_min, n_max + 1))
    cells = [(int(c) % w, int(c) // w) for c in rng.permutation(w * h)]
    walls = cells[4 + n:4 + n + int(rng.integers(0, max(1, w * h // 6)))]
    objs = tuple(ObjectSpec(c, "toss" if rng.random() < 0.3 else "place", ["bin", "box"][int(rng.integers(2))])
                 for c in cells[4:4 + n])
    caps = [int(rng.integers(1, 3)) for _ in range(2)]
    sc = Scenario(width=w, height=h, start=cells[2], receptacles=(("bin", cells[0]), ("box", cells[1])),
                  objects=objs, obstacles=tuple(walls), capacity=max(caps),
                  fleet=Fleet(tuple(RobotSpec(cells[2 + r], capacity=caps[r]) for r in range(2)), collisions, objective))
    fw = FleetWorld.from_scenario(sc)
    check_fleet_feasible(fw)
    return fw


def tiny_fleets(seed: int, count: int, **kw) -> list:
    """``count`` feasible tiny fleets from ``seed``, alternating ``collisions: ignore`` / ``avoid``
    and, every two floors, ``objective: makespan`` / ``sum``."""
    from tidyplan.errors import ScenarioError

    rng = np.random.default_rng(seed)
    out: list = []
    while len(out) < count:
        try:
            out.append(tiny_fleet(rng, ["ignore", "avoid"][len(out) % 2], ["makespan", "sum"][len(out) // 2 % 2], **kw))
        except ScenarioError:
            continue
    return out
