"""``mcts`` on large floors: receding-horizon UCT on the static port model, exact evaluation at the end.

``PortSearch`` is what ``MCTSPlanner`` runs with ``model="static"`` (``"auto"`` picks it past the
exact model's size). Steps:

0. with a seconds budget: estimate what steps 1, 2 and 4 cost on this floor (``costs``, from the
   measured seconds per settled cell); when they do not fit in what is left, stop here (the
   planner returns its nearest-first fallback) and say so in ``stats["budget"]["cut"]``;
1. build the port model (``ports.PortModel``: the ordering module's static port distances);
2. the first incumbent: the ordering construction (better of nearest neighbour and cheapest
   insertion) on the model, or the fallback's order when that is cheaper there; the estimate
   of the final exact evaluation is kept in reserve;
3. per decision: grow the tree (``porttree``) at the root for the decision's share of the budget,
   commit the incumbent's next job (with a built-in completion; with a callable or a constant
   leaf value, the child with the least best return), keep the committed child's subtree (bounded);
4. evaluate the committed order exactly and backtrack it into primitive actions (the ordering
   module's evaluator); an order that blocks itself on the real floor is repaired first (blocked
   jobs postponed, ``stats["repaired"]``). Once the search's share of the budget is spent, the
   remaining decisions take the incumbent's order as it stands; an exact evaluation that no longer
   fits is skipped (the fallback is returned).
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from tidyplan.model.mdp import State
from tidyplan.search.bounds import lower_bound_cells
from tidyplan.search.evaluate import evaluator_for
from tidyplan.search.port_bound import certify
from tidyplan.search.surrogate import push
from tidyplan.planners.mcts.costs import SAFETY, box_cells, free_cells, legs_cells, max_ports, node_bytes, port_model_cells, static_bytes
from tidyplan.planners.mcts.policies import CALLABLE, CONST, GREEDY, ORDERING, RANDOM
from tidyplan.planners.mcts.porttree import PORT_CALLABLE, PORT_CONST, leaves, port_tree, root_children, run_chunk
from tidyplan.planners.mcts.search import SearchDriver
from tidyplan.search.tree import Tree, descend, finish, start
from tidyplan.planners.mcts.ports import NEAREST, ORDER, RAND, PortModel, chain_cost, construct_complete, nn_complete

MAX_NODES = 1 << 20        # tree nodes kept at most (about 200 MiB); past it a decision stops searching
KIND = {GREEDY: NEAREST, ORDERING: ORDER, RANDOM: RAND, CONST: PORT_CONST, CALLABLE: PORT_CALLABLE}


class PortSearch(SearchDriver):
    """The static path's runtime of one ``mcts`` planner on one MDP (the port model)."""

    def __init__(self, planner, mdp, rollout, rng: np.ndarray, meter, fallback, rate: float):
        super().__init__(planner, mdp, meter)
        self.rollout = rollout
        self.kind = KIND[rollout.kind]
        self.rng = rng
        self.fb = fallback
        self.rate = rate
        self.sp = self.world.s_per_cell
        self.max_depth = planner.max_depth if planner.max_depth is not None else self.n
        room = planner.max_memory - static_bytes(self.world, planner.width)
        self.max_nodes = int(min(MAX_NODES, max(1024, room // node_bytes(planner.width, max_ports(self.world)))))

    def estimates(self) -> dict:
        """Estimated seconds of the evaluator's flood, the port model, the construction and the exact
        evaluation (with its backtrack) of an order like the fallback's, on this floor."""
        r, w, n = SAFETY * self.rate, self.world, self.n
        P = max_ports(w)
        cached = "order_evaluator" in self.mdp.cache
        return {"evaluator": 0.0 if cached else r * free_cells(w), "port_model": r * port_model_cells(w, self.p.k_near),
                "construction": r * n * n * P, "evaluation": 2.0 * r * (legs_cells(w, self.fb.legs) + box_cells(w, 0.0))}

    def seconds(self, cells: float) -> float:
        """A whole plan's model cells of travel, as seconds of ``t_total`` (handling included)."""
        return float(cells * self.sp + self.world.t_handling)

    # -- the plan ----------------------------------------------------------------------------------
    def plan(self) -> tuple[Optional[list[int]], dict, float]:
        """(actions or None, stats, exact seconds of the actions); None when the budget left no room
        for the search or its evaluation (then the planner's fallback stands)."""
        meter = self.meter
        clock = meter.clock
        n = self.n
        est = self.estimates()
        stats: dict = {"model": "static", "estimates_s": est}
        if meter.deadline is not None and sum(est.values()) > meter.remaining():
            meter.cut(f"static model: port model, search and exact evaluation (about {sum(est.values()):.2g} s) "
                      f"do not fit in the {max(meter.remaining(), 0.0):.2g} s left; the nearest-first fallback")
            return None, stats, math.inf
        t0 = clock()
        self.ev = ev = evaluator_for(self.mdp)
        self.pm = PortModel.build(self.world, ev.comp, self.p.k_near)
        self.model_s = clock() - t0
        self.A = A = self.pm.args
        done = np.zeros(n, dtype=np.bool_)
        x0 = self.pm.start_vector()
        inc = np.empty(max(n, 1), dtype=np.int64)
        inc_cost = np.array([construct_complete(-1, x0, done, n, self.pm.R, *A, inc)])
        stats.update(static_model_s=self.model_s, t_construction=self.seconds(float(inc_cost[0])))
        fb_cells = _chain(self.pm, self.fb.order) if len(self.fb.order) == n else math.inf
        if fb_cells < inc_cost[0]:  # the fallback's order is the better first incumbent
            inc[:n] = self.fb.order
            inc_cost[0] = fb_cells
        # the port model's own seconds per cell (a long run, so a better rate than the calibration's)
        rate = self.model_s / max(port_model_cells(self.world, self.p.k_near), 1.0)
        est["evaluation"] = 2.0 * SAFETY * rate * (legs_cells(self.world, self.fb.legs) + box_cells(self.world, 0.0))
        reserve = est["evaluation"] if meter.deadline is not None else 0.0
        share = max(0.0, float(self.p.bound_share))
        if meter.deadline is not None and share > 0:  # the certified bound's time, after the evaluation
            reserve += share * max(0.0, meter.remaining() - reserve)
        tree = port_tree(self.p.width, self.pm.P)
        root = tree.add_root(-1, floats=x0, fresh=True)
        self.nodes_created += 1
        order: list[int] = []
        root_stats = None
        while len(order) < n:
            left = n - len(order)
            if meter.deadline is not None and meter.remaining() <= reserve and left > 1:
                rest = self._rest(tree, root, done, inc, left)
                order += rest
                meter.cut(f"search: the last {len(rest)} of {n} job decisions took the incumbent's order")
                break
            deadline = self.deadline(left, reserve)
            self.decisions += 1
            self._search(tree, root, done, left, inc, inc_cost, meter.budget.iterations, deadline, clock)
            a = self._commit(tree, root, done, inc, left)
            if root_stats is None:
                root_stats = [{"job": r["job"], "visits": r["visits"],
                               "mean_cost": self.seconds(r["mean"]), "best_cost": self.seconds(r["best"])}
                              for r in root_children(tree, root)]
            root = self._advance(tree, root, a)
            done[a] = True
            order.append(a)
            if left > 1 and int(inc[0]) == a:
                inc[: left - 1] = inc[1:left].copy()
        stats.update(order=order, t_model=self.seconds(_chain(self.pm, order)), root=root_stats or [],
                     table_slots=0, table_capped=self.capped, reranked_decisions=0)
        if meter.deadline is not None and meter.remaining() <= 0.0:
            meter.cut("exact evaluation: the searched order was not evaluated (the deadline had passed)")
            return None, stats, math.inf
        t_ev = clock()
        travel, actions = ev.plan(order)
        stats["repaired"] = actions is None
        if actions is None:  # the order blocks itself on the real floor: postpone the blocked jobs
            if meter.deadline is not None and meter.remaining() < 2.0 * (clock() - t_ev):
                meter.cut("repair: the searched order blocks itself and there is no time to repair it")
                return None, stats, math.inf
            _, fixed = ev.repaired(order)
            travel, actions = ev.plan(fixed)
            stats["order"] = [int(j) for j in fixed]
        stats["t_refined"] = travel * self.sp + self.world.t_handling
        if share > 0:
            self._bound(stats)
        return actions, stats, stats["t_refined"]

    def _bound(self, stats: dict) -> None:
        """The certified lower bound (seconds) of every plan, as ``ordering`` computes it: the
        assignment relaxation, then the port LP (``certify``, LP only: mcts does not search its
        order) on what is left of the budget (10% margin: a HiGHS call stops only at its next check)."""
        meter = self.meter
        clock = meter.clock
        sm = self.pm.sm
        timed = meter.deadline is not None
        t = clock()
        lb, how = lower_bound_cells(sm)
        stats.update(lower_bound_method=how, lower_bound_s=clock() - t)
        secs = 0.9 * meter.remaining() if timed else float(self.p.bound_max_s)
        if secs <= 0.01:
            meter.cut("port bound (no time left)")
        else:
            t = clock()
            res = certify(sm, [int(j) for j in stats["order"]], seconds=secs, clock=clock, exact=False)
            stats["port_bound"] = {"lower_bound_cells": res.lower_bound, "method": res.method, "rounds": res.rounds,
                                   "converged": res.converged, "seconds": clock() - t}
            if not res.converged:
                meter.cut("port bound (LP not converged in the time left)")
            if res.lower_bound > lb:
                lb, stats["lower_bound_method"] = res.lower_bound, res.method
        stats["lower_bound"] = lb * self.sp + self.world.t_handling
        t_total = stats["t_refined"]
        stats["gap_to_lower_bound"] = (t_total - stats["lower_bound"]) / t_total if t_total > 0 else 0.0

    def _rest(self, tree: Tree, root: int, done, inc, left: int) -> list[int]:
        """The jobs still to do, in the incumbent's order (order-building completions), else by the
        nearest-neighbour completion from the root."""
        if self.kind not in (PORT_CALLABLE, PORT_CONST):
            return [int(j) for j in inc[:left]]
        out = np.empty(left, dtype=np.int64)
        nn_complete(int(tree.action[root]), tree.X[root].copy(), done, left, self.pm.R, *self.A, out)
        return [int(j) for j in out]

    # -- one decision ------------------------------------------------------------------------------
    def _search(self, tree: Tree, root: int, done, left: int, inc, inc_cost, iterations, deadline, clock) -> None:
        if left <= 1:
            return
        if self.kind in (PORT_CALLABLE, PORT_CONST):  # no incumbent: a nearest-neighbour completion
            out = np.empty(left, dtype=np.int64)
            togo = nn_complete(int(tree.action[root]), tree.X[root].copy(), done, left, self.pm.R, *self.A, out)
        else:
            togo = float(inc_cost[0])
        scale = float(togo - np.min(tree.X[root]))
        scale = scale if 0.0 < scale < math.inf else 1.0
        const_cells = self.rollout.value / self.sp
        self.grow(iterations, deadline, clock,
                  lambda k: self._chunk(tree, root, done, left, k, scale, const_cells, inc, inc_cost), 256, 1024)

    def _chunk(self, tree: Tree, root: int, done, left: int, want: int, scale: float, const_cells: float, inc,
               inc_cost) -> int:
        """Up to ``want`` iterations (0 once the tree has ``max_nodes`` nodes)."""
        if tree.size + want + 2 > self.max_nodes:
            want = self.max_nodes - tree.size - 2
            if want <= 0:
                self.capped = True
                return 0
        tree.ensure_free(want + 2, self.max_nodes)
        before = tree.size
        if self.kind == PORT_CALLABLE:
            did = self._chunk_callable(tree, root, done, left, want, scale)
        else:
            did = run_chunk(tree, root, done, left, want, self.p.c, scale, self.max_depth, self.kind, const_cells,
                            self.rng, self.pm.R, inc, inc_cost, self.A)
            if self.kind != PORT_CONST:
                self.rollout_calls += did
        self.nodes_created += tree.size - before
        return did

    def _chunk_callable(self, tree: Tree, root: int, done, left: int, chunk: int, scale: float) -> int:
        fn = self.rollout.fn
        T = tree.T
        M = leaves(root, done, left, PORT_CALLABLE, 0.0, self.rng, self.pm.R, self.A, np.empty(1, np.int64),
                   np.zeros(1))
        esamp = np.zeros(self.max_depth + 1)
        for _ in range(chunk):
            start(T, M)
            leaf, _, _ = descend(T, M, root, self.p.c, scale, self.max_depth, esamp)
            rest = left - int(tree.depth[leaf] - tree.depth[root])
            value = float(np.min(tree.X[leaf]))
            if rest > 0:
                mask = sum(1 << int(j) for j in np.flatnonzero(done))
                cell = self._exit_cell(int(tree.action[leaf]), int(np.argmin(tree.X[leaf])))
                togo = float(fn(self.mdp, State(cell, mask, -1)))
                value += (togo - float(self.pm.hand[~done].sum())) / self.sp
                self.rollout_calls += 1
            finish(T, M, leaf, value, root, esamp)
        return chunk

    def _exit_cell(self, last: int, port: int) -> int:
        sm = self.pm.sm
        if last < 0:
            return int(self.world.start)
        if sm.toss[last]:
            return int(sm.obj_ports[last, port])
        return int(sm.rec_ports[sm.rec[last], port])

    def _commit(self, tree: Tree, root: int, done, inc, left: int) -> int:
        """The incumbent's next job (order-building completions), else the root child with the least
        best return (ties: more visits, then expansion order)."""
        if self.kind not in (PORT_CALLABLE, PORT_CONST):
            return int(inc[0])
        best = None
        for s, (job, u) in enumerate(tree.expanded(root)):
            if tree.N[u] > 0:
                key = (round(float(tree.best[u]), 9), -int(tree.N[u]), s)
                if best is None or key < best[0]:
                    best = (key, job)
        if best is not None:
            return best[1]
        out = np.empty(left, dtype=np.int64)  # nothing searched: the nearest-neighbour step
        nn_complete(int(tree.action[root]), tree.X[root].copy(), done, left, self.pm.R, *self.A, out)
        return int(out[0])

    def _advance(self, tree: Tree, root: int, a: int) -> int:
        """Make the state after job ``a`` the root, keeping its subtree when it has one."""
        u = tree.child(root, a)
        if u >= 0 and self.p.reuse_tree:
            new = tree.reuse(u, self.p.reuse_max_nodes, min_capacity=1024)
            self.reused_nodes += tree.size
            return new
        P = self.pm.P
        e, x = np.empty(P), np.empty(P)
        push(int(tree.action[root]), tree.X[root].copy(), a, e, x, *self.A)
        self.nodes_created += 1
        return tree.add_root(a, floats=x, fresh=True)


def _chain(pm: PortModel, order: list[int]) -> float:
    """Model cells of a whole order from the start."""
    o = np.asarray(order, dtype=np.int64)
    return float(chain_cost(-1, pm.start_vector(), o, len(o), *pm.args))
