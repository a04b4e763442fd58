"""The exact leaf model of ``mcts``: the one search tree (``tidyplan.search.tree``) over (cell, done
mask, carried) states priced by the exact job tables (``tidyplan.planners.mcts.jobs``).

A node's payload is its state: ``cell`` (candidate index in job mode, the cell itself in primitive
mode), ``done`` (mask) and ``carried`` (-1 in job mode); children are keyed by action (a job index,
or a primitive action code). ``init_node`` lists the doable actions in expansion order (one-step
lookahead: edge cost plus the greedy completion from the child, cheapest first), ``expand`` prices
the edge exactly, and a leaf is valued by the rollout: a greedy or random job completion, a
constant, or (``ExactOrderingModel``) the ordering construction on the static port model
(``ports.port_value``), a model of its own so that the other rollouts do not compile the port
kernels. Python callables are evaluated by the search driver between ``descend`` and ``finish``.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from tidyplan.model.mdp import step_kernel
from tidyplan.planners.mcts.jobs import job_row
from tidyplan.planners.mcts.policies import CONST, GREEDY, complete
from tidyplan.planners.mcts.ports import port_value
from tidyplan.search.tree import Tree, leaf_model, sort_candidates, write_candidates

JOBS, PRIMITIVE = 0, 1
CELL, DONE, CARRIED = 0, 1, 2
INF = np.inf


def exact_tree(n_actions: int, capacity: int = 1024) -> Tree:
    """An empty tree for the exact model: ``n_actions`` keyed slots, payload cell / done / carried."""
    return Tree(n_actions, keyed=True, ints=("cell", "done", "carried"), capacity=capacity)


class ExactModel(NamedTuple):
    """Exact job tables ``J`` (``JobTables.args``), the MDP's kernel arguments ``KA``, the mode
    (JOBS / PRIMITIVE), the rollout kind and constant, the full done mask, the table slots one
    iteration may need, the planner's RNG, and the tables' slot index, fill counter, filled flags,
    costs and end cells again (``J[0:5]``: a hook reading one array of ``J`` would take a
    reference to all twenty, see ``exact_model``)."""

    J: tuple
    KA: tuple
    mode: int
    kind: int
    const: float
    full: int
    need_slots: int
    rng: np.ndarray
    slot_of: np.ndarray
    jmeta: np.ndarray
    filled: np.ndarray
    cost: np.ndarray
    end: np.ndarray


ExactOrderingModel = NamedTuple("ExactOrderingModel", [*ExactModel.__annotations__.items(), ("S", tuple)])
ExactOrderingModel.__doc__ = """``ExactModel`` whose leaves take the ordering construction on the port model (``S`` =
``ports.leaf_args``), greedily where the leaf carries an object or stands on no exit port."""


def exact_model(J: tuple, KA: tuple, mode: int, kind: int, const: float, full: int, need_slots: int,
                rng: np.ndarray, S: tuple | None = None):
    """The exact leaf model (``ExactOrderingModel`` when the port model's leaf arguments ``S`` are given)."""
    args = (J, KA, mode, kind, const, full, need_slots, rng, J[0], J[1], J[2], J[3], J[4])
    return ExactModel(*args) if S is None else ExactOrderingModel(*args, S)


# The hooks are one-line adapters: they pass the fields a kernel needs straight to it, in the block
# the hook starts in. The hooks are inlined into the engine's loop, where the inlined copy of ``M``
# and ``T`` (an NRT incref and decref of every array in them) is pruned only when it dies in the
# block it is made in; a field read after a branch kept the copy alive across it (~50 refcount pairs).
@nb.njit(cache=True)
def _begin(M, T):
    """False when the job tables might overflow (fewer than ``need_slots`` free slots)."""
    filled = M.filled
    return not (filled.shape[0] - M.jmeta[0] < M.need_slots and filled.shape[0] < M.full + 1)


@nb.njit(cache=True)
def _terminal(M, T, v, d):
    return T.ipay[v, DONE] == M.full


@nb.njit(cache=True, inline="always")
def _list_actions(J, KA, mode, rng, cost, end, ipay, order, norder, nexp, v):
    """``init_node``: the node's doable actions in expansion order (cheapest one-step lookahead first).

    In primitive mode an action whose greedy completion is infinite is left out: that is exactly a
    pick of a place object whose receptacle is walled in, after which nothing is doable."""
    A = order.shape[1]
    acts = np.empty(A, dtype=np.int64)
    keys = np.empty(A, dtype=np.float64)
    m = 0
    k = ipay[v, CELL]
    done = ipay[v, DONE]
    if mode == JOBS:
        for i in range(A):
            if (done >> i) & 1:
                continue
            s = job_row(*J, done, i)
            c = cost[s, i, k]
            if c == INF:
                continue
            acts[m] = i
            keys[m] = c + complete(J, end[s, i, k], done | (np.int64(1) << i), -1, GREEDY, rng)
            m += 1
    else:
        for a in range(A):
            c2, d2, k2, sec = step_kernel(*KA, k, done, ipay[v, CARRIED], a)
            if sec < 0.0:
                continue
            key = sec + complete(J, c2, d2, k2, GREEDY, rng)
            if key == INF:  # a pick whose receptacle cannot be reached: the gripper would be stuck
                continue
            acts[m] = a
            keys[m] = key
            m += 1
    sort_candidates(acts, keys, m)
    write_candidates(order, norder, nexp, v, acts, m)


@nb.njit(cache=True)
def _init_node(M, T, v):
    _list_actions(M.J, M.KA, M.mode, M.rng, M.cost, M.end, T.ipay, T.order, T.norder, T.nexp, v)


@nb.njit(cache=True, inline="always")
def _price_edge(KA, mode, slot_of, end, cost, ipay, edge, v, u, a):
    """``expand``: the child's state and the exact cost of the edge into it."""
    k = ipay[v, CELL]
    done = ipay[v, DONE]
    if mode == JOBS:
        s = slot_of[done]
        ipay[u, CELL] = end[s, a, k]
        ipay[u, DONE] = done | (np.int64(1) << a)
        ipay[u, CARRIED] = -1
        edge[u] = cost[s, a, k]
        return
    c2, d2, k2, sec = step_kernel(*KA, k, done, ipay[v, CARRIED], a)
    ipay[u, CELL] = c2
    ipay[u, DONE] = d2
    ipay[u, CARRIED] = k2
    edge[u] = sec


@nb.njit(cache=True)
def _expand(M, T, v, u):
    _price_edge(M.KA, M.mode, M.slot_of, M.end, M.cost, T.ipay, T.edge, v, u, T.action[u])


@nb.njit(cache=True, inline="always")
def _rollout(J, full, kind, const, rng, ipay, v):
    """``leaf_value``: 0 at the end, the constant, or the built-in completion (kind GREEDY / RANDOM)."""
    if ipay[v, DONE] == full:
        return 0.0
    if kind == CONST:
        return const
    return complete(J, ipay[v, CELL], ipay[v, DONE], ipay[v, CARRIED], kind, rng)


@nb.njit(cache=True)
def _leaf(M, T, v, d):
    return _rollout(M.J, M.full, M.kind, M.const, M.rng, T.ipay, v)


@nb.njit(cache=True, inline="always")
def _ordering_rollout(J, S, full, rng, cell, done, carried):
    """``leaf_value`` of ``ExactOrderingModel``: the port model's ordering construction, greedy where
    the leaf carries an object or stands on no exit port."""
    if done == full:
        return 0.0
    value = -1.0
    if carried < 0:
        value = port_value(S, cell, done)
    if value < 0.0:
        value = complete(J, cell, done, carried, GREEDY, rng)
    return value


@nb.njit(cache=True)
def _leaf_ordering(M, T, v, d):
    return _ordering_rollout(M.J, M.S, M.full, M.rng, T.ipay[v, CELL], T.ipay[v, DONE], T.ipay[v, CARRIED])


leaf_model(ExactModel, begin=_begin, is_terminal=_terminal, init_node=_init_node, expand=_expand, leaf_value=_leaf)
leaf_model(ExactOrderingModel, begin=_begin, is_terminal=_terminal, init_node=_init_node, expand=_expand,
           leaf_value=_leaf_ordering)


def root_children(tree: Tree, root: int) -> list[dict]:
    """The root's children: action, visits, mean and best cost (seconds, edge included)."""
    out = []
    for a, u in tree.expanded(root):
        n = int(tree.N[u])
        out.append({"action": a, "visits": n,
                    "mean_cost": float(tree.edge[u] + tree.W[u] / n) if n else None,
                    "best_cost": float(tree.edge[u] + tree.best[u]) if n else None})
    return out
