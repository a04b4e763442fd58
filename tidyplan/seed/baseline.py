"""The seed's A* nearest-object baseline (SEED-COMPAT section 3).

Greedy: go to the object whose centre is nearest in a straight line, to its nearest corner,
along a shortest 8-connected path that avoids the 3 x 3 boxes of the objects still on the floor
and of every receptacle; a place object is then carried to its receptacle's nearest corner.
Diagonal steps may cut between two blocked points (the seed has no corner-cutting check).
"""

from __future__ import annotations

import heapq
import math
import time

from tidyplan.seed.cost import path_distance, seed_time
from tidyplan.seed.result import SeedResult, SeedStats
from tidyplan.seed.scene import Point, SeedScene, corners

_SQRT2 = math.sqrt(2.0)
#: The 8 moves with their Euclidean lengths.
_MOVES: tuple[tuple[int, int, float], ...] = tuple(
    (dx, dy, _SQRT2 if dx and dy else 1.0)
    for dx in (-1, 0, 1)
    for dy in (-1, 0, 1)
    if dx or dy
)


def _sq(a: Point, b: Point) -> int:
    """Squared Euclidean distance of two lattice points (exact, so ties are exact)."""
    return (a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2


def nearest_corner(x: Point, centre: Point) -> Point:
    """The corner of the item at ``centre`` nearest to ``x``; ties go by the order SW, NE, NW, SE."""
    cs = corners(centre)
    return min(cs, key=lambda c: _sq(x, c))  # min keeps the first of equal keys


def blocked_points(scene: SeedScene, on_floor: list[int]) -> set[Point]:
    """Closed 3 x 3 boxes of the objects ``on_floor`` and of all receptacles."""
    objects = scene.objects
    centres = [objects[k] for k in on_floor] + list(scene.receptacles)
    return {(cx + dx, cy + dy) for cx, cy in centres for dx in (-1, 0, 1) for dy in (-1, 0, 1)}


def shortest_path(N: int, blocked: set[Point], start: Point, goal: Point) -> list[Point]:
    """A minimum-length 8-connected path from ``start`` to ``goal`` on the lattice ``0..N``.

    Points in ``blocked`` are avoided except ``start`` and ``goal`` themselves; diagonal steps
    between blocked orthogonal neighbours are allowed.  Dijkstra with a binary heap; the returned
    path is one of the shortest (which one is irrelevant to the seed's time).

    Raises:
        RuntimeError: if the goal cannot be reached (the seed itself crashes there).
    """
    if start == goal:
        return [start]
    dist: dict[Point, float] = {start: 0.0}
    parent: dict[Point, Point] = {}
    heap: list[tuple[float, Point]] = [(0.0, start)]
    done: set[Point] = set()
    while heap:
        d, p = heapq.heappop(heap)
        if p in done:
            continue
        if p == goal:
            path = [p]
            while p != start:
                p = parent[p]
                path.append(p)
            return path[::-1]
        done.add(p)
        px, py = p
        for dx, dy, w in _MOVES:
            q = (px + dx, py + dy)
            if not (0 <= q[0] <= N and 0 <= q[1] <= N):
                continue
            if q in blocked and q != goal:
                continue
            nd = d + w
            if nd < dist.get(q, math.inf):
                dist[q] = nd
                parent[q] = p
                heapq.heappush(heap, (nd, q))
    raise RuntimeError(f"seed baseline: no path from {start} to {goal}")


def seed_baseline(scene: SeedScene) -> SeedResult:
    """Run the seed's nearest-object A* baseline on ``scene`` and time it with the seed metric."""
    t0 = time.perf_counter()
    objects = scene.objects
    x = scene.start
    remaining = list(range(scene.n))
    path: list[Point] = [x]
    order: list[int] = []
    events: list[tuple[int, str, int, Point]] = []

    def leg(goal: Point) -> None:
        nonlocal x
        # The chosen object is still in `remaining` on its own leg: its box stays blocked.
        path.extend(shortest_path(scene.N, blocked_points(scene, remaining), x, goal)[1:])
        x = goal

    for _ in range(scene.n):
        k = min(remaining, key=lambda o: _sq(x, objects[o]))  # first of equal distances
        leg(nearest_corner(x, objects[k]))
        remaining.remove(k)
        order.append(k)
        r = scene.receptacle_of(k)
        events.append((len(path) - 1, "toss" if r is None else "pick", k, x))
        if r is not None:
            leg(nearest_corner(x, scene.receptacles[r]))
            events.append((len(path) - 1, "place", k, x))

    distance = path_distance(path)
    stats = SeedStats(
        rollout_steps=len(path) - 1,
        seconds=time.perf_counter() - t0,
        finished=True,
        events=events,
    )
    return SeedResult(
        time_s=seed_time(scene, distance), distance=distance, path=path, order=order, stats=stats
    )
