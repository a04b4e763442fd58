"""The one search driver of ``mcts``: what the exact and the static paths share.

A driver holds the runtime of one planner on one MDP (the policy, in MCTS.jl terms): the tree,
its root, the RNG, the budget meter and the counters the plan's stats report. ``grow`` is the
anytime loop both paths run at a decision: chunks of jitted iterations (``tidyplan.search.tree``)
until the iteration budget or the decision's deadline, the next chunk sized to about a quarter of
the time left at the rate measured so far. ``deadline`` splits a seconds budget over the decisions
still to make. The paths themselves (``exact.ExactSearch``, ``scale.PortSearch``) say what a chunk
is, how a root job is committed and how the plan is finished.
"""

from __future__ import annotations

from typing import Callable, Optional

import numpy as np

CHUNK = 512                     # iterations per jitted call (the seconds budget is checked between calls)


def planner_rng(seed: int) -> np.ndarray:
    """The planner's splitmix64 state for a seed."""
    return np.array([(int(seed) * 0x9E3779B97F4A7C15 + 1) % (1 << 64)], dtype=np.uint64)


class SearchDriver:
    """Counters, the anytime loop and the deadline split of one planner on one MDP."""

    def __init__(self, planner, mdp, meter):
        self.p = planner
        self.mdp = mdp
        self.world = mdp.world
        self.n = self.world.n_objects
        self.meter = meter
        self.rng = planner_rng(planner.seed)
        self.search_s = 0.0
        self.capped = False
        self.iterations = 0
        self.nodes_created = 0
        self.decisions = 0
        self.reused_nodes = 0
        self.rollout_calls = 0

    def grow(self, iterations: Optional[int], deadline: Optional[float], clock, chunk: Callable[[int], int],
             first: int = CHUNK, most: int = CHUNK) -> int:
        """Call ``chunk(k) -> iterations done`` until ``iterations`` (None: no limit) or ``deadline``
        (None: none) or a chunk that does nothing; ``first`` is the first chunk without a deadline,
        ``most`` the largest. Returns the iterations run."""
        ran = 0
        t_start = clock() if deadline is not None else 0.0
        size = first if deadline is None else 4
        while iterations is None or ran < iterations:
            if deadline is not None:
                now = clock()
                if now >= deadline:
                    break
                if ran:  # size the next chunk to about a quarter of the time left
                    per = max(now - t_start, 1e-9) / ran
                    size = int(min(most, max(1, 0.25 * (deadline - now) / per)))
            did = chunk(size if iterations is None else min(size, iterations - ran))
            ran += did
            if did == 0:
                break
        if deadline is not None:
            self.search_s += clock() - t_start
        self.iterations += ran
        return ran

    def deadline(self, left: int, reserve: float = 0.0) -> Optional[float]:
        """Seconds budget split over the decisions still to make: this one gets 2/(left+1) of what is
        left after ``reserve`` (what the steps after the search need)."""
        meter = self.meter
        if meter.deadline is None:
            return None
        now = meter.clock()
        rest = meter.deadline - reserve - now
        return now + max(0.0, rest) * 2.0 / (left + 1)

    def counters(self) -> dict:
        return {"iterations": self.iterations, "nodes": self.nodes_created, "decisions": self.decisions,
                "reused_nodes": self.reused_nodes, "rollout_calls": self.rollout_calls}
