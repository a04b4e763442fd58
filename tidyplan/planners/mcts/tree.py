"""The UCT search tree in flat numpy arrays indexed by integer node ids (as mctx and MCTS.jl store it).

One node per search state; ``children[v, a]`` is the child reached by action ``a`` (a job index in job
mode, a primitive action code in primitive mode) or -1. ``order[v, :norder[v]]`` lists the node's
doable actions in expansion order (one-step lookahead: edge cost plus the greedy completion from the
child, cheapest first); the first ``nexp[v]`` of them have children. Values are costs in seconds:
``W[v]`` sums the returns (cost-to-go from ``v``) of the iterations through ``v``, ``best[v]`` is the
least return seen, ``edge[v]`` the cost of the action leading into ``v``.

All per-iteration work (select, expand, roll out, back up) is jitted; Python only drives chunks of
iterations, checks the budget and grows the arrays.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from tidyplan.model.mdp import step_kernel
from tidyplan.planners.mcts.jobs import job_row
from tidyplan.planners.mcts.policies import CALLABLE, CONST, GREEDY, complete
from tidyplan.planners.mcts.ports import port_value

JOBS, PRIMITIVE = 0, 1
INF = np.inf


class Tree:
    """Growable node arrays (see the module docstring); ``T`` is the tuple the jitted code takes."""

    FIELDS = ("meta", "cell", "done", "carried", "parent", "action", "depth", "N", "W", "best", "edge",
              "nexp", "norder", "order", "children")

    def __init__(self, n_actions: int, capacity: int = 1024):
        self.A = n_actions
        self._alloc(capacity)

    def _alloc(self, cap: int) -> None:
        A = self.A
        fresh = dict(
            meta=np.zeros(2, dtype=np.int64), cell=np.zeros(cap, np.int64), done=np.zeros(cap, np.int64),
            carried=np.full(cap, -1, np.int64), parent=np.full(cap, -1, np.int64),
            action=np.full(cap, -1, np.int64), depth=np.zeros(cap, np.int64), N=np.zeros(cap, np.int64),
            W=np.zeros(cap), best=np.full(cap, INF), edge=np.zeros(cap), nexp=np.full(cap, -1, np.int64),
            norder=np.zeros(cap, np.int64), order=np.full((cap, A), -1, np.int32),
            children=np.full((cap, A), -1, np.int32),
        )
        if hasattr(self, "meta"):
            used = self.size
            for name in self.FIELDS:
                if name == "meta":
                    fresh[name][:] = self.meta
                else:
                    fresh[name][:used] = getattr(self, name)[:used]
        for name, arr in fresh.items():
            setattr(self, name, arr)

    @property
    def capacity(self) -> int:
        return len(self.cell)

    @property
    def size(self) -> int:
        return int(self.meta[0])

    def ensure_free(self, need: int) -> None:
        if self.size + need > self.capacity:
            self._alloc(max(self.size + need, 2 * self.capacity))

    @property
    def T(self) -> tuple:
        return tuple(getattr(self, name) for name in self.FIELDS)

    def add_root(self, cell: int, done: int, carried: int = -1) -> int:
        self.ensure_free(1)
        return int(new_root(self.T, cell, done, carried))

    def reuse(self, root: int, max_nodes: int) -> int:
        """Keep at most ``max_nodes`` nodes of ``root``'s subtree (breadth first); return the new root id (0)."""
        old = self.T
        self._alloc_empty_like()
        kept = compact(old, self.T, root, max_nodes)
        self.meta[0] = kept
        return 0

    def _alloc_empty_like(self) -> None:
        cap = self.capacity
        del self.meta
        self._alloc(cap)

    def root_children(self, root: int) -> list[dict]:
        """The root's children: action, visits, mean and best cost (seconds, edge included)."""
        out = []
        for a in self.order[root, : self.nexp[root]] if self.nexp[root] > 0 else []:
            u = int(self.children[root, a])
            if u < 0:
                continue
            n = int(self.N[u])
            out.append({"action": int(a), "visits": n,
                        "mean_cost": float(self.edge[u] + self.W[u] / n) if n else None,
                        "best_cost": float(self.edge[u] + self.best[u]) if n else None})
        return out


# ----------------------------------------------------------------------------- jitted tree operations
@nb.njit(cache=True)
def new_root(T, cell, done, carried):
    (meta, ncell, ndone, ncarr, parent, action, depth, N, W, best, edge, nexp, norder, order, children) = T
    v = meta[0]
    meta[0] += 1
    ncell[v] = cell
    ndone[v] = done
    ncarr[v] = carried
    parent[v] = -1
    action[v] = -1
    depth[v] = 0
    N[v] = 0
    W[v] = 0.0
    best[v] = INF
    edge[v] = 0.0
    nexp[v] = -1
    norder[v] = 0
    return v


