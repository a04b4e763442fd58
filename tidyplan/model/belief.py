"""A particle belief over the objects not yet seen (SPEC section 8's prior, sampled exactly).

A particle is one full layout of the unseen objects consistent with every observation so far:
each unseen object on a distinct cell of the *support*, the cells not yet seen that are neither
an obstacle, a receptacle nor the start (SPEC 8's prior) and from which the object could be
reached on the object-free map (every instance is feasible, so an object never lies where no
cell within reach can be stood on: conditioning on that is knowledge, not a guess). Given the
seen mask the prior restricted to the support is uniform over sets of distinct cells, so a
particle is drawn exactly (a partial Fisher-Yates shuffle of the support); no rejection, no
reinvigoration, no particle deprivation.

What a particle's objects are (SPEC 8 says nothing): with ``count_known`` the number of unseen
objects is ``n_objects - n_known``; without it, the seen area's density (known objects per seen
support cell) times the unseen support, rounded (an assumption, named in docs/observability.md).
Each unseen object is a ``toss`` object with the Laplace estimate ``(tosses known + 1) / (known +
2)`` and has a receptacle drawn uniformly (the random generator's rule; an instance file that
assigns receptacles otherwise is still judged on the truth).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numba as nb
import numpy as np

from tidyplan.model.paths import reachable_mask
from tidyplan.model.rng import rng_next




@nb.njit(cache=True)
def sample_layout(pool, u, p_toss, n_rec, rng, cells, toss, rec):
    """Draw one particle into ``cells/toss/rec[:u]``: ``u`` distinct cells of ``pool`` uniformly
    (partial Fisher-Yates; ``pool`` is permuted in place, which keeps every later draw uniform),
    toss with probability ``p_toss``, receptacle uniform over ``n_rec``."""
    P = len(pool)
    for i in range(u):
        j = i + int(rng_next(rng) * (P - i))
        if j >= P:
            j = P - 1
        t = pool[i]
        pool[i] = pool[j]
        pool[j] = t
        cells[i] = pool[i]
        toss[i] = rng_next(rng) < p_toss
        r = int(rng_next(rng) * n_rec)
        rec[i] = r if r < n_rec else n_rec - 1


def reachable_support(static_free: np.ndarray, width: int, height: int, start: int, reach: int) -> np.ndarray:
    """bool[C]: cells an object may lie on a priori: not blocked, not the start, and reached
    (Chebyshev ``reach``) from a cell reachable from the start on the object-free map."""
    stand = reachable_mask(np.asarray(static_free, dtype=np.bool_), width, height, int(start))
    g = stand.reshape(height, width)
    near = np.zeros_like(g)
    for dy in range(-reach, reach + 1):
        for dx in range(-reach, reach + 1):
            src = g[max(0, -dy):height - max(0, dy), max(0, -dx):width - max(0, dx)]
            near[max(0, dy):height - max(0, -dy), max(0, dx):width - max(0, -dx)] |= src
    out = near.ravel() & np.asarray(static_free, dtype=np.bool_)
    out[int(start)] = False
    return out


@dataclass
class ParticleBelief:
    """The belief over the unseen objects given the seen mask and the known objects.

    ``support``: cells an unseen object may be on; ``n_unseen``: how many objects are assumed
    unseen; ``p_toss``, ``n_rec``: the primitive and receptacle prior. ``sample(rng)`` draws one
    particle (cells, toss, receptacle arrays of length ``n_unseen``)."""

    support: np.ndarray
    n_unseen: int
    p_toss: float
    n_rec: int

    @classmethod
    def from_view(cls, prior_support: np.ndarray, seen: np.ndarray, known: list, n_objects: Optional[int],
                  n_rec: int) -> "ParticleBelief":
        """The belief after the observations in ``seen`` (``known``: the ``KnownObject`` list)."""
        support = np.asarray(prior_support, dtype=np.bool_) & ~np.asarray(seen, dtype=np.bool_)
        nk = len(known)
        if n_objects is not None:
            u = int(n_objects) - nk
        else:
            seen_support = int((np.asarray(prior_support) & np.asarray(seen)).sum())
            u = int(round(nk * int(support.sum()) / seen_support)) if seen_support else 0
        u = max(0, min(u, int(support.sum())))
        tosses = sum(1 for o in known if o.toss)
        return cls(support, u, (tosses + 1.0) / (nk + 2.0), int(n_rec))

    @property
    def pool(self) -> np.ndarray:
        return np.flatnonzero(self.support).astype(np.int64)

    def sample(self, rng: np.random.Generator, pool: Optional[np.ndarray] = None):
        """One particle: (cells int64[u], toss bool[u], receptacle int64[u])."""
        pool = self.pool if pool is None else pool
        state = np.array([int(rng.integers(1, 2**63 - 1))], dtype=np.uint64)
        u = self.n_unseen
        cells, toss, rec = np.empty(u, np.int64), np.empty(u, np.bool_), np.empty(u, np.int64)
        sample_layout(pool, u, self.p_toss, self.n_rec, state, cells, toss, rec)
        return cells, toss, rec


__all__ = ["ParticleBelief", "sample_layout", "reachable_support", "rng_next"]
