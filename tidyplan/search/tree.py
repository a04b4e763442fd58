"""One UCT search tree in flat numpy arrays, and one select / expand / back-up kernel set (numba).

In the spirit of mctx's batched ``Tree`` and ``search``: the tree is a few flat arrays indexed by
integer node ids, the search is one jitted loop, and what the tree searches over is a pluggable
*leaf model*. Costs are minimised (seconds or cells, never rewards).

Arrays (``cap`` rows = node ids, ``K`` edge slots per node; ``Tree.arrays`` is the ``TreeArrays``
named tuple the kernels take):

=========== ================= ===========================================================================
``meta``    int64[2]          [0] nodes in use, [1] 1 when ``children`` is keyed by action, 0 by position
``parent``  int64[cap]        parent node id (-1 at the root)
``action``  int64[cap]        label of the edge into the node (a job, a primitive action; the root's
                              last job for models that need it)
``depth``   int64[cap]        edges from the first root (kept by reuse, so depth differences count)
``N``       int64[cap]        visits (returns backed up through the node)
``W``       f8[cap]           sum of the returns from the node (cost to go below it, plus the sampled
                              part of its own edge, see ``esum``)
``best``    f8[cap]           least return seen
``edge``    f8[cap]           fixed cost of the edge into the node (deterministic models)
``esum``    f8[cap]           sum of the *sampled* costs of the edge into the node (sampling models)
``nexp``    int64[cap]        children expanded so far (-1: candidates not listed yet)
``norder``  int64[cap]        candidate edges listed by the model
``order``   int32[cap, K]     ``order[v, j]``: label of the j-th candidate, in expansion order
``children``int32[cap, K]     child ids by slot: slot = label (keyed) or j (by position); -1 none
``ipay``    int64[cap, SI]    the leaf model's integer payload per node (e.g. cell, done mask, carried)
``fpay``    f8[cap, SF]       its float payload (e.g. the port model's exit vector)
=========== ================= ===========================================================================

One iteration (``start`` + ``descend`` + the leaf's value + ``finish``, or ``run`` for many):

1. ``begin(M, T)``: the model starts an iteration (resample a state, a particle, clear scratch);
   False stops the chunk before it (the model is out of room, e.g. its tables are full);
2. from the root, until ``is_terminal``, a fresh node or ``max_depth``: list the node's candidates
   once (``init_node``), expand the next untried one (``expand`` fills the child's payload and
   ``edge``), else take the UCT child minimising ``(edge + W/N) / scale - c * sqrt(ln N_v / N_u)``
   (ties: the earlier slot); ``step(M, T, u, d)`` is told every edge taken and returns its sampled
   cost (0 for deterministic models);
3. ``leaf_value(M, T, v, d)``: the leaf's cost to go (a rollout, a model estimate, 0 at the end);
4. the back-up: from the leaf up, each node adds ``g + e`` (``e`` its edge's sampled cost this
   iteration) to ``W``, then ``g`` grows by the fixed ``edge`` and ``e``; ``end(M, T, leaf)`` lets
   the model undo per-iteration marks.

``scale > 0`` normalises costs by a fixed figure (the root's estimated cost to go); ``scale <= 0``
uses the root's running mean return (1 before any), as the open-loop search does.

Leaf models. A model is a ``typing.NamedTuple`` class (its fields: the model's arrays and
constants, mutable scratch included) whose seven hooks are registered with ``leaf_model(cls,
...)``; the kernels dispatch on the class at compile time (numba ``overload``), so the engine is
compiled once per model and cached, and a new model needs no edit here. Models today: in
``tidyplan.planners.mcts``, ``tree.ExactModel`` and ``tree.ExactOrderingModel`` (exact job tables
per done mask: cell, done mask, carried in ``ipay``), ``porttree.PortLeaves`` (job-order prefixes
on the static port model: the exit vector in ``fpay``, the done flags marked along the path in
scratch), ``stochastic.SampledModel`` (open-loop job prefixes under noise: every edge is sampled on
a per-iteration copy of the floor and its seconds go to ``esum``) and ``fleet.FleetModel`` (the
fleet's event-driven joint tree, SPEC 9); in ``tidyplan.planners.pomcp``, ``model.BeliefMacros``
(POMCP, SPEC 8: ``begin`` samples a particle from the root belief into the model's scratch,
``step`` samples the macro's transition and observation on that particle and returns its cost,
``is_terminal`` / ``leaf_value`` read the particle).
``tidyplan.search.bandit`` is the smallest model (``tests/test_search_tree.py`` runs it). Define
models in importable modules: the engine's numba cache records the model classes it was compiled
for and imports them when it loads.

After editing a hook, delete the numba cache (``find tidyplan -name '*.nb[ic]' -delete``): the
engine's cache is keyed on its own source, not on the hooks compiled into it.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np
from numba.extending import overload

INF = np.inf


class TreeArrays(NamedTuple):
    """The tree's arrays as the jitted kernels take them (see the module docstring)."""

    meta: np.ndarray
    parent: np.ndarray
    action: np.ndarray
    depth: np.ndarray
    N: np.ndarray
    W: np.ndarray
    best: np.ndarray
    edge: np.ndarray
    esum: np.ndarray
    nexp: np.ndarray
    norder: np.ndarray
    order: np.ndarray
    children: np.ndarray
    ipay: np.ndarray
    fpay: np.ndarray


