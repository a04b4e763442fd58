"""Exact evaluation of a job order, and its conversion to primitive actions.

With capacity 1 every plan is an order of jobs plus, for each handling action, the cell it is done
from. For a fixed order the floor of every leg is known (the objects not yet picked block), so the
cheapest plan with that order is a layered shortest path: chain multi-source Dijkstra legs, each
starting from the arrival costs at all the cells that reach the previous item. The result is the
minimum over ALL plans doing the jobs in that order, i.e. the order's true ``t_total``.

Example::

    t, actions = evaluate_order(mdp, [2, 0, 1])
    assert abs(simulate(mdp.world, actions).t_total - t) < 1e-6
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from tidyplan.model.actions import PLACE, pick
from tidyplan.model.paths import DX, DY, dijkstra, flood
from tidyplan.model.world import World
from tidyplan.search.landmarks import LANDMARK_CELLS, landmark_fields
from tidyplan.search.order_kernels import backtrack, chain


class OrderEvaluator:
    """Exact order costs for one world (cells of travel; ``seconds`` converts).

    ``landmarks``: whether the A* legs use landmark fields (``landmarks.landmark_fields``, built at
    the first evaluation); default on floors of ``landmarks.LANDMARK_CELLS`` cells or more. The
    costs are the same either way; only the cells the legs touch change."""

    def __init__(self, world: World, landmarks: Optional[bool] = None):
        self.world = world
        w = world
        self.comp = flood(w.static_free, np.int64(w.width), np.int64(w.height), np.int64(w.start))
        self._args = (w.static_free, self.comp, w.obj_cell, w.obj_toss, w.obj_rec, w.rec_cell,
                      np.int64(w.width), np.int64(w.height), np.int64(w.reach))
        self.all_on_floor = np.ones(w.n_objects, dtype=np.bool_)
        self.n_evals = 0
        self.last_work = 0  # cells the last evaluation's legs touched (a measure of its speed)
        self.resumed_at = 0  # the position the last ``cost`` from the initial state resumed at
        self._last = None  # (order, sources before each position) of the last finite such ``cost``
        # the A* legs' landmark fields (``landmarks``): on floors of LANDMARK_CELLS cells or more by
        # default, built at the first evaluation (None: not yet)
        self.use_landmarks = w.n_cells >= LANDMARK_CELLS if landmarks is None else bool(landmarks)
        self._lm: Optional[np.ndarray] = None

    @property
    def landmarks(self) -> np.ndarray:
        """float64[C, L] landmark fields of the A* legs (``landmarks.landmark_fields``); L = 0 where
        not used (one compiled ``chain`` and landmark kernel either way)."""
        if self._lm is None:
            w = self.world
            self._lm = landmark_fields(w.static_free, self.comp, w.width, w.height, w.reach, w.rec_cell,
                                       self.use_landmarks)
        return self._lm

    # -- costs ------------------------------------------------------------------------------------
    def _run(self, order, on_floor, start, carried, record, repair, quick=False, max_work=0):
        fl = self.all_on_floor if on_floor is None else np.asarray(on_floor, dtype=np.bool_)
        st = self.world.start if start is None else int(start)
        res = chain(*self._args, fl, np.int64(st), np.int64(carried), np.asarray(order, dtype=np.int64),
                    record, repair, quick, np.int64(max_work), lm=self.landmarks)
        self.last_work = int(res[-1])
        return res[:-1]

    def cost(self, order: Sequence[int], *, on_floor: Optional[np.ndarray] = None, start: Optional[int] = None,
             carried: int = -1, max_work: int = 0) -> float:
        """Travel (cells) of the cheapest plan doing ``order``; inf if the order cannot be done. With
        ``max_work`` > 0 it gives up after touching that many cells: -1 (a budget's bounded call).
        From the initial state it resumes the last such evaluation where the orders first differ
        (``resumed``): a change late in the order costs only the legs after it."""
        self.n_evals += 1
        if on_floor is None and start is None and carried < 0:
            return self._resumed(np.asarray(order, dtype=np.int64), max_work)
        return float(self._run(order, on_floor, start, carried, False, False, max_work=max_work)[0])

    def _resumed(self, order: np.ndarray, max_work: int) -> float:
        """``cost`` from the initial state: the legs of the prefix this order shares with the last
        finite evaluation are not driven again (the floor and the robot's possible cells and costs
        before the first differing job are those the last evaluation recorded there)."""
        w = self.world
        n = len(order)
        width = (2 * w.reach + 1) ** 2 + 1
        tr_c = np.empty((n + 1, width), dtype=np.int64)
        tr_v = np.empty((n + 1, width), dtype=np.float64)
        tr_n = np.zeros(n + 1, dtype=np.int64)
        last = self._last
        p = 0
        if last is not None:
            m = min(len(last[0]), n)
            diff = np.flatnonzero(last[0][:m] != order[:m])
            p = int(diff[0]) if len(diff) else m
        if p > 0:
            tr_c[: p + 1], tr_v[: p + 1], tr_n[: p + 1] = last[1][: p + 1], last[2][: p + 1], last[3][: p + 1]
            k = int(last[3][p])
            src_c, src_v = last[1][p, :k].copy(), last[2][p, :k].copy()
            on_floor = np.ones(w.n_objects, dtype=np.bool_)
            on_floor[order[:p]] = False
        else:
            src_c, src_v = np.array([w.start], dtype=np.int64), np.zeros(1)
            on_floor = self.all_on_floor
        res = chain(*self._args, on_floor, np.int64(w.start), np.int64(-1), order[p:].copy(), False, False, False,
                    np.int64(max_work), src_c, src_v, tr_c[p:], tr_v[p:], tr_n[p:], self.landmarks)
        self.last_work = int(res[-1])
        self.resumed_at = p
        cost = float(res[0])
        if 0 <= cost < math.inf:
            self._last = (order.copy(), tr_c, tr_v, tr_n)
        return cost

    def repaired(self, order: Sequence[int]) -> tuple[float, np.ndarray]:
        """(travel cells, order) after postponing each job that cannot be done in its turn (the first
        later job that can be done goes first). Always finite on a feasible instance."""
        self.n_evals += 1
        res = self._run(order, None, None, -1, False, True)
        return float(res[0]), res[1]

    def handling(self, order: Sequence[int], carried: int = -1) -> float:
        """Handling seconds of the jobs in ``order`` (plus the place of a carried object)."""
        w = self.world
        toss = int(w.obj_toss[np.asarray(order, dtype=np.int64)].sum()) if len(order) else 0
        t = toss * w.t_toss + 2 * (len(order) - toss) * w.t_pick
        return float(t + (w.t_pick if carried >= 0 else 0.0))

    def seconds(self, order: Sequence[int]) -> float:
        """Exact ``t_total`` (seconds) of the best plan with this order, from the initial state."""
        return self.cost(order) * self.world.s_per_cell + self.world.t_handling

    # -- plans ------------------------------------------------------------------------------------
    def plan(self, order: Sequence[int], *, on_floor: Optional[np.ndarray] = None, start: Optional[int] = None,
             carried: int = -1) -> tuple[float, Optional[list[int]]]:
        """(travel cells, primitive actions) of the cheapest plan with ``order``; (inf, None) if none."""
        cost, _, actions = self._plan(order, on_floor, start, carried, False)
        return cost, actions

    def repaired_plan(self, order: Sequence[int], quick: bool = False,
                      max_work: int = 0) -> tuple[float, np.ndarray, Optional[list[int]]]:
        """(travel cells, repaired order, primitive actions) in one evaluation: ``repaired`` and
        ``plan`` together (a fallback plan on a large floor costs one pass, not two). With
        ``quick`` each leg ends at the first reaching cell it finds (A* towards the item): a valid
        plan for the order, much faster on large open floors, whose cost is at least the exact one.
        With ``max_work`` > 0 it gives up after touching that many cells: (-1, order, None).
        ``last_work`` then holds the cells touched (a measure of the evaluation's speed)."""
        self.n_evals += 1
        cost, order, actions = self._plan(order, None, None, -1, True, quick, max_work)
        if cost < 0:
            return -1.0, order, None
        if actions is None:  # pragma: no cover - cannot happen on a feasible instance
            raise AssertionError("ordering: the repaired order cannot be executed")
        return cost, order, actions

    def _plan(self, order, on_floor, start, carried, repair, quick=False, max_work=0):
        w = self.world
        order = np.asarray(order, dtype=np.int64)
        cost, order, rec_c, rec_p, leg_off, leg_ports, leg_vals, port_off, walks = self._run(
            order, on_floor, start, carried, True, repair, quick, max_work)
        if cost < 0:
            return -1.0, order, None
        if not math.isfinite(cost):
            return math.inf, order, None
        ends: list[int] = [PLACE] if carried >= 0 else []  # the action done at the end of each leg
        for j in order:
            ends.append(pick(int(j)))
            if not w.obj_toss[j]:
                ends.append(PLACE)
        if not ends:  # nothing to do: no leg to backtrack
            return 0.0, order, []
        cells, off = backtrack(w.n_cells, w.width, rec_c, rec_p, leg_off, leg_ports, leg_vals, port_off, walks,
                               len(ends))
        st = w.start if start is None else int(start)
        if len(cells) == 0 or cells[0] != st:  # pragma: no cover - a kernel bug
            raise AssertionError("ordering: backtracking did not end at the start cell")
        moves = _moves(cells, w.width)
        actions: list[int] = []
        for k, end in enumerate(ends):
            actions.extend(moves[off[k]: off[k + 1] - 1].tolist())
            actions.append(end)
        return float(cost), order, actions


_LUT = np.full(9, -1, dtype=np.int64)
for _d, (_dx, _dy) in enumerate(zip(DX, DY)):
    _LUT[(_dy + 1) * 3 + (_dx + 1)] = _d


def _moves(cells: np.ndarray, w: int) -> np.ndarray:
    """Move code from each cell to the next (-1 where two cells are not neighbours, i.e. at the
    joints between concatenated legs)."""
    dx = np.diff(cells % w)
    dy = np.diff(cells // w)
    code = _LUT[np.clip((dy + 1) * 3 + (dx + 1), 0, 8)]
    ok = (np.abs(dx) <= 1) & (np.abs(dy) <= 1)
    code[~ok] = -1
    return code


#: The key of the MDP's evaluator in ``CleanupMDP.cache`` (its world never changes).
CACHE_KEY = "order_evaluator"


def evaluator_for(mdp) -> OrderEvaluator:
    """The exact evaluator of an MDP's world, kept in ``mdp.cache`` (built once per instance)."""
    ev = mdp.cache.get(CACHE_KEY)
    if ev is None or ev.world is not mdp.world:
        ev = mdp.cache[CACHE_KEY] = OrderEvaluator(mdp.world)
    return ev


_last_world: list = [None]  # (world, evaluator) of the last ``evaluator_of_world`` call


def evaluator_of_world(world: World) -> OrderEvaluator:
    """The exact evaluator of ``world`` for callers holding a world and no MDP (the last one is
    kept, so a loop over orders of one world builds it once)."""
    last = _last_world[0]
    if last is None or last[0] is not world:
        last = _last_world[0] = (world, OrderEvaluator(world))
    return last[1]


def evaluate_order(mdp, order: Sequence[int], state=None) -> tuple[float, Optional[list[int]]]:
    """Exact seconds and primitive actions of the cheapest plan doing the jobs in ``order``.

    From the initial state (``state=None``) the seconds are the plan's ``t_total``; from a given
    ``tidyplan.model.mdp.State`` they are the cost to go (travel plus the handling still owed), with a
    carried object placed first and ``order`` listing the objects still on the floor. Returns
    ``(math.inf, None)`` when the jobs cannot be done in that order. Cheap enough for rollouts:
    legs stop as soon as the target's reaching cells are settled.
    """
    world = mdp.world
    ev = evaluator_for(mdp)
    if state is None:
        on_floor, start, carried = None, None, -1
    else:
        on_floor, start, carried = mdp.on_floor(state), int(state.cell), int(state.carried)
    travel, actions = ev.plan(order, on_floor=on_floor, start=start, carried=carried)
    if actions is None:
        return math.inf, None
    return travel * world.s_per_cell + ev.handling(order, carried), actions


def reference_cost(world: World, order: Sequence[int]) -> float:
    """The same exact cost, the slow and plain way (for tests): every leg is a full
    ``tidyplan.model.paths.dijkstra`` field whose sources are all cells with a finite arrival cost."""
    w, h, C = world.width, world.height, world.n_cells
    on_floor = np.ones(world.n_objects, dtype=np.bool_)
    arrive = np.full(C, np.inf)
    arrive[world.start] = 0.0
    dist = np.empty(C)
    parent = np.empty(C, dtype=np.int64)

    def go(target: int) -> np.ndarray:
        ent = world.enterable(on_floor)
        src = np.flatnonzero(np.isfinite(arrive))
        dijkstra(ent, w, h, src.astype(np.int64), arrive[src], dist, parent)
        out = np.full(C, np.inf)
        cells = world.reach_cells(target, ent)
        out[cells] = dist[cells]
        return out

    for j in order:
        arrive = go(int(world.obj_cell[j]))
        on_floor[j] = False
        if not world.obj_toss[j]:
            arrive = go(int(world.rec_cell[world.obj_rec[j]]))
    return float(arrive.min())
