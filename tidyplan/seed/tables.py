"""Transition and reward tables of the seed MDP (SEED-COMPAT sections 4.2 and 4.3).

The MDP is deterministic, so one table of next-state indices and one of rewards, each of shape
(states, 8 moves), describe it completely.  Both are built once per scene by a jitted kernel.

State index: ``status * P + pos`` with ``pos = y * (N+1) + x`` and ``P = (N+1)^2``.
Moves, in the seed's order: n, ne, e, se, s, sw, w, nw.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from tidyplan.seed.scene import SeedScene, corners
from tidyplan.seed.states import StatusSpace, enumerate_statuses

#: Move names and offsets in the seed's order (n = +y, e = +x).
MOVE_NAMES: tuple[str, ...] = ("n", "ne", "e", "se", "s", "sw", "w", "nw")
MOVE_DX = np.array([0, 1, 1, 1, 0, -1, -1, -1], dtype=np.int64)
MOVE_DY = np.array([1, 1, 0, -1, -1, -1, 0, 1], dtype=np.int64)

#: Rewards of the seed, as IEEE doubles (frozen into the kernel at compile time).
R_STEP = -0.01
R_CENTRE = -1.0
R_CARRY_CENTRE = -10.0
R_PLACE = 50.0
R_TOSS = 100.0
R_PICK = 50.0


@dataclass(frozen=True)
class SeedTables:
    """The seed MDP of one scene, tabulated.

    Attributes:
        W: lattice width N+1; positions are ``y * W + x``.
        statuses: the status vectors.
        next_state: int32 array (X, 8), ``X = S * W^2``: next-state index per state and move.
        reward: float64 array (X, 8): the reward of that transition.
    """

    W: int
    statuses: StatusSpace
    next_state: np.ndarray
    reward: np.ndarray

    @property
    def n_positions(self) -> int:
        """Number of lattice points, (N+1)^2."""
        return self.W * self.W

    @property
    def n_states(self) -> int:
        """Number of states."""
        return int(self.next_state.shape[0])

    def state_index(self, pos: tuple[int, int], status: int) -> int:
        """Index of the state at lattice point ``pos`` with status vector index ``status``."""
        return status * self.n_positions + pos[1] * self.W + pos[0]

    def decode(self, state: int) -> tuple[tuple[int, int], int]:
        """``((x, y), status index)`` of a state index."""
        status, pos = divmod(int(state), self.n_positions)
        return (pos % self.W, pos // self.W), status


def _lookups(scene: SeedScene) -> dict[str, np.ndarray]:
    """Per-point lookups: which object (lowest index) has its centre / a corner there, whether a
    receptacle centre is there, and a bitmask of the receptacles with a corner there."""
    W = scene.N + 1
    P = W * W
    centre_owner = np.full(P, -1, dtype=np.int64)
    corner_owner = np.full(P, -1, dtype=np.int64)
    rec_centre = np.zeros(P, dtype=np.bool_)
    rec_corner_mask = np.zeros(P, dtype=np.int64)

    def idx(p: tuple[int, int]) -> int | None:
        x, y = p
        return y * W + x if 0 <= x < W and 0 <= y < W else None

    # Reverse order so that the lowest index is written last and wins.
    for k in reversed(range(scene.n)):
        c = scene.objects[k]
        centre_owner[idx(c)] = k
        for q in corners(c):
            if (i := idx(q)) is not None:
                corner_owner[i] = k
    for r, c in enumerate(scene.receptacles):
        rec_centre[idx(c)] = True
        for q in corners(c):
            if (i := idx(q)) is not None:
                rec_corner_mask[i] |= 1 << r
    rec_of = np.array([-1] * scene.nT + list(scene.place_receptacle), dtype=np.int64)
    return dict(
        centre_owner=centre_owner,
        corner_owner=corner_owner,
        rec_centre=rec_centre,
        rec_corner_mask=rec_corner_mask,
        rec_of=rec_of,
    )


@numba.njit(cache=True)
def _build_kernel(
    W, nT, vectors, carrying, codes, radix, code_to_index,
    centre_owner, corner_owner, rec_centre, rec_corner_mask, rec_of,
    dxs, dys,
):  # pragma: no cover - compiled
    S = vectors.shape[0]
    P = W * W
    X = S * P
    nxt = np.empty((X, 8), dtype=np.int32)
    rew = np.empty((X, 8), dtype=np.float64)
    for s in range(S):
        carry = carrying[s]
        code = codes[s]
        for pos in range(P):
            px = pos % W
            py = pos // W
            x = s * P + pos
            for a in range(8):
                qx = px + dxs[a]
                qy = py + dys[a]
                s2 = s
                placed = False
                if qx < 0 or qx >= W or qy < 0 or qy >= W:
                    q = pos  # off the lattice: stay, status untouched
                else:
                    q = qy * W + qx
                    if carry < 0:
                        o = corner_owner[q]
                        if o >= 0 and vectors[s, o] == 1:
                            s2 = code_to_index[code - radix[o]]  # toss, or start carrying
                    elif (rec_corner_mask[q] >> rec_of[carry]) & 1:
                        s2 = code_to_index[code - radix[carry]]  # placed
                        placed = True
                nxt[x, a] = s2 * P + q
                # Reward, in the seed's rule order.
                o = centre_owner[q]
                if placed:
                    r = R_PLACE
                elif carrying[s2] >= 0:  # carrying reward, chosen by the next status
                    if o >= 0:
                        r = R_CARRY_CENTRE if vectors[s2, o] == 1 else R_STEP
                    elif rec_centre[q]:
                        r = R_CENTRE
                    else:
                        r = R_STEP
                else:  # usual reward
                    if o >= 0:
                        r = R_CENTRE if vectors[s2, o] == 1 else R_STEP
                    elif rec_centre[q]:
                        r = R_CENTRE
                    else:
                        c = corner_owner[q]
                        if c >= 0 and vectors[s, c] == 1:  # judged on the *current* status
                            r = R_TOSS if c < nT else R_PICK
                        else:
                            r = R_STEP
                rew[x, a] = r
    return nxt, rew


def build_tables(scene: SeedScene) -> SeedTables:
    """Tabulate the seed MDP of ``scene``: next state and reward for every state and move."""
    W = scene.N + 1
    if W * W * 2**scene.nT * 3**scene.nP >= 2**31:
        raise ValueError(f"scene {scene.label} is too large for the seed MDP's int32 tables")
    st = enumerate_statuses(scene.nT, scene.nP)
    lk = _lookups(scene)
    nxt, rew = _build_kernel(
        W, scene.nT, st.vectors, st.carrying, st.codes, st.radix, st.code_to_index,
        lk["centre_owner"], lk["corner_owner"], lk["rec_centre"], lk["rec_corner_mask"],
        lk["rec_of"], MOVE_DX, MOVE_DY,
    )
    return SeedTables(W=W, statuses=st, next_state=nxt, reward=rew)


def offgrid_loop_states(tables: SeedTables) -> int:
    """Number of states whose off-lattice self-loop pays a positive reward (value ~1000 or ~500).

    Only off-lattice moves leave a state unchanged, so these are the states with a move back to
    themselves that pays +100 or +50; they are unreachable but they govern when VI stops.
    """
    own = np.arange(tables.n_states, dtype=np.int32)[:, None]
    return int(((tables.next_state == own) & (tables.reward > 0)).any(axis=1).sum())