def _empty(cap: int, K: int, SI: int, SF: int) -> TreeArrays:
    return TreeArrays(
        meta=np.zeros(2, np.int64), parent=np.full(cap, -1, np.int64), action=np.full(cap, -1, np.int64),
        depth=np.zeros(cap, np.int64), N=np.zeros(cap, np.int64), W=np.zeros(cap), best=np.full(cap, INF),
        edge=np.zeros(cap), esum=np.zeros(cap), nexp=np.full(cap, -1, np.int64), norder=np.zeros(cap, np.int64),
        order=np.full((cap, K), -1, np.int32), children=np.full((cap, K), -1, np.int32),
        ipay=np.zeros((cap, SI), np.int64), fpay=np.full((cap, SF), INF))


class Tree:
    """A growable array tree (see the module docstring).

    ``width``: edge slots per node; ``keyed``: children indexed by action label (labels < width)
    rather than by expansion position; ``ints`` / ``floats``: names of the payload columns, readable
    as attributes (``tree.cell`` is ``ipay[:, i]``; a float name with a width is a block of columns,
    ``tree.X`` is ``fpay[:, a:b]``)."""

    def __init__(self, width: int, keyed: bool = False, ints: tuple = (), floats: dict | None = None,
                 capacity: int = 1024):
        self.K = int(width)
        self.keyed = bool(keyed)
        self._ints = {name: i for i, name in enumerate(ints)}
        self._floats: dict[str, slice] = {}
        at = 0
        for name, cols in (floats or {}).items():
            self._floats[name] = slice(at, at + int(cols))
            at += int(cols)
        self.SI, self.SF = max(len(ints), 1), max(at, 1)
        self.arrays = _empty(int(capacity), self.K, self.SI, self.SF)
        self.arrays.meta[1] = int(self.keyed)

    def __getattr__(self, name: str):
        """Array fields (``tree.N``) and payload columns by name (``tree.done``, ``tree.X``)."""
        d = self.__dict__
        if "arrays" not in d or name.startswith("_"):
            raise AttributeError(name)
        if name in TreeArrays._fields:
            return getattr(d["arrays"], name)
        if name in d["_ints"]:
            return d["arrays"].ipay[:, d["_ints"][name]]
        if name in d["_floats"]:
            return d["arrays"].fpay[:, d["_floats"][name]]
        raise AttributeError(name)

    @property
    def T(self) -> TreeArrays:
        return self.arrays

    @property
    def capacity(self) -> int:
        return len(self.arrays.parent)

    @property
    def size(self) -> int:
        return int(self.arrays.meta[0])

    def _alloc(self, cap: int, keep: bool) -> None:
        fresh = _empty(cap, self.K, self.SI, self.SF)
        if keep:
            used = self.size
            fresh.meta[:] = self.arrays.meta
            for new, old in zip(fresh[1:], self.arrays[1:]):
                new[:used] = old[:used]
        fresh.meta[1] = int(self.keyed)
        self.arrays = fresh

    def ensure_free(self, need: int, limit: int | None = None) -> None:
        """Grow (doubling, at most ``limit`` rows when given) so that ``need`` more nodes fit."""
        if self.size + need > self.capacity:
            cap = max(self.size + need, 2 * self.capacity)
            if limit is not None:
                cap = min(cap, max(limit, self.size + need))
            self._alloc(cap, keep=True)

    def add_root(self, action: int = -1, ints=(), floats=None, fresh: bool = False) -> int:
        """Add a root node (``fresh``: forget every other node first); returns its id."""
        if fresh:
            self._alloc(self.capacity, keep=False)
        self.ensure_free(1)
        v = int(new_root(self.arrays, action))
        for i, x in enumerate(ints):
            self.arrays.ipay[v, i] = x
        if floats is not None:
            self.arrays.fpay[v, : len(floats)] = floats
        return v

    def slot(self, v: int, j: int) -> int:
        """The child slot of ``v``'s ``j``-th candidate."""
        return int(self.arrays.order[v, j]) if self.keyed else j

    def child(self, v: int, label: int) -> int:
        """The child of ``v`` by the edge labelled ``label``, or -1."""
        a = self.arrays
        for j in range(max(int(a.nexp[v]), 0)):
            if int(a.order[v, j]) == label:
                return int(a.children[v, self.slot(v, j)])
        return -1

    def expanded(self, v: int) -> list[tuple[int, int]]:
        """(label, child id) of ``v``'s expanded children, in expansion order."""
        a = self.arrays
        out = []
        for j in range(max(int(a.nexp[v]), 0)):
            u = int(a.children[v, self.slot(v, j)])
            if u >= 0:
                out.append((int(a.order[v, j]), u))
        return out

    def reuse(self, root: int, max_nodes: int, min_capacity: int = 0) -> int:
        """Keep at most ``max_nodes`` nodes of ``root``'s subtree (breadth first); the new root is 0.
        Dropped children go back to their parent's untried candidates. The arrays are reallocated to
        the present capacity, or with ``min_capacity`` to twice what is kept (at least that)."""
        old = self.arrays
        max_nodes = max(1, int(max_nodes))
        cap = self.capacity
        if min_capacity:
            cap = max(min_capacity, 2 * int(subtree_size(old, root, max_nodes)))
        self.arrays = _empty(cap, self.K, self.SI, self.SF)
        self.arrays.meta[1] = int(self.keyed)
        compact(old, self.arrays, root, max_nodes)
        return 0


