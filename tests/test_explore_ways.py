"""``disjoint_ways``: the guarantee behind pomcp's place legs (issue 23's strandings), by brute force."""

from itertools import combinations

import numpy as np

from tidyplan.model.paths import reachable_mask
from tidyplan.planners.explore.ways import disjoint_ways


def blockable(free, risky, w, h, src, sink, u) -> bool:
    """Whether some ``u`` or fewer risky cells, closed, cut ``src`` off every sink (a flood each)."""
    cells = np.flatnonzero(risky & free)
    for k in range(u + 1):
        for cut in combinations(cells.tolist(), k):
            f = free.copy()
            f[list(cut)] = False
            if not f[src] or not (reachable_mask(f, w, h, src) & sink).any():
                return True
    return False


def test_disjoint_ways_equals_the_brute_force_cut_on_random_floors():
    """Menger: more than ``u`` ways sharing no risky cell exactly when no ``u`` risky cells cut
    the source off the sinks, on 120 random 5x4 floors with walls, risky cells and 1-2 sinks."""
    rng = np.random.default_rng(7)
    w, h = 5, 4
    checked = 0
    for _ in range(120):
        free = rng.random(w * h) > 0.2
        src = int(rng.integers(w * h))
        free[src] = True
        risky = (rng.random(w * h) < 0.5) & free
        risky[src] = False
        sink = np.zeros(w * h, np.bool_)
        sink[rng.choice(w * h, size=int(rng.integers(1, 3)), replace=False)] = True
        sink &= free
        if not sink.any() or sink[src]:
            continue
        for u in range(3):
            got = disjoint_ways(free, risky, w, h, src, sink, u + 1) >= u + 1
            assert got == (not blockable(free, risky, w, h, src, sink, u)), (free, risky, src, sink, u)
            checked += 1
    assert checked > 200
