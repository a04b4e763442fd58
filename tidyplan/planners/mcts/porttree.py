"""The UCT tree of ``mcts`` at scale: flat arrays over job orders on the static port model.

A node is a prefix of the job order below the decision root. It stores its last job (``action``)
and the *exit vector* ``X[v]``: model arrival costs (cells, from the plan's start) at every exit
port of that job, so the approach cells stay a joint choice along the prefix (``ports.push``). No
done mask is stored (150 objects do not fit a machine word): the search marks the jobs along the
path in one bool array while it descends and clears them afterwards.

Children are limited to the ``width`` undone jobs with the least detour from the node (exit cost
minus the job's least carry leg), listed cheapest first and expanded one per visit. A return is
the model cost of a whole plan (prefix, path, completion), so UCT compares ``W/N`` directly,
normalised by the root's cost to go. Every completion that beats the incumbent (the best plan
found) replaces it; the planner commits the incumbent's next job, so the committed plan's model
cost never rises above its first completion's.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from tidyplan.search.surrogate import push
from tidyplan.planners.mcts.ports import port_complete

INF = np.inf
PORT_CALLABLE = -1  # completion kind: value from a Python callable (the caller does the leaf)
PORT_CONST = -2     # completion kind: a constant cost to go


class PortTree:
    """Growable node arrays; ``T`` is the tuple the jitted code takes (see the module docstring)."""

    FIELDS = ("meta", "parent", "action", "depth", "N", "W", "best", "nexp", "norder", "order", "children", "X")

    def __init__(self, width: int, P: int, capacity: int = 1024):
        self.width = width
        self.P = P
        self._alloc(capacity)

    def _alloc(self, cap: int, keep: bool = True) -> None:
        K, P = self.width, self.P
        fresh = dict(
            meta=np.zeros(2, np.int64), parent=np.full(cap, -1, np.int64), action=np.full(cap, -1, np.int64),
            depth=np.zeros(cap, np.int64), N=np.zeros(cap, np.int64), W=np.zeros(cap), best=np.full(cap, INF),
            nexp=np.full(cap, -1, np.int64), norder=np.zeros(cap, np.int64), order=np.full((cap, K), -1, np.int32),
            children=np.full((cap, K), -1, np.int32), X=np.full((cap, P), INF),
        )
        if keep and hasattr(self, "meta"):
            used = self.size
            fresh["meta"][:] = self.meta
            for name in self.FIELDS[1:]:
                fresh[name][:used] = getattr(self, name)[:used]
        for name, arr in fresh.items():
            setattr(self, name, arr)

    @property
    def capacity(self) -> int:
        return len(self.parent)

    @property
    def size(self) -> int:
        return int(self.meta[0])

    @property
    def T(self) -> tuple:
        return tuple(getattr(self, name) for name in self.FIELDS)

    def ensure_free(self, need: int, limit: int) -> None:
        """Grow (doubling, at most ``limit`` rows) so that ``need`` more nodes fit."""
        if self.size + need > self.capacity:
            self._alloc(min(max(self.size + need, 2 * self.capacity), max(limit, self.size + need)))

    def add_root(self, last: int, x: np.ndarray) -> int:
        """A fresh one-node tree: the state after job ``last`` (-1: the start) with exit vector ``x``."""
        self._alloc(self.capacity, keep=False)
        self.meta[0] = 1
        self.action[0] = last
        self.X[0] = x
        return 0

    def reuse(self, root: int, max_nodes: int) -> int:
        """Keep at most ``max_nodes`` nodes of ``root``'s subtree (breadth first); the new root is 0.
        The arrays are reallocated to twice what is kept (at least 1024 rows)."""
        old = self.T
        kept = int(subtree_size(self.nexp, self.children, root, max(1, max_nodes)))
        self._alloc(max(1024, 2 * kept), keep=False)
        self.meta[0] = compact(old, self.T, root, max(1, max_nodes))
        return 0

    def child(self, v: int, job: int) -> int:
        """The child of ``v`` for ``job``, or -1."""
        for s in range(max(int(self.nexp[v]), 0)):
            if int(self.order[v, s]) == job:
                return int(self.children[v, s])
        return -1

    def root_children(self, root: int) -> list[dict]:
        """The root's children: job, visits, mean and best model cost (cells, whole plan)."""
        out = []
        for s in range(max(int(self.nexp[root]), 0)):
            u = int(self.children[root, s])
            n = int(self.N[u])
            if u >= 0 and n:
                out.append({"job": int(self.order[root, s]), "visits": n, "mean": float(self.W[u] / n),
                            "best": float(self.best[u])})
        return out