# ----------------------------------------------------------------------------- the leaf model protocol
def begin(M, T):
    """Start one iteration (resample, clear scratch); False: no room for one, stop the chunk."""
    raise NotImplementedError


def is_terminal(M, T, v, d):
    """True when node ``v`` (``d`` edges below the root) ends the descent."""
    raise NotImplementedError


def init_node(M, T, v):
    """List ``v``'s candidate edges in ``T.order[v, :T.norder[v]]``, in expansion order."""
    raise NotImplementedError


def expand(M, T, v, u):
    """Fill the new child ``u`` of ``v`` (``T.action[u]`` is its label): payload and ``T.edge[u]``."""
    raise NotImplementedError


def step(M, T, u, d):
    """The descent takes the edge into ``u`` (``d`` edges below the root before it); returns the
    edge's sampled cost (0.0 for deterministic models)."""
    raise NotImplementedError


def leaf_value(M, T, v, d):
    """Cost to go from the leaf ``v``, ``d`` edges below the root."""
    raise NotImplementedError


def end(M, T, leaf):
    """Finish one iteration (undo the marks of the path)."""
    raise NotImplementedError


HOOKS = {"begin": begin, "is_terminal": is_terminal, "init_node": init_node, "expand": expand, "step": step,
         "leaf_value": leaf_value, "end": end}


def _begin_true(M, T):
    return True


def _expand_nothing(M, T, v, u):
    return None


def _step_zero(M, T, u, d):
    return 0.0


def _end_nothing(M, T, leaf):
    return None


