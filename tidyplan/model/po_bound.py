"""The sweep bound: a lower bound of any policy's expected t_total under SPEC 8's prior.

Seen cells reveal objects like draws without replacement, in whatever order a policy looks: given
what has been seen, the unseen objects are uniform on the unseen candidate cells, so the number
found among the first ``s`` candidate cells seen is hypergeometric whatever the policy. With
``N`` candidate cells, ``k`` objects and ``s(L)`` an upper bound on the candidate cells any path
of length ``L`` can have seen, ``P(all found within travel L) <= C(s(L), k) / C(N, k)``. Sight grows
only with travel, every object is handled once, so

    E[t_total] >= t_handling + s_per_cell * integral_0^inf (1 - C(s(L), k) / C(N, k)) dL.

``s(L)`` is the smaller of two sound bounds (both on the object-free map, where every path is
at least as short as on a floor with objects):

* *reach*: the candidate cells seen from some cell within travel ``L`` of the start (every cell
  a path of length ``L`` stands on is one of them);
* *gain*: a path of length ``L`` makes at most ``floor(L)`` moves (each is at least 1 cell long),
  and a move to ``c'`` from ``c`` adds at most the candidate cells of ``sight(c')`` not in
  ``sight(c)``; the most any ``j``-move path can add is a max-plus walk over the moves.

The generator redraws infeasible layouts, so the true prior is the uniform one conditioned on
feasibility; where infeasible layouts exist (place objects walled in) the hypergeometric law is
exact only up to their share (none on toss-only floors; tested against the exact optimum on the
small homes, docs/observability.md).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from math import comb

import numpy as np

from tidyplan.model.belief import reachable_support
from tidyplan.model.observe import map_sight
from tidyplan.model.paths import DX, DY, distance_field, reachable_mask
from tidyplan.model.scenario import Scenario
from tidyplan.model.world import World


@dataclass(frozen=True)
class SweepBound:
    """The bound (seconds) and its parts: the handling, the expected travel bound, N and k."""

    t_total: float
    t_handling: float
    travel: float
    n_candidates: int
    n_objects: int


def seen_growth(world: World, observe) -> tuple[np.ndarray, np.ndarray, int]:
    """(L, s, N): ``s[i]`` bounds the candidate cells any path of travel at most ``L[i]`` cells
    from the start has seen (``L`` ascending, ``L[0] = 0``, the last ``s`` = N); ``world`` is the
    object-free map."""
    m = world
    free = np.asarray(m.static_free, dtype=np.bool_)
    w, h, start = m.width, m.height, int(m.start)
    cand = reachable_support(free, w, h, start, m.reach)
    N = int(cand.sum())
    table, _ = map_sight(free, w, h, start, observe, m.reach)
    stand = reachable_mask(free, w, h, start)
    stand_cells = np.flatnonzero(stand)
    rows = {int(c): table.cells(int(c)) for c in stand_cells}
    rows = {c: r[cand[r]] for c, r in rows.items()}
    s0 = len(rows[start])
    # reach: the union of the sight of every cell within travel L, in order of distance
    dist, _ = distance_field(free, w, h, [start])
    order = stand_cells[np.argsort(dist[stand_cells], kind="stable")]
    seen = np.zeros(m.n_cells, dtype=np.bool_)
    reach_L, reach_s, n = [], [], 0
    for c in order:
        r = rows[int(c)]
        n += int((~seen[r]).sum())
        seen[r] = True
        if reach_L and abs(reach_L[-1] - dist[c]) < 1e-12:
            reach_s[-1] = n
        else:
            reach_L.append(float(dist[c]))
            reach_s.append(n)
    reach_L, reach_s = np.array(reach_L), np.array(reach_s)
    # gain: per legal move, the new candidate cells of the target's sight; max-plus over j moves
    C = m.n_cells
    src, dst, gain = [], [], []
    for c in stand_cells:
        x, y = int(c) % w, int(c) // w
        in_c = np.zeros(C, dtype=np.bool_)
        in_c[rows[int(c)]] = True
        for d in range(8):
            nx, ny = x + int(DX[d]), y + int(DY[d])
            if not (0 <= nx < w and 0 <= ny < h) or not stand[ny * w + nx]:
                continue
            if DX[d] and DY[d] and not (free[y * w + nx] and free[ny * w + x]):
                continue
            t = ny * w + nx
            src.append(int(c))
            dst.append(t)
            gain.append(int((~in_c[rows[t]]).sum()))
    src, dst, gain = np.array(src, np.int64), np.array(dst, np.int64), np.array(gain, np.float64)
    G = np.full(C, -np.inf)
    G[start] = 0.0
    gain_s = [s0]
    while gain_s[-1] < N and len(src):
        nxt = G.copy()
        np.maximum.at(nxt, dst, G[src] + gain)
        G = nxt
        gain_s.append(int(min(N, s0 + G.max())))
        if len(gain_s) > 4 * C + 10:  # never: every cell of the reach bound is reached within C moves
            break
    # s(L) = min(reach(L), gain(floor L)) on the union of both breakpoints
    Ls = np.unique(np.concatenate([reach_L, np.arange(len(gain_s), dtype=np.float64)]))
    r_at = reach_s[np.searchsorted(reach_L, Ls + 1e-9, side="right") - 1]
    g_at = np.array([gain_s[min(int(np.floor(L + 1e-9)), len(gain_s) - 1)] for L in Ls])
    s = np.minimum(r_at, g_at)
    s = np.maximum.accumulate(s)
    return Ls, s, N


_SWEEP: dict = {}


def sweep_bound(sc: Scenario) -> SweepBound:
    """The sweep bound of instance ``sc`` (its map, ``observe:``, and its objects' count and
    kinds; where they lie does not enter): a bound on the expectation over the prior's layouts.
    Kept for the last map and kinds asked (the layouts of one study share it)."""
    kinds = tuple(sorted(o.primitive for o in sc.objects))
    key = (sc.width, sc.height, tuple(sc.start), tuple(sc.receptacles), tuple(sc.obstacles), sc.observe, sc.reach,
           sc.cell_m, sc.v_peak, sc.t_toss, sc.t_pick, kinds)
    hit = _SWEEP.get(key)
    if hit is None:
        _SWEEP.clear()
        hit = _SWEEP[key] = _sweep_bound(sc)
    return hit


def _sweep_bound(sc: Scenario) -> SweepBound:
    world = World.from_scenario(replace(sc, observe=None))
    handling = float(world.t_handling)
    k = world.n_objects
    m = World.from_scenario(replace(sc, objects=(), observe=None))
    Ls, s, N = seen_growth(m, sc.observe)
    if k == 0:
        return SweepBound(handling, handling, 0.0, N, 0)
    total = comb(N, k)
    F = np.array([comb(int(x), k) / total if x >= k else 0.0 for x in s])
    widths = np.diff(Ls)
    travel = float(np.sum((1.0 - F[:-1]) * widths)) * float(m.s_per_cell)
    if F[-1] < 1.0:  # the last breakpoint sees every candidate cell: F = 1 from there on
        raise AssertionError("seen_growth must end with every candidate cell seen")
    return SweepBound(handling + travel, handling, travel, N, k)


__all__ = ["SweepBound", "seen_growth", "sweep_bound"]