# ----------------------------------------------------------------------------- jitted operations
@nb.njit(cache=True)
def _init_node(T, v, done, cmin, obj_np, rec_np, SO, RO, OO, toss, rec):
    """List the ``width`` undone jobs with the least detour from ``v``, cheapest first (ties: index)."""
    (meta, parent, action, depth, N, W, best, nexp, norder, order, children, X) = T
    K = order.shape[1]
    P = SO.shape[1]
    e = np.empty(P)
    x = np.empty(P)
    keys = np.full(K, INF)
    jobs = np.full(K, -1, dtype=np.int64)
    m = 0
    for j in range(len(done)):
        if done[j]:
            continue
        push(action[v], X[v], j, e, x, obj_np, rec_np, SO, RO, OO, toss, rec)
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
    for s in range(m):
        order[v, s] = jobs[s]
    norder[v] = m
    nexp[v] = 0


@nb.njit(cache=True)
def _expand(T, v, s, obj_np, rec_np, SO, RO, OO, toss, rec):
    """Create the child of ``v`` in slot ``s``."""
    (meta, parent, action, depth, N, W, best, nexp, norder, order, children, X) = T
    u = meta[0]
    meta[0] += 1
    j = order[v, s]
    parent[u] = v
    action[u] = j
    depth[u] = depth[v] + 1
    N[u] = 0
    W[u] = 0.0
    best[u] = INF
    nexp[u] = -1
    norder[u] = 0
    for b in range(order.shape[1]):
        order[u, b] = -1
        children[u, b] = -1
    e = np.empty(SO.shape[1])
    push(action[v], X[v], j, e, X[u], obj_np, rec_np, SO, RO, OO, toss, rec)
    children[v, s] = u
    return u


@nb.njit(cache=True)
def _select(T, v, c_uct, scale):
    """UCT child of ``v`` minimising normalised mean cost minus the exploration bonus."""
    (meta, parent, action, depth, N, W, best, nexp, norder, order, children, X) = T
    lnN = np.log(max(N[v], 1))
    bu = -1
    bs = INF
    for s in range(nexp[v]):
        u = children[v, s]
        q = (W[u] / N[u]) / scale
        sc = q - c_uct * np.sqrt(lnN / N[u])
        if sc < bs:
            bs = sc
            bu = u
    return bu


@nb.njit(cache=True)
def descend(T, root, done, n_left, c_uct, scale, max_depth, cmin, obj_np, rec_np, SO, RO, OO, toss, rec):
    """Selection and expansion of one iteration: returns the leaf. Marks the jobs of the path in
    ``done`` (the caller clears them with ``unmark``)."""
    (meta, parent, action, depth, N, W, best, nexp, norder, order, children, X) = T
    v = root
    while True:
        d = depth[v] - depth[root]
        if d >= n_left or d >= max_depth:
            return v
        if nexp[v] < 0:
            _init_node(T, v, done, cmin, obj_np, rec_np, SO, RO, OO, toss, rec)
        if nexp[v] < norder[v]:
            s = nexp[v]
            nexp[v] += 1
            v = _expand(T, v, s, obj_np, rec_np, SO, RO, OO, toss, rec)
            done[action[v]] = True
            return v
        u = _select(T, v, c_uct, scale)
        if u < 0:  # no doable job (cannot happen on a feasible instance)
            return v
        v = u
        done[action[v]] = True


@nb.njit(cache=True)
def unmark(T, leaf, root, done):
    """Clear the path's jobs from ``done``."""
    parent, action = T[1], T[2]
    v = leaf
    while v != root:
        done[action[v]] = False
        v = parent[v]


@nb.njit(cache=True)
def backup(T, leaf, value, root):
    """Add the return (a whole plan's model cost) to every node from ``leaf`` up to ``root``."""
    (meta, parent, action, depth, N, W, best, nexp, norder, order, children, X) = T
    v = leaf
    while True:
        N[v] += 1
        W[v] += value
        if value < best[v]:
            best[v] = value
        if v == root:
            break
        v = parent[v]


