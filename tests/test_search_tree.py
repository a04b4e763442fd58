"""The one MCTS engine (``tidyplan.search.tree``): a toy leaf model (``tidyplan.search.bandit``, a
multi-armed bandit with sampled arm costs) runs on it unchanged, UCT concentrates on the best arm, and growth, reuse and
compaction keep the tree consistent."""

import numpy as np
import pytest

from tidyplan.search.bandit import bandit
from tidyplan.search.tree import Tree, run


def _bandit(seed=0):
    return bandit([5.0, 3.0, 4.0, 3.5], 1.0, seed)


def test_a_toy_bandit_leaf_model_runs_on_the_engine():
    M = _bandit()
    t = Tree(4, keyed=True)
    root = t.add_root()
    t.ensure_free(2_002)
    assert run(t.T, M, root, 2_000, 0.5, 0.0, 8) == 2_000
    kids = dict(t.expanded(root))
    assert sorted(kids) == [0, 1, 2, 3] and t.size == 5
    visits = {a: int(t.N[u]) for a, u in kids.items()}
    assert t.N[root] == 2_000 == sum(visits.values())
    assert max(visits, key=visits.get) == 1                     # the cheapest arm is pulled most
    for a, u in kids.items():                                  # sampled costs land in esum and W
        assert t.W[u] == pytest.approx(t.esum[u]) and abs(t.esum[u] / t.N[u] - M.mean[a]) < 1.0
    assert t.W[root] == pytest.approx(sum(t.W[u] for u in kids.values()))
    # the same seed gives the same tree
    t2 = Tree(4, keyed=True)
    t2.add_root()
    t2.ensure_free(2_002)
    run(t2.T, _bandit(), 0, 2_000, 0.5, 0.0, 8)
    assert np.array_equal(t.N[:5], t2.N[:5]) and np.array_equal(t.W[:5], t2.W[:5])


def test_run_stops_when_the_rows_run_out_and_reuse_compacts():
    t = Tree(4, keyed=False, ints=("x",), floats={"X": 3}, capacity=4)
    root = t.add_root(7, ints=(11,), floats=np.array([1.0, 2.0, 3.0]))
    assert t.x[root] == 11 and list(t.X[root]) == [1.0, 2.0, 3.0] and t.action[root] == 7
    did = run(t.T, _bandit(), root, 100, 0.5, 0.0, 8)
    assert did < 100 and t.size <= t.capacity                  # out of rows: the chunk stopped early
    t.ensure_free(200)
    run(t.T, _bandit(), root, 50, 0.5, 0.0, 8)
    assert t.size == 5
    u = t.child(root, 1)
    assert u > 0 and t.children[root, [j for j, (a, _) in enumerate(t.expanded(root)) if a == 1][0]] == u
    n_u = int(t.N[u])
    assert t.reuse(u, 10) == 0 and t.size == 1 and t.N[0] == n_u and t.parent[0] == -1

