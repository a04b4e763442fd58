"""The exact belief DP behind ``po_vi``: optimal expected seconds under SPEC 8's prior.

With deterministic sight and dynamics the belief is a function of the robot's cell, the seen
candidate cells ``S`` (a bitmask) and the known objects (cell, kind, status): the unseen objects
lie uniformly on distinct unseen candidate cells. Every policy's trajectory splits into *macros*
that lose nothing: drive through *quiet* cells (whose sight shows no unseen candidate cell) to
either (a) the first cell that shows one (then the observation branches), or (b) a cell from
which a pick or a place is done. Each macro grows ``S`` or advances an object's status, so the
states form a DAG and a memoised recursion over it is exact (``BeliefDP.value``).

Feasibility: the generator redraws infeasible layouts, so the prior is conditioned on the
layout being feasible (SPEC 5). Toss-only layouts on candidate cells always are (the object met
first on a path from the start can be tossed, and so on); with place objects the infeasible
layouts are enumerated once (``_infeasible``) and every outcome's probability is the ratio of
feasible consistent layouts: all of them (a closed count) less the infeasible ones that agree.

Kinds: the unseen objects are ``n_toss`` toss objects and the rest place objects, each place
object's receptacle uniform over the receptacles: the random generator's rule
(tidyplan.model.instances). ``po_vi`` assumes that prior; a truth drawn otherwise is still
judged on the truth.
"""

from __future__ import annotations

from math import comb
from typing import Optional

import numpy as np

from tidyplan.errors import PlannerRefusedError
from tidyplan.model.belief import reachable_support
from tidyplan.model.observe import Observe, map_sight
from tidyplan.model.paths import DX, DY, MOVE_LEN, reachable_mask
from tidyplan.model.world import World
from tidyplan.planners.po_vi.field import quiet_field_kernel, warm_quiet_field

#: States the DP may memoise before it refuses (each holds a key, a value and a decision).
MAX_STATES = 2_000_000
#: Bytes per memoised state (the key tuple, the float, the decision tuple, the dict slot).
STATE_BYTES = 400
#: Most quiet fields kept (each two lists of the floor's cells and a small dict).
MAX_FIELDS = 100_000
#: Most layouts with place objects checked for feasibility (once per map) before the DP refuses.
MAX_FEASIBILITY_CHECKS = 20_000
#: Most objects the DP takes (outcomes per observation grow like cells^objects).
MAX_OBJECTS = 4
SUGGEST = "use a smaller home (fewer candidate cells), fewer objects or a larger sight radius, or 'pomcp'"
#: Two decisions whose values differ by at most this are a tie (the first listed wins: place or
#: pick before moves, lower cells first).
TIE = 1e-9


