"""Admissible cost-to-go bounds for the primitive cleanup MDP (for RTDP and other searches).

Every bound here is the remaining (expected) handling time plus a lower bound on the remaining
travel. Handling is a constant per state: each object still to toss costs ``t_toss / (1 - g)``,
each place object on the floor ``t_pick / (1 - g) + t_pick``, a carried one ``t_pick``, where ``g``
is the scenario's ``grasp_fail`` (a pick is tried until it holds: ``1 / (1 - g)`` tries expected,
whatever the policy). Travel is bounded on the *static* grid: obstacles and receptacles block,
objects do not. Objects only ever forbid moves and a slip is a legal move paid at its own length,
so every realised run drives at least the static distance between the cells where its tosses,
picks and places happen; the bounds are admissible for expected time under ``slip`` and
``grasp_fail`` too (proof in docs/rtdp.md).

- ``zero``: 0 (plain RTDP; the control case).
- ``max_leg``: handling + the most expensive single remaining job done alone from the robot's cell.
- ``relaxed``: handling + the *exact* optimum of the no-blocking relaxation, i.e. the best job order
  and reaching cells (a Held-Karp table over (remaining set, robot cell after a job)); admissible
  and consistent. Its table has ``2^n * |P|`` entries (``P`` = cells a job can end on), so past
  ``max_entries`` it falls back to ``max_leg``.

Example::

    tables = build_heuristic(mdp, "relaxed")
    h0 = heuristic_value(tables, mdp.initial_state)   # seconds, <= the optimal t_total
"""

from __future__ import annotations

from typing import Callable, NamedTuple, Optional

import numba as nb
import numpy as np

from tidyplan.model.paths import distance_field
from tidyplan.search.bounds.ports import port_sets
from tidyplan.search.bounds.relaxations import held_karp_step, relaxed_table

__all__ = ["KIND_ZERO", "KIND_MAX_LEG", "KIND_RELAXED", "KINDS", "MAX_RELAXED_ENTRIES", "HeuristicTables", "h_eval",
           "HeuristicCut", "Layout", "layout", "built_kind", "estimate_bytes", "build_heuristic", "kind_name",
           "heuristic_value"]

KIND_ZERO, KIND_MAX_LEG, KIND_RELAXED = 0, 1, 2
KINDS = {"zero": KIND_ZERO, "max_leg": KIND_MAX_LEG, "relaxed": KIND_RELAXED}
#: Largest relaxed table (entries of 8 bytes) built before falling back to ``max_leg``.
MAX_RELAXED_ENTRIES = 1 << 25


class HeuristicTables(NamedTuple):
    """Numba-ready arrays of one heuristic on one instance (n objects, m receptacles, C cells,
    K key cells = all cells that reach some object or receptacle on the static grid, R = their
    most per item). ``tuple(tables)`` is what the jitted ``h_eval`` takes.

    kind: 0 zero, 1 max_leg, 2 relaxed. toss_mask: bitmask of toss objects.
    t_toss/t_lift: expected seconds of a toss/of lifting a place object (``t / (1 - grasp_fail)``);
    t_pick: seconds of a place.
    F: float64[K, C] static travel seconds from each key cell (symmetric between free cells).
    ent_row/ent_n: int64[n, R]/[n], key-cell rows reaching each object (its entry cells).
    rec_row/rec_n: int64[m, R]/[m], rows reaching each receptacle. obj_rec: int64[n].
    Gp: float64[n, R, C], seconds from a cell to pick place object b and reach rec cell i.
    J: float64[n, C], seconds of job b done alone from a cell. pidx: int64[K], row -> post-cell
    index (cells a job may end on) or -1. key_cell: int64[K], the cell of each row.
    H: float64[2^n * nP] relaxed travel table (relaxed only).
    """

    kind: int
    n: int
    n_post: int
    toss_mask: int
    t_toss: float
    t_pick: float
    t_lift: float
    F: np.ndarray
    ent_row: np.ndarray
    ent_n: np.ndarray
    rec_row: np.ndarray
    rec_n: np.ndarray
    obj_rec: np.ndarray
    Gp: np.ndarray
    J: np.ndarray
    pidx: np.ndarray
    key_cell: np.ndarray
    H: np.ndarray