@nb.njit(cache=True)
def _add_child(T, v, a, cell, done, carried, cost):
    (meta, ncell, ndone, ncarr, parent, action, depth, N, W, best, edge, nexp, norder, order, children) = T
    u = meta[0]
    meta[0] += 1
    ncell[u] = cell
    ndone[u] = done
    ncarr[u] = carried
    parent[u] = v
    action[u] = a
    depth[u] = depth[v] + 1
    N[u] = 0
    W[u] = 0.0
    best[u] = INF
    edge[u] = cost
    nexp[u] = -1
    norder[u] = 0
    for b in range(children.shape[1]):
        children[u, b] = -1
        order[u, b] = -1
    children[v, a] = u
    return u


@nb.njit(cache=True)
def _sort_actions(acts, keys, m):
    """Insertion sort of the first ``m`` actions by key (stable: ties keep ascending action order)."""
    for i in range(1, m):
        a = acts[i]
        k = keys[i]
        j = i - 1
        while j >= 0 and keys[j] > k:
            acts[j + 1] = acts[j]
            keys[j + 1] = keys[j]
            j -= 1
        acts[j + 1] = a
        keys[j + 1] = k


@nb.njit(cache=True)
def _init_node(T, J, KA, v, mode, rng):
    """List the node's doable actions in expansion order (cheapest one-step lookahead first).

    In primitive mode an action whose greedy completion is infinite is left out: that is exactly a
    pick of a place object whose receptacle is walled in, after which nothing is doable."""
    (meta, ncell, ndone, ncarr, parent, action, depth, N, W, best, edge, nexp, norder, order, children) = T
    A = children.shape[1]
    acts = np.empty(A, dtype=np.int64)
    keys = np.empty(A, dtype=np.float64)
    m = 0
    k = ncell[v]
    done = ndone[v]
    if mode == JOBS:
        slot_of, meta_j, filled, cost, end, gcost, gend, cand, cell2k = J[:9]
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
            c2, d2, k2, sec = step_kernel(KA[0], KA[1], KA[2], KA[3], KA[4], KA[5], KA[6], KA[7], KA[8], KA[9],
                                          KA[10], KA[11], k, done, ncarr[v], a)
            if sec < 0.0:
                continue
            key = sec + complete(J, c2, d2, k2, GREEDY, rng)
            if key == INF:  # a pick whose receptacle cannot be reached: the gripper would be stuck
                continue
            acts[m] = a
            keys[m] = key
            m += 1
    _sort_actions(acts, keys, m)
    for j in range(m):
        order[v, j] = acts[j]
    norder[v] = m
    nexp[v] = 0


@nb.njit(cache=True)
def _expand(T, J, KA, v, a, mode):
    """Create the child of ``v`` by action ``a``."""
    (meta, ncell, ndone, ncarr, parent, action, depth, N, W, best, edge, nexp, norder, order, children) = T
    k = ncell[v]
    done = ndone[v]
    if mode == JOBS:
        slot_of, meta_j, filled, cost, end = J[:5]
        s = slot_of[done]
        return _add_child(T, v, a, end[s, a, k], done | (np.int64(1) << a), -1, cost[s, a, k])
    c2, d2, k2, sec = step_kernel(KA[0], KA[1], KA[2], KA[3], KA[4], KA[5], KA[6], KA[7], KA[8], KA[9], KA[10],
                                  KA[11], k, done, ncarr[v], a)
    return _add_child(T, v, a, c2, d2, k2, sec)


@nb.njit(cache=True)
def _select(T, v, c_uct, scale):
    """UCT child of ``v`` minimising normalised mean cost minus the exploration bonus."""
    (meta, ncell, ndone, ncarr, parent, action, depth, N, W, best, edge, nexp, norder, order, children) = T
    lnN = np.log(max(N[v], 1))
    bu = -1
    bs = INF
    for j in range(nexp[v]):
        u = children[v, order[v, j]]
        if u < 0:
            continue
        q = (edge[u] + W[u] / N[u]) / scale
        sc = q - c_uct * np.sqrt(lnN / N[u])
        if sc < bs:
            bs = sc
            bu = u
    return bu


@nb.njit(cache=True)
def descend(T, J, KA, root, mode, c_uct, scale, max_depth, kind, const_value, rng, full):
    """Selection and expansion of one iteration. Returns (leaf, value, needs_eval): the value is the
    leaf's cost-to-go (0 when terminal, a built-in rollout or the constant); ``needs_eval`` asks the
    caller for a Python rollout (kind CALLABLE) instead."""
    (meta, ncell, ndone, ncarr, parent, action, depth, N, W, best, edge, nexp, norder, order, children) = T
    v = root
    fresh = False
    while True:
        if ndone[v] == full:
            return v, 0.0, False
        if fresh or depth[v] - depth[root] >= max_depth:
            break
        if nexp[v] < 0:
            _init_node(T, J, KA, v, mode, rng)
        if nexp[v] < norder[v]:
            a = order[v, nexp[v]]
            nexp[v] += 1
            v = _expand(T, J, KA, v, a, mode)
            fresh = True
            continue
        u = _select(T, v, c_uct, scale)
        if u < 0:  # no doable action (cannot happen on a feasible instance)
            return v, INF, False
        v = u
    if kind == CALLABLE:
        return v, 0.0, True
    if kind == CONST:
        return v, const_value, False
    return v, complete(J, ncell[v], ndone[v], ncarr[v], kind, rng), False


