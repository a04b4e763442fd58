"""The port-prefix leaf model of ``mcts`` at scale: the one search tree (``tidyplan.search.tree``)
over job orders on the static port model.

A node is a prefix of the job order below the decision root. Its ``action`` is its last job and its
payload ``X`` the *exit vector*: model arrival costs (cells, from the plan's start) at every exit
port of that job, so the approach cells stay a joint choice along the prefix (``surrogate.push``).
No done mask is stored (150 objects do not fit a machine word): ``step`` marks the jobs along the
path in the model's ``done`` flags and ``end`` clears them.

Children (by expansion position) are the ``width`` undone jobs with the least detour from the node
(exit cost minus the job's least carry leg), listed cheapest first. A return is the model cost of a
whole plan (prefix, path, completion), so the edges cost 0 and UCT compares ``W/N`` directly,
normalised by the root's cost to go. Every completion that beats the incumbent (the best plan
found) replaces it; the planner commits the incumbent's next job, so the committed plan's model
cost never rises above its first completion's.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from tidyplan.planners.mcts.ports import port_complete
from tidyplan.search.surrogate import push
from tidyplan.search.tree import Tree, leaf_model, run, write_candidates

INF = np.inf
PORT_CALLABLE = -1  # completion kind: value from a Python callable (the driver does the leaf)
PORT_CONST = -2     # completion kind: a constant cost to go


def port_tree(width: int, P: int, capacity: int = 1024) -> Tree:
    """An empty tree for the port model: ``width`` slots by position, payload ``X`` (``P`` floats)."""
    return Tree(width, keyed=False, floats={"X": P}, capacity=capacity)


class PortLeaves(NamedTuple):
    """The port model's leaf model: decision root and jobs left, the done flags (marked along the
    path), completion kind and constant, RNG, rollout arrays ``R`` and model arrays ``A``
    (``PortModel.R`` / ``.args``), the incumbent (``inc``, ``inc_cost[0]``) and a job buffer."""

    root: int
    n_left: int
    done: np.ndarray
    kind: int
    const_cells: float
    rng: np.ndarray
    R: tuple
    A: tuple
    inc: np.ndarray
    inc_cost: np.ndarray
    buf: np.ndarray


@nb.njit(cache=True)
def _terminal(M, T, v, d):
    return d >= M.n_left


@nb.njit(cache=True, inline="always")
def _nearest_jobs(A, done, cmin, order, norder, nexp, v, av, xv):
    """``init_node``: the ``width`` undone jobs with the least detour from ``v`` (last job ``av``, exit
    vector ``xv``), cheapest first (ties: index)."""
    K = order.shape[1]
    P = A[2].shape[1]
    e = np.empty(P)
    x = np.empty(P)
    xp = xv[:P]
    keys = np.full(K, INF)
    jobs = np.full(K, -1, dtype=np.int64)
    m = 0
    for j in range(len(done)):
        if done[j]:
            continue
        push(av, xp, j, e, x, *A)
        key = np.min(x) - cmin[j]
        if key == INF:
            continue
        if m < K:
            m += 1
        elif key >= keys[K - 1]:
            continue
        q = m - 1  # insertion into the sorted top-K list (stable)
        while q > 0 and keys[q - 1] > key:
            keys[q] = keys[q - 1]
            jobs[q] = jobs[q - 1]
            q -= 1
        keys[q] = key
        jobs[q] = j
    write_candidates(order, norder, nexp, v, jobs, m)


# The hooks are one-line adapters passing fields straight to a kernel (why: see ``mcts/tree.py``).
@nb.njit(cache=True)
def _init_node(M, T, v):
    _nearest_jobs(M.A, M.done, M.R[1], T.order, T.norder, T.nexp, v, T.action[v], T.fpay[v])


@nb.njit(cache=True)
def _expand(M, T, v, u):
    P = M.A[2].shape[1]
    e = np.empty(P)
    push(T.action[v], T.fpay[v, :P], T.action[u], e, T.fpay[u, :P], *M.A)


@nb.njit(cache=True)
def _step(M, T, u, d):
    M.done[T.action[u]] = True
    return 0.0


@nb.njit(cache=True, inline="always")
def _plan_cost(A, R, done, rng, buf, inc, inc_cost, kind, const_cells, action, parent, xv, v, d, rest):
    """``leaf_value``: a whole plan's model cost, the prefix (exit vector ``xv``) then the completion
    of the ``rest`` jobs (or the constant); a better plan becomes the incumbent."""
    x = xv[:A[2].shape[1]]
    if kind == PORT_CONST:
        return np.min(x) + (const_cells if rest > 0 else 0.0)
    value = port_complete(kind, action[v], x, done, rest, rng, R, *A, buf)
    if value < inc_cost[0] - 1e-9:  # a better plan: the incumbent is the path, then the completion
        inc_cost[0] = value
        u = v
        for q in range(d - 1, -1, -1):
            inc[q] = action[u]
            u = parent[u]
        for q in range(rest):
            inc[d + q] = buf[q]
    return value


@nb.njit(cache=True)
def _leaf(M, T, v, d):
    return _plan_cost(M.A, M.R, M.done, M.rng, M.buf, M.inc, M.inc_cost, M.kind, M.const_cells, T.action, T.parent,
                      T.fpay[v], v, d, M.n_left - d)


@nb.njit(cache=True, inline="always")
def _unmark(done, action, parent, root, leaf):
    """``end``: clear the path's jobs from ``done``."""
    v = leaf
    while v != root:
        done[action[v]] = False
        v = parent[v]


@nb.njit(cache=True)
def _end(M, T, leaf):
    _unmark(M.done, T.action, T.parent, M.root, leaf)


leaf_model(PortLeaves, is_terminal=_terminal, init_node=_init_node, expand=_expand, step=_step, leaf_value=_leaf,
           end=_end)


def leaves(root: int, done: np.ndarray, n_left: int, kind: int, const_cells: float, rng: np.ndarray, R: tuple,
           A: tuple, inc: np.ndarray, inc_cost: np.ndarray) -> PortLeaves:
    """The leaf model for one decision at ``root`` with ``n_left`` jobs to go."""
    return PortLeaves(int(root), int(n_left), done, int(kind), float(const_cells), rng, R, tuple(A), inc, inc_cost,
                      np.empty(max(int(n_left), 1), dtype=np.int64))


def run_chunk(tree: Tree, root: int, done, n_left: int, n_iter: int, c_uct: float, scale: float, max_depth: int,
              kind: int, const_cells: float, rng, R, inc, inc_cost, A) -> int:
    """``n_iter`` iterations with a built-in completion (NEAREST, ORDER, RAND) or PORT_CONST; ``inc`` /
    ``inc_cost[0]`` (the incumbent after the root, its model cost) are updated in place. Stops early
    when the node rows run out; returns the iterations done."""
    M = leaves(root, done, n_left, kind, const_cells, rng, R, A, inc, inc_cost)
    return int(run(tree.T, M, root, n_iter, c_uct, scale, max_depth))


def root_children(tree: Tree, root: int) -> list[dict]:
    """The root's children: job, visits, mean and best model cost (cells, whole plan)."""
    return [{"job": a, "visits": int(tree.N[u]), "mean": float(tree.W[u] / tree.N[u]), "best": float(tree.best[u])}
            for a, u in tree.expanded(root) if tree.N[u]]