# ----------------------------------------------------------------------------- evaluation
@nb.njit(cache=True)
def _handling(n, toss_mask, t_toss, t_pick, t_lift, floor, carried):
    t = 0.0
    for b in range(n):
        if (floor >> b) & 1:
            t += t_toss if (toss_mask >> b) & 1 else t_lift + t_pick
    if carried >= 0:
        t += t_pick
    return t


@nb.njit(cache=True)
def _max_job(n, J, floor, c):
    best = 0.0
    for b in range(n):
        if (floor >> b) & 1 and J[b, c] > best:
            best = J[b, c]
    return best


@nb.njit(cache=True)
def h_eval(kind, n, n_post, toss_mask, t_toss, t_pick, t_lift, F, ent_row, ent_n, rec_row, rec_n, obj_rec, Gp, J,
           pidx, key_cell, H, cell, done, carried):
    """Heuristic value (seconds) of state (cell, done, carried); 0 at the goal."""
    if kind == KIND_ZERO:
        return 0.0
    full = (np.int64(1) << n) - 1
    floor = full & ~done
    if carried >= 0:
        floor &= ~(np.int64(1) << carried)
    hand = _handling(n, toss_mask, t_toss, t_pick, t_lift, floor, carried)
    if carried < 0 and floor == 0:
        return 0.0
    best = np.inf
    if carried >= 0:
        r = obj_rec[carried]
        for i in range(rec_n[r]):
            row = rec_row[r, i]
            if kind == KIND_RELAXED:
                v = F[row, cell] + H[floor * n_post + pidx[row]]
            else:
                # the rest, each job alone, starting where the place happens
                v = F[row, cell] + _max_job(n, J, floor, key_cell[row])
            if v < best:
                best = v
        return hand + best
    if kind == KIND_MAX_LEG:
        return hand + _max_job(n, J, floor, cell)
    return hand + held_karp_step(n, n_post, toss_mask, F, ent_row, ent_n, rec_row, rec_n, obj_rec, Gp, pidx, H,
                                 floor, cell)


# ----------------------------------------------------------------------------- the relaxed table
@nb.njit(cache=True)
def _place_fields(b, F, ent_row, ent_n, rec_row, rec_n, obj_rec, key_cell, Gp):
    """Gp[b, i, c] = min over entry cells e of b of F[e, c] + F[e, i-th cell of rec(b)] (one place
    object per call, so a budgeted build can stop between objects)."""
    C = F.shape[1]
    r = obj_rec[b]
    for i in range(rec_n[r]):
        xrow = rec_row[r, i]
        xc = key_cell[xrow]
        for k in range(ent_n[b]):
            e = ent_row[b, k]
            via = F[e, xc]
            for c in range(C):
                v = F[e, c] + via
                if v < Gp[b, i, c]:
                    Gp[b, i, c] = v


# ----------------------------------------------------------------------------- building
class HeuristicCut(Exception):
    """A budgeted build stopped before the distance fields every bound needs were complete."""


class Layout(NamedTuple):
    """The cheap part of a build: which cells are key cells and post cells (no fields yet)."""

    n: int
    C: int
    R: int
    key_cell: np.ndarray
    ent_row: np.ndarray
    ent_n: np.ndarray
    rec_row: np.ndarray
    rec_n: np.ndarray
    toss_mask: int
    post_rows: list
    n_post: int


