"""The static port model as a generalized TSP (GTSP): what the ``ortools`` and ``lkh`` peers solve.

``ordering`` searches orders on the static port model (``port_model.StaticModel``), choosing the
approach cells (ports) of every leg jointly. For the peers to compete on the same objective, the
port choice becomes part of their decision: one GTSP node per port option, one cluster per visit.

* a toss job j is one cluster: a node per port b of object j (entered and left there);
* a place job j is two clusters, visited back to back: its object's ports (entered there) and
  its receptacle visit, a node per port q of the receptacle (left there). The only arcs out of
  an object node of a place job go to its own receptacle visit (cost: the carry leg
  ``RO[r, j, q, b]``), and the only arcs into a receptacle visit come from its own object's ports,
  so any GTSP tour keeps the pair together and carries nothing else in between;
* arcs between jobs are the port-to-port distances (``OO`` from a toss port, ``RO`` from a
  receptacle port), the start's arcs ``SO``; the path is open (every node may end it).

A GTSP path (one node per cluster) is then exactly an order plus a port for every handling action,
and its cost is that plan's cost on the static port model; the minimum over ports of an order's
GTSP cost is ``surrogate.tour_cost`` (tests). Nodes: sum of object ports + receptacle ports of
every place job (about 12 per job with reach 1, 1800 on 200x200/150).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from tidyplan.search.port_model import StaticModel


@dataclass(frozen=True)
class Gtsp:
    """Nodes and clusters of the port-level GTSP of one static model.

    Attributes:
        job, kind, port: int64[N] per node: its job, 0 = an object port / 1 = a receptacle port, the
            port index (into ``obj_ports[job]`` or ``rec_ports[rec[job]]``).
        cluster: int64[N] per node; clusters 0..n-1 are the jobs' objects, ``rec_cluster[j]`` (>= n,
            -1 for a toss job) is place job j's receptacle visit.
        members: list of int64 arrays, the nodes of each cluster.
    """

    job: np.ndarray
    kind: np.ndarray
    port: np.ndarray
    cluster: np.ndarray
    rec_cluster: np.ndarray
    members: list

    @property
    def n_nodes(self) -> int:
        return len(self.job)

    @property
    def n_clusters(self) -> int:
        return len(self.members)


def build(sm: StaticModel) -> Gtsp:
    """The GTSP's nodes of a static model (object port nodes of every job, then receptacle visits)."""
    n = len(sm.obj_np)
    job, kind, port, cluster = [], [], [], []
    rec_cluster = np.full(n, -1, dtype=np.int64)
    for j in range(n):
        for b in range(int(sm.obj_np[j])):
            job.append(j), kind.append(0), port.append(b), cluster.append(j)
    c = n
    for j in range(n):
        if not sm.toss[j]:
            rec_cluster[j] = c
            for q in range(int(sm.rec_np[sm.rec[j]])):
                job.append(j), kind.append(1), port.append(q), cluster.append(c)
            c += 1
    cl = np.asarray(cluster, dtype=np.int64)
    members = [np.flatnonzero(cl == k) for k in range(c)]
    return Gtsp(np.asarray(job, dtype=np.int64), np.asarray(kind, dtype=np.int64), np.asarray(port, dtype=np.int64),
                cl, rec_cluster, members)


@nb.njit(cache=True)
def _arc(u, v, job, kind, port, SO, RO, OO, toss, rec):
    """Cost (cells) of the arc u -> v (u < 0: the start); inf where no plan uses it."""
    jv = job[v]
    if u < 0:
        return SO[jv, port[v]] if kind[v] == 0 else np.inf
    ju = job[u]
    if kind[v] == 1:  # into a receptacle visit: only from the own object's ports (the carry leg)
        if kind[u] == 0 and ju == jv:
            return RO[rec[jv], jv, port[v], port[u]]
        return np.inf
    if ju == jv:
        return np.inf
    if kind[u] == 0:
        if not toss[ju]:
            return np.inf  # holding a place object: only its receptacle may follow
        return OO[ju, jv, port[u], port[v]]
    return RO[rec[ju], jv, port[u], port[v]]


@nb.njit(cache=True)
def _dense(job, kind, port, SO, RO, OO, toss, rec, start, C):
    """``_arc`` for every pair, inlined (numba passing the 4-d arrays to a helper per arc is slow)."""
    N = len(job)
    for v in range(N):
        start[v] = SO[job[v], port[v]] if kind[v] == 0 else np.inf
    for u in range(N):
        ju = job[u]
        pu = port[u]
        for v in range(N):
            jv = job[v]
            c = np.inf
            if kind[v] == 1:
                if kind[u] == 0 and ju == jv:
                    c = RO[rec[jv], jv, port[v], pu]
            elif ju != jv:
                if kind[u] == 1:
                    c = RO[rec[ju], jv, pu, port[v]]
                elif toss[ju]:
                    c = OO[ju, jv, pu, port[v]]
            C[u, v] = c