@nb.njit(cache=True)
def _record(T, leaf, root, buf, n_buf, inc):
    """Write the path below ``root`` to ``leaf`` and then ``buf[:n_buf]`` into ``inc``."""
    parent, action, depth = T[1], T[2], T[3]
    d = depth[leaf] - depth[root]
    v = leaf
    for q in range(d - 1, -1, -1):
        inc[q] = action[v]
        v = parent[v]
    for q in range(n_buf):
        inc[d + q] = buf[q]


@nb.njit(cache=True)
def run_chunk(T, root, done, n_left, n_iter, c_uct, scale, max_depth, kind, const_cells, rng, R, inc,
              inc_cost, obj_np, rec_np, SO, RO, OO, toss, rec):
    """Run ``n_iter`` iterations with a built-in completion (NEAREST, ORDER, RAND or PORT_CONST).
    ``inc``/``inc_cost[0]``: the incumbent's jobs after the root and its model cost, updated in
    place. Stops early when the node arrays are full; returns the iterations done."""
    meta = T[0]
    cap = len(T[1])
    buf = np.empty(max(n_left, 1), dtype=np.int64)
    X = T[11]
    depth = T[3]
    for it in range(n_iter):
        if meta[0] + 2 > cap:
            return it
        leaf = descend(T, root, done, n_left, c_uct, scale, max_depth, R[1], obj_np, rec_np, SO, RO, OO, toss, rec)
        rest = n_left - (depth[leaf] - depth[root])
        if kind == PORT_CONST:
            value = np.min(X[leaf]) + (const_cells if rest > 0 else 0.0)
        else:
            value = port_complete(kind, T[2][leaf], X[leaf], done, rest, rng, R, obj_np, rec_np, SO, RO, OO, toss,
                                  rec, buf)
            if value < inc_cost[0] - 1e-9:
                inc_cost[0] = value
                _record(T, leaf, root, buf, rest, inc)
        unmark(T, leaf, root, done)
        backup(T, leaf, value, root)
    return n_iter


@nb.njit(cache=True)
def subtree_size(nexp, children, root, max_nodes):
    """Nodes of ``root``'s subtree, breadth first, at most ``max_nodes`` (what ``compact`` keeps)."""
    queue = np.empty(max_nodes, dtype=np.int64)
    queue[0] = root
    head = 0
    tail = 1
    while head < tail and tail < max_nodes:
        v = queue[head]
        head += 1
        for s in range(max(nexp[v], 0)):
            u = children[v, s]
            if u >= 0 and tail < max_nodes:
                queue[tail] = u
                tail += 1
    return tail


@nb.njit(cache=True)
def compact(old, new, root, max_nodes):
    """Copy ``root``'s subtree, breadth first and at most ``max_nodes`` nodes, into ``new`` (root -> 0).
    Dropped children go back to their parent's untried jobs. Returns the nodes kept."""
    (meta, parent, action, depth, N, W, best, nexp, norder, order, children, X) = old
    (meta2, parent2, action2, depth2, N2, W2, best2, nexp2, norder2, order2, children2, X2) = new
    K = order.shape[1]
    queue = np.empty(max(1, min(max_nodes, meta[0])), dtype=np.int64)
    queue[0] = root
    newid = np.full(meta[0], -1, dtype=np.int64)
    newid[root] = 0
    head = 0
    tail = 1
    while head < tail:
        v = queue[head]
        head += 1
        for s in range(max(nexp[v], 0)):
            u = children[v, s]
            if u >= 0 and tail < len(queue):
                newid[u] = tail
                queue[tail] = u
                tail += 1
    for q in range(tail):
        v = queue[q]
        parent2[q] = newid[parent[v]] if q > 0 else -1
        action2[q] = action[v]
        depth2[q] = depth[v]
        N2[q] = N[v]
        W2[q] = W[v]
        best2[q] = best[v]
        X2[q] = X[v]
        norder2[q] = norder[v]
        for b in range(K):
            order2[q, b] = -1
            children2[q, b] = -1
        if nexp[v] < 0:
            nexp2[q] = -1
            continue
        m = 0
        for s in range(nexp[v]):  # kept children first, in their order
            u = children[v, s]
            if newid[u] >= 0:
                order2[q, m] = order[v, s]
                children2[q, m] = newid[u]
                m += 1
        nexp2[q] = m
        for s in range(norder[v]):  # then dropped and untried jobs
            if s >= nexp[v] or newid[children[v, s]] < 0:
                order2[q, m] = order[v, s]
                m += 1
    meta2[0] = tail
    return tail
