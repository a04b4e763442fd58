"""The one jitted random stream of the search kernels: splitmix64 on a one-element uint64 array.

Numba kernels (MCTS rollouts, belief particles) draw from it instead of NumPy's generators so a
seed gives the same stream in and out of compiled code, and the state is a plain array a tree or
a leaf model can carry.
"""

import numba as nb
import numpy as np


@nb.njit(cache=True)
def rng_next(rng):
    """splitmix64 step on ``rng[0]``; returns a uniform float in [0, 1)."""
    z = rng[0] + np.uint64(0x9E3779B97F4A7C15)
    rng[0] = z
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)) * (1.0 / 9007199254740992.0)