class BeliefDP:
    """The belief DP of one map: ``value(cell, seen_bits, known)`` is the optimal expected seconds
    to go (``known``: the canonical tuple of ``(cell, toss, receptacle or -1, status)``), and
    ``decision(...)`` the macro that attains it. ``root_value()`` is the optimum before the
    start's sight: the expectation over every layout of the prior."""

    def __init__(self, map_world: World, observe: Observe, n_objects: int, n_toss: int,
                 max_states: int = MAX_STATES, name: str = "po_vi"):
        m = map_world
        self.name = name
        warm_quiet_field()  # before any refusal: the warm-up's floors are refused
        if not observe.count_known:
            raise PlannerRefusedError(f"{name}: needs observe.count_known: true (SPEC 8 gives no prior over the "
                                      f"count otherwise); use 'pomcp' or 'frontier'")
        if not 0 <= n_toss <= n_objects:
            raise PlannerRefusedError(f"{name}: toss={n_toss} is outside 0..{n_objects} (the object count)")
        self.w, self.h, self.C = m.width, m.height, m.n_cells
        self.free = np.asarray(m.static_free, dtype=np.bool_)
        self.start, self.reach = int(m.start), int(m.reach)
        self.spc, self.t_toss, self.t_pick = float(m.s_per_cell), float(m.t_toss), float(m.t_pick)
        self.rec_cell = [int(c) for c in m.rec_cell]
        self.n, self.n_toss, self.max_states = int(n_objects), int(n_toss), int(max_states)
        self.cand = reachable_support(self.free, self.w, self.h, self.start, self.reach)
        cand_cells = np.flatnonzero(self.cand)
        self.bit_of = {int(c): k for k, c in enumerate(cand_cells)}
        self.cell_of_bit = [int(c) for c in cand_cells]
        self.N = len(cand_cells)
        table, _ = map_sight(self.free, self.w, self.h, self.start, observe, self.reach)
        self.stand = reachable_mask(self.free, self.w, self.h, self.start)
        self.sight = [0] * self.C
        for c in np.flatnonzero(self.stand):
            bits = 0
            for s in table.cells(int(c)):
                k = self.bit_of.get(int(s))
                if k is not None:
                    bits |= 1 << k
            self.sight[int(c)] = bits
        self.near = [self._within_reach(c) for c in range(self.C)]
        self.adj = self._adjacency()
        self.adj_np = self._adjacency_arrays()
        self.sight_np = np.array(self.sight, dtype=np.int64)
        self.all_bits = (1 << self.N) - 1
        self.memo: dict = {}
        self.looks: dict = {}
        self._fields: dict = {}  # quiet fields by (cell, seen or -1, blocked cells): quiet_field
        self._check_size()
        self.infeasible = self._infeasible(m)

    # -- size --------------------------------------------------------------------------------
    def knowledge_states(self) -> int:
        """An estimate of the DP's states: stand cells x the layouts of the known objects (seen
        sets multiply it; most such layouts are reached only with some cells)."""
        n_stand = int(self.stand.sum())
        n_rec = max(1, len(self.rec_cell))
        kinds = (1 if self.n_toss else 0) + (n_rec if self.n > self.n_toss else 0)
        lay = sum(comb(self.N, j) * kinds ** j for j in range(self.n + 1))
        return n_stand * lay

    def _check_size(self) -> None:
        if self.n > MAX_OBJECTS:
            raise PlannerRefusedError(f"{self.name}: {self.n} objects; the belief DP takes at most {MAX_OBJECTS} "
                                      f"(its outcomes grow like cells^objects); {SUGGEST}")
        if self.N > 62:
            raise PlannerRefusedError(f"{self.name}: {self.N} candidate cells; the belief DP keeps the seen cells "
                                      f"as one 62-bit mask; {SUGGEST}")
        est = self.knowledge_states()
        if est > self.max_states:
            raise PlannerRefusedError(self._too_big(f"about {est:,}"))

    def _too_big(self, states: str) -> str:
        return (f"{self.name}: the belief DP needs {states} states ({self.N} candidate cells, {self.n} objects; about "
                f"{STATE_BYTES} bytes each), over max_states={self.max_states:,}; {SUGGEST}")

    def _infeasible(self, m: World) -> list:
        """The infeasible layouts of the prior, each a tuple of (cell, toss, receptacle or -1)."""
        from dataclasses import replace
        from itertools import combinations, product

        from tidyplan.model.scenario import ObjectSpec
        from tidyplan.model.world import feasibility_report

        n_place = self.n - self.n_toss
        if n_place == 0:
            return []
        sc, w = m.scenario, self.w
        recs = list(sc.receptacles)
        n_lay = comb(self.N, self.n_toss) * comb(self.N - self.n_toss, n_place) * len(recs) ** n_place
        if n_lay > MAX_FEASIBILITY_CHECKS:
            raise PlannerRefusedError(f"{self.name}: {n_lay:,} layouts with place objects to check for feasibility, "
                                      f"over {MAX_FEASIBILITY_CHECKS:,}; {SUGGEST}")
        cells = self.cell_of_bit
        out = []
        for tc in combinations(cells, self.n_toss):
            rest = [c for c in cells if c not in tc]
            for pc in combinations(rest, n_place):
                for rr in product(range(len(recs)), repeat=n_place):
                    objs = [ObjectSpec((c % w, c // w), "toss", recs[0][0]) for c in tc]
                    objs += [ObjectSpec((c % w, c // w), "place", recs[r][0]) for c, r in zip(pc, rr)]
                    never, _ = feasibility_report(World.from_scenario(replace(sc, objects=tuple(objs))))
                    if never:
                        out.append(tuple(sorted([(c, True, -1) for c in tc] + [(c, False, r) for c, r in zip(pc, rr)])))
        return out

    def consistent(self, seen: int, known: tuple) -> int:
        """How many feasible layouts of the prior agree with ``seen`` and the ``known`` objects."""
        toss_known = sum(1 for o in known if o[1])
        t, p = self.n_toss - toss_known, self.n - len(known) - (self.n_toss - toss_known)
        U = self.N - seen.bit_count()
        if t < 0 or p < 0 or U < t + p:
            return 0
        n_rec = len(self.rec_cell)
        total = comb(U, t) * comb(U - t, p) * n_rec ** p
        if self.infeasible:
            mine = {o[:3] for o in known}
            for lay in self.infeasible:
                if all((o in mine) if seen >> self.bit_of[o[0]] & 1 else True for o in lay) and \
                        all(o in lay for o in mine):
                    total -= 1
        return total

    # -- geometry ------------------------------------------------------------------------------
    def _within_reach(self, target: int) -> list[int]:
        """Stand cells within Chebyshev ``reach`` of ``target`` (ascending)."""
        tx, ty, r = target % self.w, target // self.w, self.reach
        out = []
        for y in range(max(0, ty - r), min(self.h - 1, ty + r) + 1):
            for x in range(max(0, tx - r), min(self.w - 1, tx + r) + 1):
                c = y * self.w + x
                if c != target and self.stand[c]:
                    out.append(c)
        return out

    def _adjacency(self) -> list:
        """Per cell the moves legal on the static map: (target, length, cells that must be free)."""
        out = []
        for c in range(self.C):
            row = []
            if self.stand[c]:
                x, y = c % self.w, c // self.w
                for d in range(8):
                    nx, ny = x + int(DX[d]), y + int(DY[d])
                    if not (0 <= nx < self.w and 0 <= ny < self.h) or not self.free[ny * self.w + nx]:
                        continue
                    need = (ny * self.w + nx,)
                    if DX[d] != 0 and DY[d] != 0:
                        if not (self.free[y * self.w + nx] and self.free[ny * self.w + x]):
                            continue
                        need += (y * self.w + nx, ny * self.w + x)
                    row.append((ny * self.w + nx, float(MOVE_LEN[d]), need))
            out.append(row)
        return out

    def _adjacency_arrays(self) -> tuple:
        """``adj`` as the arrays of ``quiet_field_kernel``: targets, lengths, cells that must be
        free (-1 padded) and the count per cell."""
        n = np.array([len(row) for row in self.adj], dtype=np.int64)
        to = np.full((self.C, 8), -1, np.int64)
        ln = np.zeros((self.C, 8))
        need = np.full((self.C, 8, 3), -1, np.int64)
        for c, row in enumerate(self.adj):
            for j, (v, length, cells) in enumerate(row):
                to[c, j], ln[c, j] = v, length
                need[c, j, :len(cells)] = cells
        return to, ln, need, n

    def quiet_field(self, c: int, seen: int, known: tuple):
        """Dijkstra from ``c`` through quiet cells: per cell its distance (list, inf where not
        reached) and parent (list, -1), and a dict of each cell that first shows an unseen
        candidate cell to (its least cost, the quiet cell it is entered from). Known objects on
        the floor block (unseen cells are never entered: sight covers reach). The numba
        ``quiet_field_kernel`` does the search; fields are memoised by (cell, seen mask while
        objects are unseen, blocked cells), at most ``MAX_FIELDS``. The edge dict is ascending."""
        blocked = tuple(sorted(o[0] for o in known if o[3] == 0))
        hunting = self.n - len(known) > 0
        key = (c, seen if hunting else -1, blocked)
        hit = self._fields.get(key)
        if hit is not None:
            return hit
        b = blocked + (-1,) * (MAX_OBJECTS - len(blocked))
        dist, parent, cells, edge_d, edge_q = quiet_field_kernel(
            c, self.sight_np, ~seen & self.all_bits, hunting, b[0], b[1], b[2], b[3], *self.adj_np)
        out = (dist.tolist(), parent.tolist(), dict(zip(cells.tolist(), zip(edge_d.tolist(), edge_q.tolist()))))
        if len(self._fields) >= MAX_FIELDS:
            self._fields.clear()
        self._fields[key] = out
        return out

    # -- the recursion -------------------------------------------------------------------------
    def value(self, c: int, seen: int, known: tuple) -> float:
        return self._solve(c, seen, known)[0]

    def decision(self, c: int, seen: int, known: tuple):
        """The optimal macro: ('place', cell) | ('pick', object cell, cell) | ('look', cell) | None."""
        return self._solve(c, seen, known)[1]

    def _solve(self, c: int, seen: int, known: tuple):
        m = self.n - len(known)
        key = (c, seen if m else 0, known)
        hit = self.memo.get(key)
        if hit is not None:
            return hit
        if m == 0 and all(st == 2 for *_, st in known):
            self.memo[key] = out = (0.0, None)
            return out
        if len(self.memo) >= self.max_states:
            raise PlannerRefusedError(self._too_big(f"more than {self.max_states:,}"))
        dist, _parent, edge = self.quiet_field(c, seen, known)
        inf = np.inf
        best, arg = inf, None
        carried = [k for k, o in enumerate(known) if o[3] == 1]
        if carried:
            k = carried[0]
            rec = self.rec_cell[known[k][2]]
            nxt = _with_status(known, k, 2)
            for r in self.near[rec]:
                if dist[r] < inf:
                    v = dist[r] * self.spc + self.t_pick + self._solve(r, seen, nxt)[0]
                    if v < best - TIE:
                        best, arg = v, ("place", r)
        else:
            for k, (cell, toss, _rec, st) in enumerate(known):
                if st != 0:
                    continue
                nxt = _with_status(known, k, 2 if toss else 1)
                cost = self.t_toss if toss else self.t_pick
                for r in self.near[cell]:
                    if dist[r] < inf:
                        v = dist[r] * self.spc + cost + self._solve(r, seen, nxt)[0]
                        if v < best - TIE:
                            best, arg = v, ("pick", cell, r)
        if m:
            rest = self.handling_left(known)  # every look still leaves this much handling: a bound
            for e in edge:  # ascending cells
                d, _q = edge[e]
                v = d * self.spc
                if v + rest >= best - TIE:
                    continue
                v += self.look(e, seen, known)
                if v < best - TIE:
                    best, arg = v, ("look", e)
        self.memo[key] = out = (best, arg)
        return out

    def handling_left(self, known: tuple) -> float:
        """Seconds of handling no policy can avoid from here (a lower bound of the value)."""
        toss_known = sum(1 for o in known if o[1])
        m = self.n - len(known)
        t = self.n_toss - toss_known
        out = t * self.t_toss + (m - t) * 2 * self.t_pick
        for _cell, toss, _rec, st in known:
            if st == 0:
                out += self.t_toss if toss else 2 * self.t_pick
            elif st == 1:
                out += self.t_pick
        return out

    def look(self, e: int, seen: int, known: tuple) -> float:
        """Expected seconds to go on arriving at ``e`` (its sight shown): over every outcome."""
        key = (e, seen, known)
        v = self.looks.get(key)
        if v is None:
            v = self.looks[key] = sum(p * self._solve(e, s2, k2)[0] for p, s2, k2 in self.outcomes(e, seen, known))
        return v

    def outcomes(self, e: int, seen: int, known: tuple):
        """(probability, seen, known) of each observation at cell ``e`` that a feasible layout
        allows: which new candidate cells hold objects, and their kinds."""
        new = self.sight[e] & ~seen
        s2 = seen | new
        m = self.n - len(known)
        if not new or not m:
            return [(1.0, s2, known)]
        toss_known = sum(1 for o in known if o[1])
        t, p = self.n_toss - toss_known, m - (self.n_toss - toss_known)
        cells = [self.cell_of_bit[k] for k in range(self.N) if new >> k & 1]
        n_rec = len(self.rec_cell)
        now = self.consistent(seen, known)
        out = []

        def rec(i: int, a: int, b: int, chosen: list):
            if i == len(cells):
                k2 = tuple(sorted(known + tuple(chosen)))
                ways = self.consistent(s2, k2)
                if ways > 0:
                    out.append((ways / now, s2, k2))
                return
            rec(i + 1, a, b, chosen)
            if a + b < m:
                if a < t:
                    rec(i + 1, a + 1, b, chosen + [(cells[i], True, -1, 0)])
                if b < p:
                    for r in range(n_rec):
                        rec(i + 1, a, b + 1, chosen + [(cells[i], False, r, 0)])

        rec(0, 0, 0, [])
        return out

    def root_value(self) -> float:
        """The Bayes-optimal expected t_total before anything is seen (the start's sight included)."""
        return self.look(self.start, 0, ())

    def seen_bits(self, seen_mask: np.ndarray) -> int:
        bits = 0
        for c in np.flatnonzero(np.asarray(seen_mask) & self.cand):
            bits |= 1 << self.bit_of[int(c)]
        return bits


def _with_status(known: tuple, k: int, st: int) -> tuple:
    cell, toss, rec, _ = known[k]
    return known[:k] + ((cell, toss, rec, st),) + known[k + 1:]


def known_key(objects: list, status) -> tuple:
    """The DP's canonical tuple of a view's known objects (``KnownObject`` list and statuses)."""
    return tuple(sorted((int(o.cell), bool(o.toss), -1 if o.toss else int(o.receptacle), int(s))
                        for o, s in zip(objects, status)))


__all__ = ["BeliefDP", "known_key", "MAX_STATES", "STATE_BYTES"]
