"""The seed's MDP method end to end: tables, value iteration, stale greedy policy, rollout.

See SEED-COMPAT section 4; the model is in :mod:`.tables`, the solver in :mod:`.vi`.
"""

from __future__ import annotations

import time

import numpy as np

from tidyplan.seed.cost import path_distance, seed_time
from tidyplan.seed.result import SeedResult, SeedStats
from tidyplan.seed.scene import Point, SeedScene
from tidyplan.seed.tables import SeedTables, build_tables, offgrid_loop_states
from tidyplan.seed.vi import GAMMA, greedy_policy, value_iteration

#: Rollout step limit.
MAX_ROLLOUT_STEPS = 200


def rollout(
    tables: SeedTables, policy: np.ndarray, start: Point, max_steps: int = MAX_ROLLOUT_STEPS
) -> tuple[list[Point], list[tuple[int, str, int, Point]], float, bool]:
    """Follow ``policy`` from ``start`` with everything on the floor, at most ``max_steps`` moves,
    stopping as soon as the finished status is reached.

    Returns ``(path, events, total_return, finished)``; ``path`` includes the start and repeats a
    point for an off-lattice "stay" step; ``total_return`` is the undiscounted sum of rewards.
    """
    st = tables.statuses
    state = tables.state_index(start, st.initial)
    path: list[Point] = [start]
    events: list[tuple[int, str, int, Point]] = []
    total = 0.0
    finished = st.initial == st.terminal
    for step in range(1, max_steps + 1):
        if finished:
            break
        a = int(policy[state])
        total += float(tables.reward[state, a])
        nxt = int(tables.next_state[state, a])
        (q, s_new), (_, s_old) = tables.decode(nxt), tables.decode(state)
        path.append(q)
        if s_new != s_old:
            before, after = st.vectors[s_old], st.vectors[s_new]
            k = int(np.flatnonzero(before != after)[0])
            kind = "place" if after[k] == -1 else ("pick" if st.carrying[s_new] == k else "toss")
            events.append((step, kind, k, q))
        state = nxt
        finished = s_new == st.terminal
    return path, events, total, finished


def seed_value_iteration(scene: SeedScene, tables: SeedTables | None = None) -> SeedResult:
    """Solve the seed MDP of ``scene`` by value iteration and time the greedy rollout.

    ``tables`` may be passed to reuse already built tables; ``stats.table_seconds`` is then 0.
    """
    t0 = time.perf_counter()
    if tables is None:
        tables = build_tables(scene)
    t1 = time.perf_counter()
    v, sweeps, errors = value_iteration(tables.next_state, tables.reward)
    policy = greedy_policy(tables.next_state, tables.reward, GAMMA, v)
    path, events, total, finished = rollout(tables, policy, scene.start)
    t2 = time.perf_counter()
    distance = path_distance(path)
    stats = SeedStats(
        sweeps=sweeps,
        errors=errors,
        rollout_steps=len(path) - 1,
        total_return=total,
        seconds=t2 - t1,
        table_seconds=t1 - t0,
        finished=finished,
        n_status=tables.statuses.count,
        n_states=tables.n_states,
        offgrid_loop_states=offgrid_loop_states(tables),
        events=events,
    )
    order = [k for _, kind, k, _ in events if kind != "place"]
    return SeedResult(
        time_s=seed_time(scene, distance), distance=distance, path=path, order=order, stats=stats
    )