def layout(mdp) -> Layout:
    """Key cells (every port of an object or receptacle, ``ports.item_ports``), their rows per item
    and the post cells: O(n * reach^2), no distance field is computed."""
    world = mdp.world
    n, C = world.n_objects, world.n_cells
    ent_cells, rec_cells = port_sets(world)  # an object's own cell is never entered while it lies there
    keys = sorted({int(c) for cells in ent_cells + rec_cells for c in cells})
    row_of = {c: i for i, c in enumerate(keys)}
    R = max([1] + [len(c) for c in ent_cells + rec_cells])
    ent_row = np.full((n, R), -1, dtype=np.int64)
    ent_n = np.array([len(c) for c in ent_cells], dtype=np.int64)
    for b, cells in enumerate(ent_cells):
        ent_row[b, : len(cells)] = [row_of[int(c)] for c in cells]
    m = len(rec_cells)
    rec_row = np.full((m, R), -1, dtype=np.int64)
    rec_n = np.array([len(c) for c in rec_cells], dtype=np.int64)
    for r, cells in enumerate(rec_cells):
        rec_row[r, : len(cells)] = [row_of[int(c)] for c in cells]
    toss_mask = sum(1 << b for b in range(n) if world.obj_toss[b])
    # post cells: where a job may end (a toss object's entry cells, a receptacle's reach cells)
    post_rows = sorted({int(r) for b in range(n) if world.obj_toss[b] for r in ent_row[b, : ent_n[b]]}
                       | {int(r) for rr in range(m) for r in rec_row[rr, : rec_n[rr]]})
    return Layout(n, C, R, np.array(keys, dtype=np.int64), ent_row, ent_n, rec_row, rec_n, toss_mask, post_rows,
                  len(post_rows))


def built_kind(lay: Layout, name: str, max_entries: int = MAX_RELAXED_ENTRIES) -> int:
    """The kind a build of ``name`` yields with enough time: ``relaxed`` falls back to ``max_leg``
    when its table would exceed ``max_entries`` entries."""
    kind = KINDS[name]
    if kind == KIND_RELAXED and (1 << lay.n) * lay.n_post > max_entries:
        return KIND_MAX_LEG
    return kind


def estimate_bytes(lay: Layout, kind: int) -> int:
    """Bytes the tables of ``kind`` hold (plus one distance field's scratch while building): the
    static distance fields F (key cells x cells), the place fields Gp (n x R x cells), the lone-job
    fields J (n x cells) and, for ``relaxed``, the Held-Karp table (2^n x post cells)."""
    if kind == KIND_ZERO:
        return 0
    K, C, n = len(lay.key_cell), lay.C, lay.n
    total = 8 * (K * C + n * lay.R * C + n * C) + 16 * C
    if kind == KIND_RELAXED:
        total += 8 * (1 << n) * lay.n_post
    return total