def leaf_model(cls, **hooks) -> type:
    """Register the jitted ``hooks`` (names as in ``HOOKS``) for the leaf model class ``cls`` (a
    ``NamedTuple``); ``begin`` defaults to True, ``expand`` and ``end`` to nothing, ``step`` to cost 0.

    The hooks are inlined at numba IR level into the kernels: a jitted call takes a new reference to
    every array of its arguments (an atomic incref and decref each), and the model and the tree hold
    30-50 arrays, which made the calls cost more than the search itself."""
    unknown = set(hooks) - set(HOOKS)
    if unknown:
        raise ValueError(f"unknown leaf model hooks {sorted(unknown)}; expected {sorted(HOOKS)}")
    defaults = {"begin": _begin_true, "expand": _expand_nothing, "end": _end_nothing, "step": _step_zero}
    missing = set(HOOKS) - set(hooks) - set(defaults)
    if missing:
        raise ValueError(f"leaf model {cls.__name__} lacks hooks {sorted(missing)}")
    for name, stub in HOOKS.items():
        fn = hooks.get(name, defaults.get(name))
        impl = getattr(fn, "py_func", fn)

        def typer(*args, _impl=impl):
            if getattr(args[0], "instance_class", None) is cls:
                return _impl

        overload(stub, strict=False, jit_options={"cache": True}, inline="always")(typer)
    return cls


# ----------------------------------------------------------------------------- kernels
# Speed note: every ``T.field`` (and ``M.field``) read of a named tuple of arrays is a new reference
# to the array (an atomic NRT incref and decref) that numba's refcount pruning does not remove inside
# loops. So the public kernels read the fields once per call and hand the arrays to one array-level
# implementation (``_clear_arrays``, ``_add_child_arrays``, ``_select``, ``_iterate``).
@nb.njit(cache=True, inline="always")
def _clear_arrays(N, W, best, edge, esum, nexp, norder, order, children, v):
    """Reset row ``v``: no visits, no candidates listed, no children."""
    N[v] = 0
    W[v] = 0.0
    best[v] = INF
    edge[v] = 0.0
    esum[v] = 0.0
    nexp[v] = -1
    norder[v] = 0
    for b in range(children.shape[1]):
        children[v, b] = -1
        order[v, b] = -1


@nb.njit(cache=True)
def new_root(T, action):
    """Append a parentless node; returns its id."""
    v = T.meta[0]
    T.meta[0] += 1
    T.parent[v] = -1
    T.action[v] = action
    T.depth[v] = 0
    _clear_arrays(T.N, T.W, T.best, T.edge, T.esum, T.nexp, T.norder, T.order, T.children, v)
    return v


@nb.njit(cache=True, inline="always")
def slot_of(T, v, j):
    """The child slot of ``v``'s ``j``-th candidate."""
    return T.order[v, j] if T.meta[1] == 1 else j


@nb.njit(cache=True, inline="always")
def _add_child_arrays(meta, parent, action, depth, N, W, best, edge, esum, nexp, norder, order, children, v, j):
    """``add_child`` on the tree's arrays."""
    u = meta[0]
    meta[0] += 1
    parent[u] = v
    action[u] = order[v, j]
    depth[u] = depth[v] + 1
    _clear_arrays(N, W, best, edge, esum, nexp, norder, order, children, u)
    children[v, order[v, j] if meta[1] == 1 else j] = u
    return u


@nb.njit(cache=True, inline="always")
def add_child(T, v, j):
    """Append the child of ``v`` for its ``j``-th candidate (payload left to the model)."""
    return _add_child_arrays(T.meta, T.parent, T.action, T.depth, T.N, T.W, T.best, T.edge, T.esum, T.nexp,
                             T.norder, T.order, T.children, v, j)


@nb.njit(cache=True)
def sort_candidates(acts, keys, m):
    """Insertion sort of the first ``m`` candidates by key (stable: ties keep their order)."""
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


@nb.njit(cache=True, inline="always")
def write_candidates(order, norder, nexp, v, labels, m):
    """``set_candidates`` on the tree's arrays, for a model kernel that takes them."""
    for j in range(m):
        order[v, j] = labels[j]
    norder[v] = m
    nexp[v] = 0


@nb.njit(cache=True)
def set_candidates(T, v, labels, m):
    """``init_node``'s last step: ``labels[:m]`` become ``v``'s candidates, none expanded yet."""
    write_candidates(T.order, T.norder, T.nexp, v, labels, m)


