"""The bound that needs no static port model: cheap enough for every floor, anytime, priced by its size.

On a floor whose port fields do not fit the budget (issue 20: 400x400/1000, 1000x1000/1000 at
2 s), a bound still comes from two relaxations of every plan's travel, each a lower bound:

* **Box-octile legs.** Every leg joins a port of one item to a port of another; the ports of an
  item lie in the bounding box of its port set, and the octile distance between two cells is at
  least the octile distance of the gaps between their boxes (octile distance only grows with
  |dx| and |dy|, and walls only lengthen paths). So ``box_job_matrix`` gives a job matrix below
  the static one (``relaxations.job_matrix``) in O(n^2) array operations, with no field and no
  pass over port pairs (``relaxations.octile_job_model`` makes n^2 P^2 octile distances: 0.6 s of
  CPU at n = 1000, where this takes 0.02 s; on the issue's floors both give the same bound).
* **The assignment relaxation, anytime.** ``hungarian.ChunkedAssignment`` adds rows in chunks;
  after any chunk its column potentials give a valid dual bound (at zero rows: the reduced
  matrix's), and after the last the assignment's value.

``OctileBound`` holds both; ``octile_bound_s`` prices the matrix and ``row_s`` a chunk of rows, so a
planner always affords the matrix and its reduced-matrix bound, and buys rows with the time it has.
"""

from __future__ import annotations

import math
import time
from typing import Callable, Optional

import numpy as np

from tidyplan.search.bounds.hungarian import ChunkedAssignment
from tidyplan.search.bounds.ports import port_sets

SQRT2 = float(np.sqrt(2.0))
#: Relative safety margin subtracted from the bound's float sum.
SAFETY = 1e-10
#: Rows per chunk of the assignment (the clock is read between chunks).
CHUNK = 50


def octile_bound_s(n: int) -> float:
    """Seconds of ``OctileBound``'s setup (ports, the box-octile job matrix, the reduced-matrix dual)
    for n jobs: 0.06 s of CPU at n = 1000 (400x400/1000) on the 2-core dev machine under load 6,
    priced with a 2x margin."""
    return 1.2e-7 * n * n + 0.005


def row_s(n: int) -> float:
    """Seconds of one assignment row at n jobs (a shortest augmenting path over the dense matrix): the
    whole assignment from the column minima took 0.2 s of CPU at n = 1000 (400x400/1000, load 6),
    priced with a 2.5x margin; the planner re-prices each chunk by the last one."""
    return 5e-10 * n * n + 1e-6


def _boxes(sets: list) -> np.ndarray:
    """[k, 4] (x0, x1, y0, y1) bounding boxes of cell sets given as (x, y) arrays; NaN where empty."""
    out = np.full((len(sets), 4), np.nan)
    for i, (x, y) in enumerate(sets):
        if len(x):
            out[i] = (x.min(), x.max(), y.min(), y.max())
    return out


