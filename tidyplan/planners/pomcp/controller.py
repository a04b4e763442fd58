"""pomcp's controller: decide a macro at each macro boundary by MCTS on belief particles.

A decision (``_search``) builds the root of ``tidyplan.planners.pomcp.model.BeliefMacros`` from
the view (known jobs, the belief, region cells), runs the engine's ``run`` kernel in chunks until
the per-decision budget is spent, and takes the root child with the most visits (ties: least mean
cost). The macro is then followed move by move; it is dropped and a new decision made when a new
object becomes known, after a deviation (noise), or when a look's cell no longer sees a wanted
cell. While carrying, the controller drives to the receptacle and places (nothing to decide).
Once every object is known (``count_known``) the rest is the fully observed problem and is handed
to ``ordering`` on the known floor, re-planned after a deviation; with ``count_known: false``, when
the search has nothing left to do, the frontier rule looks at what is left.

Tree reuse: when a macro ends with nothing new seen (the observation the tree's edge assumed),
the subtree of the taken child is kept (at most ``reuse_nodes`` nodes, breadth first) as the next
root; otherwise the tree is rebuilt. The tree never holds more than ``max_nodes`` nodes.
"""

from __future__ import annotations

import math
import time
from typing import Optional

import numpy as np

from tidyplan.model.actions import PICK0
from tidyplan.errors import PlannerRefusedError
from tidyplan.model.belief import ParticleBelief, reachable_support
from tidyplan.model.limits import human_bytes, memory_limit
from tidyplan.model.observe import Observe
from tidyplan.model.paths import distance_field, moves_along, nearest_reach_cell, pairs_fit, path_to, static_pairs
from tidyplan.model.world import World
from tidyplan.planners.base import Budget
from tidyplan.planners.explore.controller import ExploreController, drop_stale, greedy_cover, rest_budget
from tidyplan.planners.ordering import OrderingPlanner
from tidyplan.planners.pomcp.model import BeliefMacros, baselines, root_estimate, sample_rows
from tidyplan.planners.pomcp.sight import step_gains
from tidyplan.search.tree import Tree, run

#: Iterations per engine call between budget checks (and particles drawn per metered piece).
CHUNK = 32
#: Bytes of one paired particle per unseen object (cell int64, toss bool, receptacle int64) ...
PARTICLE_OBJECT_BYTES = 17
#: ... and per particle (its control-variate baseline, float64).
PARTICLE_BYTES = 8


def decision_bytes(rows: int, unseen: int, place_fields: int, n_cells: int) -> int:
    """Bytes of one decision's set-up: a paired set of ``rows`` particles of ``unseen`` objects
    and ``place_fields`` known-floor place-leg fields (float32 per cell)."""
    return int(rows) * (int(unseen) * PARTICLE_OBJECT_BYTES + PARTICLE_BYTES) + int(place_fields) * int(n_cells) * 4


#: ``c_explore``'s default (None): this share of the seconds to cross the floor's longer side
#: (80 s on explore.yaml's 50x50 floor, where 80 was tuned; 8 s on a 5x5 home).
EXPLORE_SIDE_SHARE = 0.36


def explore_seconds(c_explore: Optional[float], m: World) -> float:
    """The leaf's seconds per still-unseen object: ``c_explore``, or where None the map's scale
    (``EXPLORE_SIDE_SHARE`` of the longer side's travel), since what finding an object costs beyond
    driving to it grows with the floor."""
    if c_explore is not None:
        return float(c_explore)
    return EXPLORE_SIDE_SHARE * max(m.width, m.height) * float(m.s_per_cell)


class ParticleSet:
    """One decision's paired particle set, drawn in order from the controller's stream as rows are
    asked for (``grow``): a set of ``cap`` rows costs memory and time only for the rows used."""

    def __init__(self, pool: np.ndarray, u: int, p_toss: float, n_rec: int, rng: np.ndarray, cap: int):
        self.pool, self.u, self.p_toss, self.n_rec, self.rng, self.cap = pool, int(u), float(p_toss), int(n_rec), rng, int(cap)
        first = max(1, min(self.cap, 1024))
        self.cells = np.zeros((first, self.u), np.int64)
        self.toss = np.zeros((first, self.u), np.bool_)
        self.rec = np.zeros((first, self.u), np.int64)
        self.base = np.zeros(first)
        self.rows = 0

    def grow(self, n: int) -> bool:
        """Draw rows up to ``min(n, cap)``; True when the arrays were reallocated."""
        n = min(int(n), self.cap)
        if n <= self.rows:
            return False
        grew = n > len(self.cells)
        if grew:
            size = min(self.cap, max(n, 2 * len(self.cells)))
            for name in ("cells", "toss", "rec", "base"):
                old = getattr(self, name)
                new = np.zeros((size,) + old.shape[1:], old.dtype)
                new[:self.rows] = old[:self.rows]
                setattr(self, name, new)
        sample_rows(self.pool, self.u, self.p_toss, self.n_rec, self.rng, self.cells, self.toss, self.rec, self.rows, n)
        self.rows = n
        return grew

    def into(self, M: BeliefMacros) -> BeliefMacros:
        """``M`` holding this set's arrays."""
        return M._replace(pcell=self.cells, ptoss=self.toss, prec=self.rec, pbase=self.base)