def dense(g: Gtsp, sm: StaticModel) -> tuple[np.ndarray, np.ndarray]:
    """(start[N], C[N, N]): arc costs in cells from the start and between nodes (inf: no arc)."""
    N = g.n_nodes
    start = np.empty(N)
    C = np.empty((N, N))
    _dense(g.job, g.kind, g.port, sm.SO, sm.RO, sm.OO, sm.toss, sm.rec, start, C)
    return start, C


def dense_bytes(sm: StaticModel) -> int:
    """Bytes of ``dense``'s matrix (and about as much again for a solver's integer copy)."""
    n_nodes = int(sm.obj_np.sum()) + int(sum(sm.rec_np[sm.rec[j]] for j in range(len(sm.obj_np)) if not sm.toss[j]))
    return 8 * n_nodes * n_nodes


def path_cost(g: Gtsp, sm: StaticModel, nodes) -> float:
    """Cost (cells) of a GTSP path from the start through ``nodes`` (open at the end)."""
    total, u = 0.0, -1
    for v in nodes:
        total += _arc(np.int64(u), np.int64(v), g.job, g.kind, g.port, sm.SO, sm.RO, sm.OO, sm.toss, sm.rec)
        u = int(v)
    return float(total)


def nodes_of(g: Gtsp, order, entry, exit_=None) -> list[int]:
    """The GTSP path of a job order with the object port ``entry[k]`` of its k-th job and, for a
    place job, the receptacle port ``exit_[k]`` it leaves by."""
    index = {(int(j), int(k), int(p)): i for i, (j, k, p) in enumerate(zip(g.job, g.kind, g.port))}
    out = []
    for k, j in enumerate(order):
        out.append(index[(int(j), 0, int(entry[k]))])
        if g.rec_cluster[j] >= 0:
            out.append(index[(int(j), 1, int(exit_[k]))])
    return out


def read_path(g: Gtsp, nodes) -> tuple[list[int], list[int], list[int]]:
    """(job order, object port of each job, receptacle port of each job or -1) of a GTSP path;
    raises ValueError when the path is not one node per cluster with each place pair together."""
    nodes = [int(v) for v in nodes]
    seen = np.zeros(g.n_clusters, dtype=bool)
    order, entry, exit_ = [], [], []
    for k, v in enumerate(nodes):
        c = int(g.cluster[v])
        if seen[c]:
            raise ValueError(f"GTSP path visits cluster {c} twice")
        seen[c] = True
        if g.kind[v] == 0:
            j = int(g.job[v])
            order.append(j), entry.append(int(g.port[v])), exit_.append(-1)
            if g.rec_cluster[j] >= 0:
                nxt = nodes[k + 1] if k + 1 < len(nodes) else -1
                if nxt < 0 or g.cluster[nxt] != g.rec_cluster[j]:
                    raise ValueError(f"GTSP path leaves place job {j} before its receptacle")
                exit_[-1] = int(g.port[nxt])
    if not seen.all():
        raise ValueError("GTSP path misses a cluster")
    return order, entry, exit_


def best_ports(g: Gtsp, sm: StaticModel, order) -> tuple[float, list[int]]:
    """(cost, GTSP path) of an order with its ports chosen optimally: a layered shortest path over
    the clusters in order (the same minimum as ``surrogate.tour_cost``)."""
    layers = []
    for j in order:
        layers.append(g.members[j])
        if g.rec_cluster[j] >= 0:
            layers.append(g.members[g.rec_cluster[j]])
    if not layers:
        return 0.0, []
    arc = lambda u, v: _arc(np.int64(u), np.int64(v), g.job, g.kind, g.port, sm.SO, sm.RO, sm.OO, sm.toss, sm.rec)  # noqa: E731
    val = np.array([arc(-1, v) for v in layers[0]])
    back = []
    for prev, cur in zip(layers, layers[1:]):
        m = np.array([[val[a] + arc(u, v) for a, u in enumerate(prev)] for v in cur])  # [cur, prev]
        back.append(m.argmin(axis=1))
        val = m.min(axis=1)
    k = int(val.argmin())
    cost = float(val[k])
    path = [int(layers[-1][k])]
    for li in range(len(layers) - 1, 0, -1):
        k = int(back[li - 1][k])
        path.append(int(layers[li - 1][k]))
    return cost, path[::-1]