def _box_octile(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """[len(a), len(b)] least octile distance between boxes (inf where either is empty)."""
    gx = np.maximum(0.0, np.maximum(b[None, :, 0] - a[:, None, 1], a[:, None, 0] - b[None, :, 1]))
    gy = np.maximum(0.0, np.maximum(b[None, :, 2] - a[:, None, 3], a[:, None, 2] - b[None, :, 3]))
    lo = np.minimum(gx, gy)
    d = np.maximum(gx, gy) - lo + lo * SQRT2
    return np.where(np.isnan(d), np.inf, d)


def box_job_matrix(world, comp: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(start_to_job[n], job_to_job[n, n], carry[n]) in cells, each at most the least static distance
    between the port sets it joins (``relaxations.job_matrix``'s layout: row i is where job i ends,
    column j where job j starts; the diagonal is inf)."""
    w = world.width
    op, rp = port_sets(world, comp)
    xy = lambda cells: (np.asarray(cells, dtype=np.int64) % w, np.asarray(cells, dtype=np.int64) // w)  # noqa: E731
    ob = _boxes([xy(p) for p in op])
    rb = _boxes([xy(p) for p in rp])
    sx, sy = world.start % w, world.start // w
    start = _box_octile(np.array([[sx, sx, sy, sy]], dtype=float), ob)[0]
    RO = _box_octile(rb, ob)                                # receptacle -> object
    OO = _box_octile(ob, ob)                                # object -> object
    toss = np.asarray(world.obj_toss, dtype=bool)
    rec = np.asarray(world.obj_rec, dtype=np.int64)
    n = len(toss)
    d = np.where(toss[:, None], OO, RO[np.where(toss, 0, rec)] if len(rb) else np.inf)
    carry = np.zeros(n)
    if len(rb):
        carry = np.where(toss, 0.0, RO[np.where(toss, 0, rec), np.arange(n)])
    np.fill_diagonal(d, np.inf)
    return start, d, carry


def grouped_dual(W: np.ndarray, v: np.ndarray, groups: list) -> float:
    """A lower bound on every assignment of ``W`` for any column potentials ``v``: the dual value
    (sum v + each row's least reduced entry), except that each group of rows (disjoint index arrays:
    the place jobs of one receptacle, whose rows are equal but for their own diagonal) is charged
    the sum of its ``len(group)`` smallest entries of (the rows' elementwise minimum - v): a group's
    rows take distinct columns in every assignment and each row is at least that minimum, so this
    holds for any rows."""
    single = np.ones(W.shape[0], dtype=bool)
    for g in groups:
        single[g] = False
    total = float(v.sum())
    if single.any():
        total += float((W[single] - v[None, :]).min(axis=1).sum())
    for g in groups:
        common = W[g].min(axis=0) - v
        total += float(np.partition(common, len(g) - 1)[: len(g)].sum())
    return total


class OctileBound:
    """The octile bound of ``world`` (module doc), anytime: ``run`` adds assignment rows while its
    time lasts; ``lower_bound`` is the carries plus the dual value so far (cells)."""

    def __init__(self, world, comp: np.ndarray, *, clock: Callable[[], float]):
        self.clock = clock
        start, d, carry = box_job_matrix(world, comp)
        n = len(start)
        self.n = n
        W = np.full((n + 1, n + 1), np.inf)
        W[:n, :n] = d
        W[:n, n] = 0.0      # a job may be last
        W[n, :n] = start    # the start's one successor
        self.carry = float(carry.sum())
        toss = np.asarray(world.obj_toss, dtype=bool)
        self.groups = [np.nonzero(~toss & (np.asarray(world.obj_rec) == r))[0] for r in range(len(world.rec_cell))]
        self.groups = [g for g in self.groups if len(g) > 1]
        self.asg = ChunkedAssignment(W)
        self.row_s = row_s(n)  # the next row's price (then the last chunk's measured speed)
        self.lower_bound = self._value()

    def _value(self) -> float:
        dual = self.asg.bound()
        if not self.asg.done:  # the groups' distinct columns, until the assignment itself is done
            dual = max(dual, grouped_dual(self.asg.W, self.asg.vv[1:], self.groups))
        total = self.carry + dual
        if not math.isfinite(total):
            return 0.0  # an item with no reachable port: the planner never gets here
        return max(0.0, total - SAFETY * abs(total))

    @property
    def method(self) -> str:
        if self.asg.done:
            return "assignment on box-octile legs (no static port model)"
        return f"assignment dual on box-octile legs, {self.asg.rows_done} of {self.n + 1} rows (no static port model)"

    def run(self, seconds: Optional[float] = None) -> float:
        """Assignment rows until all are done or the next chunk (priced by the last) would not end
        within ``seconds`` (None: all of them); returns the bound. One clock read per chunk, none
        when not even one row fits or all are asked for."""
        if self.asg.done or (seconds is not None and seconds < self.row_s):
            return self.lower_bound
        if seconds is None:  # no clock read at all
            self.asg.run(self.n + 1)
            self.lower_bound = max(self.lower_bound, self._value())
            return self.lower_bound
        now = t0 = self.clock()
        while not self.asg.done:
            rows = CHUNK
            if seconds is not None:
                rows = min(rows, int((seconds - (now - t0)) / self.row_s))
                if rows <= 0:
                    break
            self.asg.run(rows)
            t = self.clock()
            self.row_s = max(1e-7, (t - now) / rows)
            now = t
        self.lower_bound = max(self.lower_bound, self._value())
        return self.lower_bound


def octile_bound(world, comp: np.ndarray, seconds: Optional[float] = None, *,
                 clock: Callable[[], float] = time.perf_counter) -> tuple[float, str]:
    """(a certified lower bound in cells on every plan's travel, how): ``OctileBound`` run once."""
    if world.n_objects == 0:
        return 0.0, "none"
    ob = OctileBound(world, comp, clock=clock)
    ob.run(seconds)
    return ob.lower_bound, ob.method