def followable(view, M: BeliefMacros, rep: np.ndarray, label: int) -> bool:
    """Whether root macro ``label`` can be followed in ``view``: a job of a known object on the
    floor whose receptacle is reachable once lifted, or a look at a region that has a cell."""
    if label < M.n:
        return label < view.n_known and view.status[label] == 0 and M.st0[label] != 3
    return rep[label - M.n] >= 0


class PomcpController:
    """One episode of ``pomcp`` (see the module docstring); ``params`` is the planner."""

    def __init__(self, map_world: World, observe: Observe, budget: Budget, params):
        self.p = params
        self.budget = budget
        self.map = m = map_world
        self.base = ExploreController(map_world, observe, OrderingPlanner(seed=params.seed, exact_max_s=params.exact_max_s),
                                      budget, name="pomcp")
        b = self.base
        self.want0 = b.observable & b.could_hold
        self.support = reachable_support(m.static_free, m.width, m.height, m.start, m.reach) & b.could_hold
        stand = b.stand
        self.row = np.full(m.n_cells, -1, dtype=np.int64)
        self.row[stand] = np.arange(len(stand))
        if pairs_fit(len(stand)):  # beyond: octile distances in the model
            self.D = static_pairs(m.static_free, m.width, m.height, stand)
        else:
            self.D = np.zeros((1, 1), dtype=np.float32)
        t = b.table
        if t.precomputed:
            self.soff, self.sdata, self.srow = t.off, t.data, t.row_of
        else:
            self.soff, self.sdata, self.srow = np.zeros(1, np.int64), np.zeros(1, np.int32), np.full(m.n_cells, -1, np.int64)
        if t.precomputed and params.path_k == 1:
            self.doff, self.ddata = step_gains(self.soff, self.sdata, self.srow, m.width, m.height)
        else:
            self.doff, self.ddata = np.zeros(1, np.int64), np.zeros(1, np.int32)
        tile = max(2 * observe.radius + 1, math.ceil(max(m.width, m.height) / params.tiles))
        xs, ys = np.arange(m.n_cells) % m.width, np.arange(m.n_cells) // m.width
        bx = math.ceil(m.width / tile)
        self.block = (ys // tile) * bx + xs // tile
        self.B = int(bx * math.ceil(m.height / tile))
        self.rmax = int(params.regions)
        if len(stand) <= getattr(params, "cell_looks", 0):  # a small floor: every stand cell is its own look region
            self.block = np.maximum(self.row, 0)
            self.B = len(stand)
            self.rmax = max(self.rmax, int(params.cell_regions))  # neighbouring cells: list more of them
        self.views = np.zeros(0, np.int64)
        if params.looks == "cover" or params.leaf == "tour":  # a greedy cover of the wanted cells, fixed for the episode
            self.views = np.array(greedy_cover(b.table, self.want0, stand, m.width), dtype=np.int64)
        if params.looks == "cover":
            self.B = len(self.views)
        self.c_explore = explore_seconds(params.c_explore, m)
        self.rng = np.array([(params.seed * 7919 + 12345) % (1 << 64)], dtype=np.uint64)
        self.tree: Optional[Tree] = None
        self.n_slots = -1
        self.queue: list[int] = []
        self.kind = ""
        self.label = -1
        self.target = -1
        self.n_known = -1
        self.fresh_obs = True  # something was seen (or went astray) since the last decision
        self._legs_key, self._legs = b"", {}  # the known floor's place-leg fields (``_leg_fields``)
        self._set_pool = np.zeros(0, np.int64)
        self._pset: Optional[ParticleSet] = None
        self.replans = 0
        self.searches = 0
        self.iterations = 0
        self.reused = 0
        self.particles_drawn = 0  # paired particles drawn, all decisions
        self.plan_s = 0.0

    # -- the protocol ------------------------------------------------------------------------
    def notify(self, deviated: bool) -> None:
        if deviated:
            self.queue.clear()
            self.fresh_obs = True

    def act(self, view, budget: Optional[Budget] = None) -> int:
        t0 = time.perf_counter()
        meter = (budget if budget is not None else self.budget).start()
        if drop_stale(self, view, "look", self.base):
            self.fresh_obs = True
        if not self.queue:
            self._decide(view, meter)
        self.plan_s += time.perf_counter() - t0
        return self.queue.pop(0)

    # -- decisions ---------------------------------------------------------------------------
    def _decide(self, view, meter) -> None:
        b = self.base
        if view.carried >= 0:
            b._carry(view)
            self.kind, self.queue = "carry", b.queue
            return
        self.replans += 1
        wanted = b._wanted(view)
        floor = [k for k in range(view.n_known) if view.status[k] == 0]
        all_known = view.n_objects is not None and view.n_known >= view.n_objects
        if all_known or not wanted.any():
            self.tree = None
            if floor and b._tidy(view, floor, rest_budget(meter)):
                self.kind, self.queue = "tidy", b.queue
                return
            if wanted.any() and b._explore(view, wanted, sweep=False):
                self.kind, self.queue, self.target = "look", b.queue, b.target
                return
            b._decide(view, rest_budget(meter))
            self.kind, self.queue = b.kind, b.queue
            return
        if not self._search(view, wanted, meter):
            b._decide(view, rest_budget(meter))
            self.kind, self.queue, self.target = ("look" if b.kind == "explore" else b.kind), b.queue, b.target

    def _regions(self, view, ent, dist, wanted) -> np.ndarray:
        """int64[B]: per block, the enterable reachable cell seeing most wanted cells (ties: nearest,
        then smallest cell index); -1 where none sees any. With ``looks: cover`` the regions are the
        episode's cover viewpoints, each kept while it is enterable, reachable and sees a wanted cell."""
        if self.p.looks == "cover":
            v = self.views
            ok = ent[v] & np.isfinite(dist[v])
            ok[ok] = self.base.sees_wanted(view, v[ok])
            return np.where(ok, v, -1)
        stand = self.base.stand
        cands = stand[ent[stand] & np.isfinite(dist[stand])]
        rep = np.full(self.B, -1, dtype=np.int64)
        if not len(cands):
            return rep
        g = self.base._sync(view).count[cands].astype(np.int64)  # = table.gain(cands, wanted), kept as cells are seen
        ok = g > 0
        cands, g = cands[ok], g[ok]
        if not len(cands):
            return rep
        blk = self.block[cands]
        order = np.lexsort((cands, dist[cands], -g, blk))
        _, first = np.unique(blk[order], return_index=True)
        picked = cands[order[first]]
        rep[self.block[picked]] = picked
        return rep

    def _leg_fields(self, view, ent) -> dict:
        """Per known place object on the floor: travel (cells, float32[C]) from its receptacle's
        reach cells on the known floor ``ent`` with it lifted (the other known objects blocking);
        kept while the known floor stays the same (a new object known, or one done, changes it)."""
        m = self.map
        key = ent.tobytes()
        if self._legs_key != key:
            self._legs_key, self._legs = key, {}
        out = {}
        for k, o in enumerate(view.objects):
            if view.status[k] != 0 or o.toss:
                continue
            f = self._legs.get(k)
            if f is None:
                lifted = ent.copy()
                lifted[o.cell] = True
                src = m.reach_cells(int(m.rec_cell[o.receptacle]), lifted)
                if len(src):
                    f = distance_field(lifted, m.width, m.height, src)[0].astype(np.float32)
                else:
                    f = np.full(m.n_cells, np.inf, dtype=np.float32)
                self._legs[k] = f
            out[k] = f
        return out

    def _model(self, view, wanted, rep, ent: Optional[np.ndarray] = None) -> BeliefMacros:
        m, p = self.map, self.p
        ent = self.base._enterable(view) if ent is None else ent
        n_est = view.n_objects
        belief = ParticleBelief.from_view(self.support, view.seen, view.objects, n_est, len(m.rec_cell))
        n = view.n_known + belief.n_unseen
        st0 = np.zeros(n, np.int8)
        scell, stoss, srec = np.zeros(n, np.int64), np.zeros(n, np.bool_), np.zeros(n, np.int64)
        for k, o in enumerate(view.objects):
            st0[k] = 1 if view.status[k] == 0 else 2
            scell[k], stoss[k], srec[k] = o.cell, o.toss, o.receptacle
        legs = self._leg_fields(view, ent)
        lrow = np.full(n, -1, dtype=np.int64)
        rows = []
        for k, f in legs.items():
            if np.isfinite(f[view.cell]) and self.base.place_leg_sure(view, k, ent, belief.n_unseen, self.p.strand_risk):
                lrow[k] = len(rows)
                rows.append(f)
            else:  # lifted now, it could not be put down (or objects not seen yet might block every way
                st0[k] = 3  # to its receptacle): not a macro until the known floor or the seen cells change
        lfield = np.stack(rows) if rows else np.zeros((1, 1), np.float32)
        u = belief.n_unseen
        K = n + self.B
        # the paired set is drawn by ``_paired_set``, inside the decision's budget; a row until then
        pcell, ptoss, prec = np.zeros((1, u), np.int64), np.zeros((1, u), np.bool_), np.zeros((1, u), np.int64)
        self._set_pool = belief.pool  # the set's own copy of the support (its draws permute it)
        return BeliefMacros(
            w=m.width, h=m.height, reach=m.reach, s=float(m.s_per_cell), row=self.row, D=self.D,
            hasD=self.D.shape[0] > 1, soff=self.soff, sdata=self.sdata, srow=self.srow,
            has_sight=bool(self.base.table.precomputed), doff=self.doff, ddata=self.ddata,
            has_steps=len(self.doff) > 1, radius=int(self.base.table.radius), want0=self.want0,
            root_seen=np.array(view.seen, dtype=np.bool_), seen=np.zeros(m.n_cells, np.bool_), pool=belief.pool,
            p_toss=float(belief.p_toss), n_rec=len(m.rec_cell), n=n, nk=view.n_known, u=u, root_cell=int(view.cell),
            rec_cell=m.rec_cell, st0=st0, st=st0.copy(), scell=scell, stoss=stoss, srec=srec,
            hcell=np.zeros(u, np.int64), htoss=np.zeros(u, np.bool_), hrec=np.zeros(u, np.int64),
            hfound=np.zeros(u, np.bool_), hat=np.full(m.n_cells, -1, np.int64), path_k=int(p.path_k),
            c_tour=float(p.c_tour), tacts=np.zeros(self.B, np.int64), cur=np.zeros(2, np.int64), rep=rep, rmax=self.rmax,
            c_explore=self.c_explore, rollout=p.leaf == "rollout", tour_leaf=p.leaf == "tour",
            cover=self.views if len(self.views) else np.zeros(1, np.int64), acts=np.zeros(K + u, np.int64), keys=np.zeros(K + u), rng=self.rng,
            paired=p.paired > 0, pcell=pcell, ptoss=ptoss, prec=prec, control=p.paired > 0 and p.control,
            pbase=np.zeros(len(pcell)), pn=np.full(1, len(pcell), np.int64), pidx=np.full(1, -1, np.int64),
            lfield=lfield, lrow=lrow)

    def _paired_set(self, M: BeliefMacros, meter) -> BeliefMacros:
        """Draw this decision's paired set into ``M`` (returned), inside the budget ``meter``: at
        most ``paired`` particles, and at most the iterations budget (a simulation uses one).
        Memory is checked first against the project's guard for the largest set the budget allows.
        Without a seconds budget the set is drawn at once; under one it is drawn in pieces of
        ``CHUNK``: with ``control`` together with the root estimates, while less than a quarter of
        the budget is spent (the set in use is those estimated; the rest of the time is the
        search's), without it as the search reaches new rows (``_more_particles``)."""
        bud = meter.budget
        n = min(self.p.paired, bud.iterations) if bud.iterations is not None else self.p.paired
        need = decision_bytes(n, M.u, int((M.lrow >= 0).sum()), self.map.n_cells)
        limit = memory_limit()
        if need > limit:
            per = M.u * PARTICLE_OBJECT_BYTES + PARTICLE_BYTES
            raise PlannerRefusedError(
                f"pomcp: paired {self.p.paired} particles of {M.u} unseen objects need about {human_bytes(need)} per "
                f"decision, over the limit of {human_bytes(limit)} (tidyplan.model.limits.MAX_MODEL_BYTES, or the memory "
                f"available); use paired of at most about {max(1, limit // per)} (or a smaller iterations budget)")
        ps = self._pset = ParticleSet(self._set_pool, M.u, float(M.p_toss), M.n_rec, self.rng, n)
        timed = bud.seconds is not None
        if not timed:
            ps.grow(n)
            M = ps.into(M)
        if M.control:
            done = 0
            while done < n:
                hi = min(n, done + CHUNK)
                if timed and (ps.grow(hi) or done == 0):
                    M = ps.into(M)
                baselines(M, done, hi)
                done = hi
                if timed and meter.elapsed > 0.25 * bud.seconds:
                    break
            n = done
            M.pbase[:n] -= M.pbase[:n].mean()
        elif timed:
            ps.grow(min(n, CHUNK))
            M = ps.into(M)
        M.pn[0] = n
        return M

    def _more_particles(self, M: BeliefMacros, visits: int, n_it: int) -> BeliefMacros:
        """Under a seconds budget without ``control``: draw the rows the next ``n_it`` simulations
        may reach (a root child with ``visits`` or fewer runs on row ``visits`` next)."""
        ps = self._pset
        if ps.grow(visits + n_it) or M.pcell is not ps.cells:
            M = ps.into(M)
        return M

    def _root(self, n: int) -> None:
        """The tree for this decision: the reused subtree of the last macro, or a fresh root."""
        K = n + self.B
        if self.tree is not None and self.n_slots == n and not self.fresh_obs and self.label >= 0:
            child = self.tree.child(0, self.label)
            if child >= 0 and self.tree.N[child] > 0:
                self.tree.reuse(child, self.p.reuse_nodes)
                self.reused += 1
                return
        if self.tree is None or self.n_slots != n:
            self.tree = Tree(width=K, keyed=True, capacity=4096)
            self.n_slots = n
        self.tree.add_root(fresh=True)

    def _decision(self, view, wanted):
        """(model, region cells, known floor, distance field, parents) of this decision's search."""
        m = self.map
        ent = self.base._enterable(view)
        dist, parent = distance_field(ent, m.width, m.height, [view.cell])
        rep = self._regions(view, ent, dist, wanted)
        return self._model(view, wanted, rep, ent), rep, ent, dist, parent

    def _search(self, view, wanted, meter) -> bool:
        """One pomcp decision; False when the search found no macro it can follow now."""
        p = self.p
        M, rep, ent, dist, parent = self._decision(view, wanted)
        lazy = M.paired and not M.control and meter.budget.seconds is not None
        if M.paired:
            M = self._paired_set(M, meter)
        self._root(M.n)
        tree = self.tree
        scale = float(root_estimate(M, 8))
        scale = scale if scale > 0 else 1.0
        self.searches += 1
        first = True
        while first or not meter.exhausted():
            n_it = CHUNK
            if meter.budget.iterations is not None:
                n_it = max(1, min(n_it, meter.budget.iterations - meter.iterations))
            tree.ensure_free(n_it + 2, limit=p.max_nodes)
            if lazy:
                M = self._more_particles(M, int(tree.N[0]), n_it)
            done = int(run(tree.T, M, 0, n_it, p.c_uct, scale, p.max_depth))
            meter.tick(max(done, 1 if first else 0))
            self.iterations += done
            first = False
            if done < n_it:
                break
        self.fresh_obs = False
        if M.paired:
            self.particles_drawn += self._pset.rows
        # the most visited root child this view can follow (ties: least mean cost)
        best, key = -1, None
        for label, u in tree.expanded(0):
            if tree.N[u] <= 0 or not followable(view, M, rep, label):
                continue
            k = (-int(tree.N[u]), float(tree.W[u] / tree.N[u]))
            if key is None or k < key:
                best, key = label, k
        return self._follow(view, M, rep, best, ent, dist, parent)

    def _follow(self, view, M: BeliefMacros, rep, best: int, ent, dist, parent) -> bool:
        """Queue the moves (and pick) of root macro ``best`` (-1: none); False when there is none
        to follow now (the tree is then dropped)."""
        m = self.map
        if best < 0:
            self.tree = None
            return False
        if best < M.n:
            _, end = nearest_reach_cell(m, dist, int(view.objects[best].cell), ent)
            if end is None:
                self.tree = None
                return False
            self.kind, self.queue = "job", moves_along(path_to(parent, end), m.width) + [PICK0 + best]
        else:
            cell = int(rep[best - M.n])
            self.kind, self.target = "look", cell
            self.queue = moves_along(path_to(parent, cell), m.width)
            if not self.queue:
                self.tree = None
                return False
        self.label = best
        return True


__all__ = ["PomcpController", "ParticleSet", "explore_seconds", "decision_bytes", "followable"]