@nb.njit(cache=True)
def backup(T, leaf, value, root):
    """Add the return to every node from ``leaf`` up to ``root`` (costs accumulate along edges)."""
    (meta, ncell, ndone, ncarr, parent, action, depth, N, W, best, edge, nexp, norder, order, children) = T
    v = leaf
    g = value
    while True:
        N[v] += 1
        W[v] += g
        if g < best[v]:
            best[v] = g
        if v == root:
            break
        g += edge[v]
        v = parent[v]


@nb.njit(cache=True)
def run_chunk(T, J, KA, root, mode, n_iter, c_uct, scale, max_depth, kind, const_value, rng, full, need_slots):
    """Run up to ``n_iter`` iterations with a built-in rollout; stop early when the node store or the
    job tables might overflow (fewer than ``need_slots`` free slots). Returns the iterations done."""
    meta = T[0]
    cap = len(T[1])
    filled = J[2]
    meta_j = J[1]
    for it in range(n_iter):
        if meta[0] + 2 > cap:
            return it
        if filled.shape[0] - meta_j[0] < need_slots and filled.shape[0] < full + 1:
            return it
        leaf, value, _ = descend(T, J, KA, root, mode, c_uct, scale, max_depth, kind, const_value, rng, full)
        backup(T, leaf, value, root)
    return n_iter


@nb.njit(cache=True)
def compact(old, new, root, max_nodes):
    """Copy ``root``'s subtree, breadth first and at most ``max_nodes`` nodes, into ``new`` (root -> 0).
    Dropped children go back to their parent's untried actions. Returns the nodes kept."""
    (meta, ncell, ndone, ncarr, parent, action, depth, N, W, best, edge, nexp, norder, order, children) = old
    (meta2, ncell2, ndone2, ncarr2, parent2, action2, depth2, N2, W2, best2, edge2, nexp2, norder2, order2,
     children2) = new
    A = children.shape[1]
    queue = np.empty(max(1, min(max_nodes, meta[0])), dtype=np.int64)
    queue[0] = root
    newid = np.full(meta[0], -1, dtype=np.int64)
    newid[root] = 0
    head = 0
    tail = 1
    while head < tail:
        v = queue[head]
        head += 1
        for j in range(max(nexp[v], 0)):
            u = children[v, order[v, j]]
            if u >= 0 and tail < len(queue):
                newid[u] = tail
                queue[tail] = u
                tail += 1
    for q in range(tail):
        v = queue[q]
        ncell2[q] = ncell[v]
        ndone2[q] = ndone[v]
        ncarr2[q] = ncarr[v]
        parent2[q] = newid[parent[v]] if q > 0 else -1
        action2[q] = action[v] if q > 0 else -1
        depth2[q] = depth[v]
        N2[q] = N[v]
        W2[q] = W[v]
        best2[q] = best[v]
        edge2[q] = edge[v] if q > 0 else 0.0
        norder2[q] = norder[v]
        for b in range(A):
            children2[q, b] = -1
            order2[q, b] = -1
        if nexp[v] < 0:
            nexp2[q] = -1
            continue
        m = 0
        for j in range(nexp[v]):  # kept children first, in their order
            a = order[v, j]
            u = children[v, a]
            if u >= 0 and newid[u] >= 0:
                order2[q, m] = a
                children2[q, a] = newid[u]
                m += 1
        nexp2[q] = m
        for j in range(norder[v]):  # then dropped and untried actions
            a = order[v, j]
            u = children[v, a] if j < nexp[v] else -1
            if j >= nexp[v] or u < 0 or newid[u] < 0:
                order2[q, m] = a
                m += 1
    meta2[0] = tail
    return tail


@nb.njit(cache=True)
def run_chunk_ports(T, J, KA, S, root, mode, n_iter, c_uct, scale, max_depth, rng, full, need_slots):
    """``run_chunk`` for the ``"ordering"`` rollout: leaves are valued by the ordering construction on
    the port model (``ports.port_value``, arguments ``S`` from ``ports.leaf_args``), or greedily where
    the leaf carries an object or stands on no exit port. A function of its own, so that the search
    with the other rollouts does not compile the port-model kernels."""
    meta = T[0]
    cap = len(T[1])
    filled = J[2]
    meta_j = J[1]
    ncell, ndone, ncarr = T[1], T[2], T[3]
    for it in range(n_iter):
        if meta[0] + 2 > cap:
            return it
        if filled.shape[0] - meta_j[0] < need_slots and filled.shape[0] < full + 1:
            return it
        leaf, value, needs = descend(T, J, KA, root, mode, c_uct, scale, max_depth, CALLABLE, 0.0, rng, full)
        if needs:
            value = -1.0
            if ncarr[leaf] < 0:
                value = port_value(S, ncell[leaf], ndone[leaf])
            if value < 0.0:
                value = complete(J, ncell[leaf], ndone[leaf], ncarr[leaf], GREEDY, rng)
        backup(T, leaf, value, root)
    return n_iter