@nb.njit(cache=True, inline="always")
def _select(N, W, edge, children, order, keyed, nexp_v, v, c_uct, scale):
    """``select`` on the tree's arrays (read once by the caller)."""
    lnN = np.log(max(N[v], 1))
    bu = -1
    bs = INF
    for j in range(nexp_v):
        u = children[v, order[v, j] if keyed else j]
        if u < 0:
            continue
        q = (edge[u] + W[u] / N[u]) / scale
        sc = q - c_uct * np.sqrt(lnN / N[u])
        if sc < bs:
            bs = sc
            bu = u
    return bu


@nb.njit(cache=True)
def select(T, v, c_uct, scale):
    """UCT child of ``v`` minimising normalised mean cost minus the exploration bonus (-1: none)."""
    return _select(T.N, T.W, T.edge, T.children, T.order, T.meta[1] == 1, T.nexp[v], v, c_uct, scale)


WHOLE, DESCENT, BACKUP = 0, 1, 2  # what one call of ``_iterate`` does


@nb.njit(cache=True, inline="always")
def _iterate(T, M, root, n_iter, c_uct, scale, max_depth, esamp, part, leaf, value):
    """The engine's one loop. ``part`` WHOLE: up to ``n_iter`` iterations (``run``), returns (iterations
    done, root, 0, False). DESCENT: the descent of one iteration the driver began (``descend``),
    returns (0, leaf, edges below the root, dead). BACKUP: ``value`` backed up from ``leaf`` and the
    iteration ended (``finish``). ``esamp`` of length 0: no sampled edge costs.

    One loop serves all three because the tree's arrays are read into locals once per call, outside
    it, and the models' hooks see the caller's ``T`` and ``M``: a helper inlined per iteration copies
    what it is given (an NRT incref and decref of each array, ~5% of the exact model's search)."""
    meta, parent, action, depth = T.meta, T.parent, T.action, T.depth
    N, W, best, edge, esum = T.N, T.W, T.best, T.edge, T.esum
    nexp, norder, order, children = T.nexp, T.norder, T.order, T.children
    cap = len(parent)
    keyed = meta[1] == 1
    sampled = len(esamp) > 0
    for it in range(n_iter):
        if part == WHOLE and (meta[0] + 2 > cap or not begin(M, T)):
            return it, root, 0, False
        v = leaf
        g = value
        if part != BACKUP:
            sc = scale
            if sc <= 0.0:
                sc = W[root] / N[root] if N[root] > 0 else 1.0
                if not sc > 0.0:
                    sc = 1.0
            v = root
            d = 0
            fresh = False
            dead = False
            while True:
                if is_terminal(M, T, v, d) or fresh or d >= max_depth:
                    break
                if nexp[v] < 0:
                    init_node(M, T, v)
                if nexp[v] < norder[v]:
                    j = nexp[v]
                    nexp[v] += 1
                    u = _add_child_arrays(meta, parent, action, depth, N, W, best, edge, esum, nexp, norder,
                                          order, children, v, j)
                    expand(M, T, v, u)
                    fresh = True
                else:
                    u = _select(N, W, edge, children, order, keyed, nexp[v], v, c_uct, sc)
                    if u < 0:
                        dead = True
                        break
                esamp[d] = step(M, T, u, d)
                d += 1
                v = u
            if part == DESCENT:
                return 0, v, d, dead
            leaf = v
            g = INF if dead else leaf_value(M, T, v, d)
        while True:  # back up (see the module docstring)
            e = 0.0
            if sampled and v != root:
                e = esamp[depth[v] - depth[root] - 1]
            r = g + e
            N[v] += 1
            W[v] += r
            esum[v] += e
            if r < best[v]:
                best[v] = r
            if v == root:
                break
            g = r + edge[v]
            v = parent[v]
        end(M, T, leaf)
    return n_iter, root, 0, False


@nb.njit(cache=True, inline="always")
def descend(T, M, root, c_uct, scale, max_depth, esamp):
    """Selection and expansion of one iteration (after ``begin``): returns (leaf, edges below the
    root, dead). ``esamp[d]`` receives the sampled cost of the ``d``-th edge; ``dead``: a node with
    no candidate (cannot happen on a feasible instance)."""
    _, leaf, d, dead = _iterate(T, M, root, 1, c_uct, scale, max_depth, esamp, DESCENT, root, 0.0)
    return leaf, d, dead


