"""Wall-aware object-to-object legs for the search's model: landmark bounds (ALT) raise the
entries the static model only bounds by octile distance.

The static port model is exact for the legs to each object's ``k_near`` nearest objects and keeps
``max(octile, frontier)`` for the rest: a wall between two objects is invisible there. The search
then prefers exactly those legs (every exact leg round a wall costs its detour, a bound through the
wall does not), and its best order is worse on the real floor than one searched on plain octile
distances: on 400x400/1000 (seed 1) the port search's best order after 8000 iterations priced
164.5k cells on the model and 167.9k exactly (63 legs through a wall, 3.4k cells), the octile
search's 167.1k. Every landmark field ``F`` (``landmarks.landmark_fields``: static distances from
a receptacle's ports or a far cell) gives ``|F(x) - F(y)| <=`` the static distance from ``x`` to
``y``, so raising an entry to the largest such difference keeps every entry a lower bound of its
real leg (the model stays the base of a certified bound, and the bound gets tighter), while the
legs through a wall get most of their detour: after it the same search reached 166.0k exactly, and
the model priced its orders within 0.1-0.2% of their quick-leg plans.
"""

from __future__ import annotations

import numba as nb
import numpy as np

#: CPU seconds per (entry x landmark) of the pass, with a margin (measured 3.7e-10 on
#: 400x400/1000: 1000^2 x 8^2 entries x 8 landmarks in 0.19 s CPU, 2-core dev machine, loaded).
S_PER_ENTRY_LANDMARK = 6e-10


@nb.njit(cache=True)
def raise_legs(OO, EX, ports, n_ports, lm, comp) -> int:
    """Raise each entry ``OO[i, j, a, b]`` not flagged in ``EX`` (an empty ``EX``: every entry) to
    ``max_l |lm[port a of i, l] - lm[port b of j, l]|`` where that is larger; ports outside ``comp``
    (no field reaches them) are left alone. Returns the number of entries raised. The difference is
    symmetric, so a symmetric ``OO`` stays symmetric."""
    n = OO.shape[0]
    P = OO.shape[2]
    L = lm.shape[1]
    if L == 0 or n == 0:
        return 0
    use_ex = EX.shape[0] == n
    V = np.zeros((n, P, L))
    ok = np.zeros((n, P), dtype=np.bool_)
    for i in range(n):
        for a in range(n_ports[i]):
            c = ports[i, a]
            if c >= 0 and comp[c]:
                ok[i, a] = True
                for k in range(L):
                    V[i, a, k] = lm[c, k]
    raised = 0
    for i in range(n):
        for j in range(n):
            for a in range(n_ports[i]):
                if not ok[i, a]:
                    continue
                for b in range(n_ports[j]):
                    if not ok[j, b] or (use_ex and EX[i, j, a, b]):
                        continue
                    v = OO[i, j, a, b]
                    m = v
                    for k in range(L):
                        d = V[i, a, k] - V[j, b, k]
                        if d < 0.0:
                            d = -d
                        if d > m:
                            m = d
                    if m > v:
                        OO[i, j, a, b] = m
                        raised += 1
    return raised


def tighten_s(model, n_landmarks: int) -> float:
    """CPU seconds ``tighten`` should take on ``model`` with ``n_landmarks`` fields."""
    n, P = model.obj_ports.shape
    return S_PER_ENTRY_LANDMARK * float(n) * n * P * P * n_landmarks


def tighten(model, lm: np.ndarray, comp: np.ndarray) -> int:
    """Raise ``model``'s object-to-object entries in place with the landmark fields ``lm``
    (float64[C, L], ``OrderEvaluator.landmarks``; L = 0 does nothing): the exact entries
    (``model.OO_exact``) are kept, every other one becomes the largest landmark bound where that is
    larger. Returns the number of entries raised."""
    ex = model.OO_exact if model.OO_exact is not None else np.zeros((0, 0, 0, 0), dtype=np.bool_)
    return int(raise_legs(model.OO, ex, model.obj_ports, model.obj_np, np.ascontiguousarray(lm),
                          np.asarray(comp, dtype=np.bool_)))