def build_heuristic(mdp, name: str = "relaxed", max_entries: int = MAX_RELAXED_ENTRIES,
                    stop: Optional[Callable[[], bool]] = None) -> HeuristicTables:
    """Build the arrays of heuristic ``name`` (``zero``, ``max_leg``, ``relaxed``) for ``mdp``.

    ``relaxed`` falls back to ``max_leg`` when its table would exceed ``max_entries`` entries; the
    returned ``kind`` says which was built (``kind_name``). Handling uses the expected pick time
    under the scenario's ``grasp_fail`` (``mdp.dynamics``).

    ``stop`` (a budget's "time is up?") is asked between pieces of work (a distance field, one
    object's place fields, a chunk of the relaxed table): stopped while building the fields every
    bound needs, it raises ``HeuristicCut``; stopped inside the relaxed table, it returns the
    complete ``max_leg`` tables instead (``built_kind`` says what an unhurried build gives).
    """
    if name not in KINDS:
        raise ValueError(f"unknown heuristic {name!r}; expected one of: {', '.join(KINDS)}")
    lay = layout(mdp)
    world = mdp.world
    n, C, w, h, R = lay.n, lay.C, world.width, world.height, lay.R
    stop = stop if stop is not None else (lambda: False)
    free = world.static_free
    key_cell, ent_row, ent_n, rec_row, rec_n = lay.key_cell, lay.ent_row, lay.ent_n, lay.rec_row, lay.rec_n
    toss_mask = lay.toss_mask
    g = float(mdp.dynamics.grasp_fail)
    t_toss, t_pick, t_lift = float(world.t_toss) / (1.0 - g), float(world.t_pick), float(world.t_pick) / (1.0 - g)
    empty2, empty3 = np.zeros((0, 0)), np.zeros((0, 0, 0))
    kind = built_kind(lay, name, max_entries)
    if kind == KIND_ZERO:
        return HeuristicTables(kind, n, 0, toss_mask, t_toss, t_pick, t_lift, empty2, ent_row,
                               ent_n, rec_row, rec_n, world.obj_rec, empty3, empty2, np.zeros(0, np.int64), key_cell,
                               np.zeros(0))
    F = np.empty((len(key_cell), C))
    for i, c in enumerate(key_cell):
        if stop():
            raise HeuristicCut(f"distance fields ({i} of {len(key_cell)} built)")
        F[i] = distance_field(free, w, h, [int(c)])[0] * world.s_per_cell
    Gp = np.empty((n, R, C))  # filled object by object (a full() up front is 0.1 s on 200x200/40)
    for b in range(n):
        if stop():
            raise HeuristicCut(f"place fields ({b} of {n} objects)")
        Gp[b] = np.inf
        if not world.obj_toss[b]:
            _place_fields(b, F, ent_row, ent_n, rec_row, rec_n, world.obj_rec, key_cell, Gp)
    J = np.empty((n, C))
    for b in range(n):
        if stop():
            raise HeuristicCut(f"lone-job fields ({b} of {n} objects)")
        alone = F[ent_row[b, : ent_n[b]]] if world.obj_toss[b] else Gp[b, : rec_n[world.obj_rec[b]]]
        J[b] = alone.min(axis=0)
    post_rows, n_post = lay.post_rows, lay.n_post
    pidx = np.full(len(key_cell), -1, dtype=np.int64)
    pidx[post_rows] = np.arange(n_post)
    H = np.zeros(0)
    if kind == KIND_RELAXED:
        need = np.zeros(n_post, dtype=np.int64)
        for b in range(n):
            if world.obj_toss[b]:
                need[pidx[ent_row[b, : ent_n[b]]]] |= np.int64(1) << b
        need[pidx[rec_row[rec_row >= 0]]] = -1
        n_sets = 1 << n
        H = np.zeros(n_sets * n_post)
        # chunks of about 2^20 (set, post cell, job, reaching cell) steps: a millisecond or so each
        chunk = max(1, (1 << 20) // max(1, n_post * n * R))
        post_cell = key_cell[post_rows]
        lo = 1
        while lo < n_sets - 1:
            if stop():
                kind, H = KIND_MAX_LEG, np.zeros(0)
                break
            hi = min(n_sets - 1, lo + chunk)
            relaxed_table(n, n_post, np.int64(toss_mask), F, ent_row, ent_n, rec_row, rec_n, world.obj_rec, Gp,
                           pidx, post_cell, need, H, lo, hi)
            lo = hi
    return HeuristicTables(kind, n, n_post, toss_mask, t_toss, t_pick, t_lift, F, ent_row, ent_n,
                           rec_row, rec_n, world.obj_rec, Gp, J, pidx, key_cell, H)


def kind_name(tables: HeuristicTables) -> str:
    """The name of the heuristic the tables hold (after any fallback)."""
    return {v: k for k, v in KINDS.items()}[tables.kind]


def heuristic_value(tables: HeuristicTables, state) -> float:
    """h(state) in seconds for a ``State(cell, done, carried)``."""
    return float(h_eval(*tables, np.int64(state.cell), np.int64(state.done), np.int64(state.carried)))
