"""The smallest leaf model of the search engine (``tidyplan.search.tree``): a multi-armed bandit.

Arm ``a`` costs ``mean[a]`` plus uniform noise in [-spread, spread], sampled at every pull; one
iteration pulls one arm below the root. It is the template for a new leaf model (a ``NamedTuple``
of the model's arrays, jitted hooks, ``leaf_model`` to register them) and what
``tests/test_search_tree.py`` runs on the engine. Leaf models live in importable modules: the
engine's numba cache records the model classes it was compiled for and imports them when it loads.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from tidyplan.model.rng import rng_next
from tidyplan.search.tree import leaf_model, set_candidates


class Bandit(NamedTuple):
    """Arm means, the noise's half-width, and a splitmix64 state (``rng[0]``)."""

    mean: np.ndarray
    spread: float
    rng: np.ndarray


@nb.njit(cache=True)
def _terminal(M, T, v, d):
    return d >= 1  # one pull per iteration


@nb.njit(cache=True)
def _init(M, T, v):
    set_candidates(T, v, np.arange(len(M.mean)), len(M.mean))


@nb.njit(cache=True)
def _pull(M, T, u, d):
    return M.mean[T.action[u]] + M.spread * (2.0 * rng_next(M.rng) - 1.0)


@nb.njit(cache=True)
def _leaf(M, T, v, d):
    return 0.0


leaf_model(Bandit, is_terminal=_terminal, init_node=_init, step=_pull, leaf_value=_leaf)


def bandit(mean, spread: float = 1.0, seed: int = 0) -> Bandit:
    """A bandit with the given arm means."""
    return Bandit(np.asarray(mean, dtype=np.float64), float(spread), np.array([int(seed) + 1], dtype=np.uint64))
