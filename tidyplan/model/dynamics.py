"""Stochastic dynamics (scenario field ``dynamics:``): slips, failed grasps and missed tosses.

All probabilities default to 0, which is the deterministic model of docs/model.md exactly.

- ``slip``: a move ends, with this probability, in the cell of a uniformly chosen *other* legal
  move (if there is none, the intended move happens); it costs the time of the move made.
- ``grasp_fail``: a ``pick`` (of a toss or a place object) takes its time, but with this
  probability the object stays on the floor.
- ``toss_miss``: a toss that was grasped takes its time, but with this probability the object
  lands on a uniformly chosen free cell within Chebyshev distance 2 of its receptacle from which
  it can still be done (a cell the robot can reach is within reach of it, on the floor as it is)
  and stays a toss object there; if there is no such cell it stays where it was (the robot
  reached it there), so noise never strands an object.

Random-number contract: an episode draws from one generator (``numpy.random.default_rng``), and
every action consumes exactly two uniforms ``u1, u2`` from it, in order, whatever the action and
whether or not noise applies. So the k-th action of every planner sees the same pair, and two
planners run on the same seed face the same outcome stream (common random numbers).
``u1`` decides whether noise happens, ``u2`` which alternative (see ``sample_step``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from tidyplan.model.mdp import step_inline
from tidyplan.model.paths import DX, DY, flood

MISS_RADIUS = 2


@dataclass(frozen=True)
class Dynamics:
    """Outcome probabilities; all zero = deterministic."""

    slip: float = 0.0
    grasp_fail: float = 0.0
    toss_miss: float = 0.0

    @property
    def deterministic(self) -> bool:
        return self.slip == 0 and self.grasp_fail == 0 and self.toss_miss == 0

    def as_array(self) -> np.ndarray:
        return np.array([self.slip, self.grasp_fail, self.toss_miss], dtype=np.float64)


DETERMINISTIC = Dynamics()


@nb.njit(cache=True)
def landing_cells(free, w, h, rec_cell, robot):
    """Free cells within Chebyshev distance 2 of a receptacle (not the robot's), ascending."""
    rx = rec_cell % w
    ry = rec_cell // w
    out = np.empty((2 * MISS_RADIUS + 1) ** 2, dtype=np.int64)
    k = 0
    for y in range(max(0, ry - MISS_RADIUS), min(h, ry + MISS_RADIUS + 1)):
        for x in range(max(0, rx - MISS_RADIUS), min(w, rx + MISS_RADIUS + 1)):
            c = y * w + x
            if free[c] and c != robot:
                out[k] = c
                k += 1
    return out[:k]


@nb.njit(cache=True)
def doable_cells(free, w, h, reach, robot, cands):
    """bool[len(cands)]: could an object on each of ``cands`` still be done, i.e. is a cell other
    than it, within Chebyshev ``reach``, reachable from ``robot`` on ``free`` (``paths.flood``)?
    An object on a reachable candidate blocks it, but the cell the robot would enter it from
    reaches it, so the floor as it is decides both kinds of candidate."""
    ok = np.zeros(len(cands), dtype=np.bool_)
    if len(cands) == 0:
        return ok
    comp = flood(free, w, h, robot)
    for j in range(len(cands)):
        cx = cands[j] % w
        cy = cands[j] // w
        for y in range(max(0, cy - reach), min(h - 1, cy + reach) + 1):
            for x in range(max(0, cx - reach), min(w - 1, cx + reach) + 1):
                if comp[y * w + x] and y * w + x != cands[j]:
                    ok[j] = True
    return ok


@nb.njit(cache=True)
def doable_landing_cells(free, w, h, reach, rec_cell, robot):
    """``landing_cells`` from which the object could still be done (``doable_cells``): where a
    missed toss may land."""
    land = landing_cells(free, w, h, rec_cell, robot)
    return land[doable_cells(free, w, h, reach, robot, land)]


@nb.njit(cache=True)
def sample_step(free, obj_cell, obj_toss, obj_rec, rec_cell, status, w, h, reach, s_per_cell, t_toss, t_pick,
                dyn, cell, carried, a, u1, u2):
    """Apply intended action ``a`` with noise decided by ``(u1, u2)``; mutates ``free``,
    ``status`` (0 floor, 1 carried, 2 done) and ``obj_cell`` in place.

    The intended outcome, its legality and the other legal moves of a slip are the MDP's
    ``step_kernel`` (inlined) on the episode's floor (live grid ``free``, per-object ``status``);
    only the noise is decided here. Returns (cell, carried, seconds, deviated, code): ``deviated`` is true
    when the outcome differs from the intended one; ``code`` > 0 marks an illegal intended action
    (nothing changed; the simulator's reason code).
    """
    slip, grasp_fail, toss_miss = dyn[0], dyn[1], dyn[2]
    t, _, _, sec = step_inline(free, None, obj_cell, obj_toss, obj_rec, rec_cell, w, h, reach, s_per_cell, t_toss,
                               t_pick, cell, status, carried, a)
    if sec < 0.0:
        return cell, carried, 0.0, False, int(-sec)
    if a < 8:
        if u1 < slip:
            legal = 0  # bit d: move d (not a) is legal
            n_other = 0
            for d in range(8):
                if d != a and step_inline(free, None, obj_cell, obj_toss, obj_rec, rec_cell, w, h, reach, s_per_cell,
                                          t_toss, t_pick, cell, status, carried, d)[3] >= 0.0:
                    legal |= 1 << d
                    n_other += 1
            if n_other > 0:
                pick_k = min(int(u2 * n_other), n_other - 1)
                for d in range(8):
                    if (legal >> d) & 1:
                        if pick_k == 0:
                            t2, _, _, sec2 = step_inline(free, None, obj_cell, obj_toss, obj_rec, rec_cell, w, h,
                                                         reach, s_per_cell, t_toss, t_pick, cell, status, carried, d)
                            return t2, carried, sec2, True, 0
                        pick_k -= 1
        return t, carried, sec, False, 0
    if a == 8:
        status[carried] = 2
        return cell, -1, sec, False, 0
    i = a - 9
    if u1 < grasp_fail:
        return cell, carried, sec, True, 0
    oc = obj_cell[i]
    free[oc] = True
    if not obj_toss[i]:
        status[i] = 1
        return cell, i, sec, False, 0
    if toss_miss > 0 and (u1 - grasp_fail) / (1.0 - grasp_fail) < toss_miss:
        land = doable_landing_cells(free, w, h, reach, rec_cell[obj_rec[i]], cell)
        if len(land) > 0:
            nc = land[min(int(u2 * len(land)), len(land) - 1)]
            obj_cell[i] = nc
            free[nc] = False
            return cell, carried, sec, True, 0
        free[oc] = False  # nowhere it could still be done: it stays where it was (the robot reached it there)
        return cell, carried, sec, True, 0
    status[i] = 2
    return cell, carried, sec, False, 0


def outcomes(mdp, s, a: int) -> list[tuple[float, object, float]]:
    """The exact outcome distribution of action ``a`` in state ``s``: [(probability, state, seconds)].

    Covers ``slip`` and ``grasp_fail``; a state of (cell, done, carried) cannot express a relocated
    object (a missed toss lands on one of ``doable_landing_cells``), so ``toss_miss > 0`` raises
    ValueError (exact planners refuse such scenarios).
    Illegal actions raise ValueError.
    """
    dyn = mdp.dynamics
    if dyn.toss_miss > 0:
        raise ValueError("toss_miss moves objects, which the (cell, done, carried) state cannot express")
    nxt, sec = mdp.step(s, a)  # raises on illegal
    if a < 8:
        if dyn.slip == 0:
            return [(1.0, nxt, sec)]
        others = [d for d in mdp.legal_actions(s) if d < 8 and d != a]
        if not others:
            return [(1.0, nxt, sec)]
        out = [(1.0 - dyn.slip, nxt, sec)]
        for d in others:
            s2, sec2 = mdp.step(s, int(d))
            out.append((dyn.slip / len(others), s2, sec2))
        return out
    if a >= 9 and dyn.grasp_fail > 0:
        return [(1.0 - dyn.grasp_fail, nxt, sec), (dyn.grasp_fail, s, sec)]
    return [(1.0, nxt, sec)]


__all__ = ["Dynamics", "DETERMINISTIC", "outcomes", "sample_step", "landing_cells", "doable_cells",
           "doable_landing_cells", "DX", "DY"]