@nb.njit(cache=True)
def start(T, M):
    """``begin`` for a driver that values leaves itself (a Python rollout): False = no room."""
    return begin(M, T)


@nb.njit(cache=True)
def finish(T, M, leaf, value, root, esamp):
    """Back ``value`` up from ``leaf`` to ``root`` and ``end`` the iteration, for a driver that values
    leaves itself; ``esamp`` as ``descend`` left it (length 0: no sampled edge costs)."""
    _iterate(T, M, root, 1, 0.0, 0.0, 0, esamp, BACKUP, leaf, value)


@nb.njit(cache=True)
def run(T, M, root, n_iter, c_uct, scale, max_depth):
    """Up to ``n_iter`` whole iterations; stops early (returns the iterations done) when fewer than
    two free node rows are left or ``begin`` says no."""
    esamp = np.zeros(max(max_depth, 0) + 1)
    return _iterate(T, M, root, n_iter, c_uct, scale, max_depth, esamp, WHOLE, root, 0.0)[0]


@nb.njit(cache=True)
def subtree_size(T, root, max_nodes):
    """Nodes of ``root``'s subtree, breadth first, at most ``max_nodes`` (what ``compact`` keeps)."""
    queue = np.empty(max_nodes, dtype=np.int64)
    queue[0] = root
    head = 0
    tail = 1
    while head < tail and tail < max_nodes:
        v = queue[head]
        head += 1
        for j in range(max(T.nexp[v], 0)):
            u = T.children[v, slot_of(T, v, j)]
            if u >= 0 and tail < max_nodes:
                queue[tail] = u
                tail += 1
    return tail


@nb.njit(cache=True)
def compact(old, new, root, max_nodes):
    """Copy ``root``'s subtree, breadth first and at most ``max_nodes`` nodes, into ``new`` (root ->
    0). Dropped children go back to their parent's untried candidates. Returns the nodes kept."""
    queue = np.empty(max(1, min(max_nodes, old.meta[0])), dtype=np.int64)
    queue[0] = root
    newid = np.full(old.meta[0], -1, dtype=np.int64)
    newid[root] = 0
    head = 0
    tail = 1
    while head < tail:
        v = queue[head]
        head += 1
        for j in range(max(old.nexp[v], 0)):
            u = old.children[v, slot_of(old, v, j)]
            if u >= 0 and tail < len(queue):
                newid[u] = tail
                queue[tail] = u
                tail += 1
    for q in range(tail):
        v = queue[q]
        new.parent[q] = newid[old.parent[v]] if q > 0 else -1
        new.action[q] = old.action[v]
        new.depth[q] = old.depth[v]
        new.N[q] = old.N[v]
        new.W[q] = old.W[v]
        new.best[q] = old.best[v]
        new.edge[q] = old.edge[v] if q > 0 else 0.0
        new.esum[q] = old.esum[v]
        new.ipay[q] = old.ipay[v]
        new.fpay[q] = old.fpay[v]
        new.norder[q] = old.norder[v]
        for b in range(old.order.shape[1]):
            new.order[q, b] = -1
            new.children[q, b] = -1
        if old.nexp[v] < 0:
            new.nexp[q] = -1
            continue
        m = 0
        for j in range(old.nexp[v]):  # kept children first, in their order
            u = old.children[v, slot_of(old, v, j)]
            if u >= 0 and newid[u] >= 0:
                new.order[q, m] = old.order[v, j]
                new.children[q, slot_of(new, q, m)] = newid[u]
                m += 1
        new.nexp[q] = m
        for j in range(old.norder[v]):  # then dropped and untried candidates
            u = old.children[v, slot_of(old, v, j)] if j < old.nexp[v] else -1
            if j >= old.nexp[v] or u < 0 or newid[u] < 0:
                new.order[q, m] = old.order[v, j]
                m += 1
    new.meta[0] = tail
    return tail


__all__ = ["Tree", "TreeArrays", "leaf_model", "HOOKS", "begin", "is_terminal", "init_node", "expand", "step",
           "leaf_value", "end", "new_root", "add_child", "select", "descend", "run", "start", "finish", "compact",
           "subtree_size", "sort_candidates", "set_candidates", "write_candidates", "slot_of"]
