"""Numba kernels of labelled RTDP (Bonet and Geffner, 2003) on the primitive cleanup MDP.

The value table is an open-addressing hash from a packed int64 state key to a dense state id;
values, labels and policies are flat arrays indexed by id (about 3x faster than numba's typed.Dict
for inserts and lookups; benchmarks/bench_rtdp.py measures it). The table is a tuple of arrays,
passed in and returned, so that it can grow and persist between budget-checked chunks of trials.

Key layout: ``done << (cb + 7) | (carried + 1) << cb | cell`` with ``cb`` bits for a cell.
Hot helpers are inlined at the numba-IR level: a plain call passing the array tuples costs more
(reference counting) than the work it does.
Backups are expectations over the outcomes of the scenario's ``slip`` and ``grasp_fail``
(``outcomes_into``; the distribution of ``tidyplan.model.dynamics.outcomes``); trials sample them from
the table's own seeded stream.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from tidyplan.search.bounds.cost_to_go import h_eval
from tidyplan.model.mdp import may_be_legal, near_masks, step_inline, step_kernel
from tidyplan.model.paths import flood

# The MDP's own transition and legality filter: ``step_inline`` (inlined at the numba-IR level) in
# the Bellman backup, the hot loop, where a plain call costs more than the transition itself;
# elsewhere the plain ``step_kernel``.

EMPTY = np.int64(-1)
CARRY_BITS = 7

# indices into the table's meta array (M_RNG: state of the outcome stream, see ``uniform``)
M_COUNT, M_STAMP, M_BACKUPS, M_RNG = 0, 1, 2, 3


# ----------------------------------------------------------------------------- keys
@nb.njit(cache=True, inline="always")
def pack(cb, cell, done, carried):
    return (done << (cb + CARRY_BITS)) | ((carried + 1) << cb) | cell


@nb.njit(cache=True, inline="always")
def unpack(cb, key):
    cell = key & ((np.int64(1) << cb) - 1)
    carried = ((key >> cb) & ((np.int64(1) << CARRY_BITS) - 1)) - 1
    done = key >> (cb + CARRY_BITS)
    return cell, done, carried


@nb.njit(cache=True, inline="always")
def _slot(key, mask):
    """splitmix64 finaliser: spreads packed keys over the table."""
    x = np.uint64(key)
    x ^= x >> np.uint64(30)
    x *= np.uint64(0xBF58476D1CE4E5B9)
    x ^= x >> np.uint64(27)
    x *= np.uint64(0x94D049BB133111EB)
    x ^= x >> np.uint64(31)
    return np.int64(x & np.uint64(mask))


# ----------------------------------------------------------------------------- the table
# T = (slots, skey, V, solved, pol, mark, meta): slots interleaves (key, id) pairs so that a probe
# touches one cache line; skey/V/solved/pol/mark are indexed by the dense state id (about 55 bytes
# a state with the hash at load <= 1/2).
@nb.njit(cache=True)
def new_table(cap_states):
    """An empty table with room for ``cap_states`` states (it grows on demand)."""
    ns = 8
    while ns < cap_states:
        ns *= 2
    return (np.full(4 * ns, EMPTY, dtype=np.int64), np.empty(ns, dtype=np.int64), np.empty(ns),
            np.zeros(ns, dtype=np.uint8), np.full(ns, -1, dtype=np.int16), np.zeros(ns, dtype=np.int32),
            np.zeros(4, dtype=np.int64))


@nb.njit(cache=True, inline="always")
def find(T, key):
    """State id of ``key`` or -1."""
    slots = T[0]
    mask = (len(slots) >> 1) - 1
    i = _slot(key, mask)
    while True:
        k = slots[2 * i]
        if k == key:
            return slots[2 * i + 1]
        if k == EMPTY:
            return np.int64(-1)
        i = (i + 1) & mask


@nb.njit(cache=True, inline="always")
def _put(slots, key, sid):
    mask = (len(slots) >> 1) - 1
    i = _slot(key, mask)
    while slots[2 * i] != EMPTY:
        i = (i + 1) & mask
    slots[2 * i] = key
    slots[2 * i + 1] = sid


@nb.njit(cache=True, inline="always")
def _insert(T, key, v, solved):
    meta = T[6]
    sid = meta[M_COUNT]
    _put(T[0], key, sid)
    T[1][sid] = key
    T[2][sid] = v
    T[3][sid] = solved
    meta[M_COUNT] = sid + 1
    return sid


@nb.njit(cache=True)
def ensure(T, extra):
    """T with room for ``extra`` more states (hash load <= 1/2), regrown by doubling if needed."""
    slots, skey, V, sol, pol, mark, meta = T
    n = meta[M_COUNT]
    if n + extra <= len(skey):
        return T
    ns = 2 * len(skey)
    while n + extra > ns:
        ns *= 2
    slots2 = np.full(4 * ns, EMPTY, dtype=np.int64)
    skey2 = np.empty(ns, dtype=np.int64)
    V2 = np.empty(ns)
    sol2 = np.zeros(ns, dtype=np.uint8)
    pol2 = np.full(ns, -1, dtype=np.int16)
    mark2 = np.zeros(ns, dtype=np.int32)
    skey2[:n] = skey[:n]
    V2[:n] = V[:n]
    sol2[:n] = sol[:n]
    pol2[:n] = pol[:n]
    mark2[:n] = mark[:n]
    for sid in range(n):
        _put(slots2, skey2[sid], sid)
    return (slots2, skey2, V2, sol2, pol2, mark2, meta)


# ----------------------------------------------------------------------------- the model
# M: the MDP's kernel_args. Hh: tuple(HeuristicTables). P = (cb, full, near, dyn, scratch): cell bits
# of a key, the all-done mask, near[c] = bitmask of objects within reach of cell c (a pick of any
# other object is illegal, so it is skipped without asking the MDP), dyn = float64[2] (slip,
# grasp_fail) and an 8-float scratch row for the backup.
#
# Outcomes (docs/dynamics.md, the same distribution as ``tidyplan.model.dynamics.outcomes``): a move
# reaches its own cell with probability 1 - slip and each of the k other legal moves' cells with
# slip / k (with k = 0 its own with probability 1), paying the move made. A pick fails with
# probability grasp_fail and leaves the state as it was; that self-loop is folded into one outcome
# of expected cost ``t / (1 - grasp_fail)`` (a stationary policy retries the same pick, and the
# Bellman equation with the loop has the same solution and greedy actions; docs/rtdp.md). Place is
# deterministic. Probabilities and sums are formed in the same order as the Python backend's, so
# both compute bit-identical values.
@nb.njit(cache=True)
def outcomes_into(M, P, cell, done, carried, a, oc, od, ok, op, osec):
    """Outcomes of ``a`` in (cell, done, carried), written to oc/od/ok (successor), op
    (probability), osec (seconds; a pick's is the expected cost of trying until it holds).
    Returns how many (0 when ``a`` is illegal); the intended outcome comes first, then the other
    legal moves in code order."""
    c2, d2, k2, sec = step_kernel(M[0], M[1], M[2], M[3], M[4], M[5], M[6], M[7], M[8], M[9], M[10], M[11],
                                  cell, done, carried, a)
    if sec < 0.0:
        return 0
    oc[0], od[0], ok[0], op[0], osec[0] = c2, d2, k2, 1.0, sec
    slip = P[3][0]
    if a >= 9:
        osec[0] = sec / (1.0 - P[3][1])
        return 1
    if a == 8 or slip == 0.0:
        return 1
    m = 1
    for d in range(8):
        if d == a:
            continue
        c3, d3, k3, sec3 = step_kernel(M[0], M[1], M[2], M[3], M[4], M[5], M[6], M[7], M[8], M[9], M[10], M[11],
                                       cell, done, carried, d)
        if sec3 >= 0.0:
            oc[m], od[m], ok[m], osec[m] = c3, d3, k3, sec3
            m += 1
    if m > 1:
        op[0] = 1.0 - slip
        po = slip / (m - 1)
        for j in range(1, m):
            op[j] = po
    return m


@nb.njit(cache=True)
def _buffers():
    """Scratch arrays for ``outcomes_into`` (a move has at most 8 outcomes)."""
    return (np.empty(8, dtype=np.int64), np.empty(8, dtype=np.int64), np.empty(8, dtype=np.int64), np.empty(8),
            np.empty(8))


@nb.njit(cache=True)
def place_reachable(M, cell, done, carried):
    """Can the robot, carrying ``carried`` on ``cell``, reach a cell where ``place`` is legal (within
    ``reach`` of its receptacle)? Only a pick can create a dead end, see docs/rtdp.md. The MDP's
    moves are the grid's legal moves with the objects still on the floor blocking (their cells per
    ``obj_at``, as ``step_kernel`` reads them), so the reachable cells are ``paths.flood``'s."""
    static_free, obj_at, obj_cell, obj_rec, rec_cell, w, h, reach = M[0], M[1], M[2], M[4], M[5], M[6], M[7], M[8]
    free = static_free.copy()
    for i in range(len(obj_cell)):
        if obj_at[obj_cell[i]] == i and (done >> i) & 1 == 0 and i != carried:
            free[obj_cell[i]] = False
    seen = flood(free, w, h, cell)
    r = rec_cell[obj_rec[carried]]
    rx = r % w
    ry = r // w
    for y in range(max(0, ry - reach), min(h - 1, ry + reach) + 1):
        for x in range(max(0, rx - reach), min(w - 1, rx + reach) + 1):
            if seen[y * w + x]:
                return True
    return False


@nb.njit(cache=True)
def initial_value(M, Hh, full, cell, done, carried, a):
    """(value, solved) of a state first met as the outcome of action ``a``: 0 at the goal, +inf for a
    dead end (a place object picked where its receptacle cannot be reached), else the heuristic."""
    if done == full:
        return 0.0, np.uint8(1)
    if a >= 9 and carried >= 0 and not place_reachable(M, cell, done, carried):
        return np.inf, np.uint8(1)
    h = h_eval(Hh[0], Hh[1], Hh[2], Hh[3], Hh[4], Hh[5], Hh[6], Hh[7], Hh[8], Hh[9], Hh[10], Hh[11], Hh[12],
               Hh[13], Hh[14], Hh[15], Hh[16], Hh[17], cell, done, carried)
    return h, np.uint8(1 if h == np.inf else 0)


@nb.njit(cache=True)
def _touch(T, M, Hh, P, key, cell, done, carried, a):
    """Insert a first-met state with its initial value; returns its id (needs capacity).
    Callers probe with ``find`` first and call this only on a miss: any call that passes the array
    tuples costs ~3 us of reference counting, so the hot path must not make one per lookup."""
    v, sol = initial_value(M, Hh, P[1], cell, done, carried, a)
    return _insert(T, key, v, sol)


@nb.njit(cache=True, inline="always")
def _best_move(mv, n_legal, slip):
    """(least expected Q over the legal moves, its move; inf and -1 if none): ``mv[d]`` = seconds +
    V(intended cell) of move d (< 0: illegal); a move's Q is ``(1 - slip)`` of its own plus
    ``slip / (n_legal - 1)`` of each other legal move's. Ties go to the lowest code."""
    best_q = np.inf
    best_a = np.int64(-1)
    for a in range(8):
        if mv[a] < 0.0:
            continue
        if slip == 0.0 or n_legal == 1:
            q = mv[a]
        else:
            q = (1.0 - slip) * mv[a]
            po = slip / (n_legal - 1)
            for d in range(8):
                if d != a and mv[d] >= 0.0:
                    q += po * mv[d]
        if q < best_q or best_a < 0:
            best_q = q
            best_a = np.int64(a)
    return best_q, best_a


@nb.njit(cache=True)
def greedy(T, M, Hh, P, sid):
    """Bellman minimum at state ``sid``: (min over actions of the expected cost-to-go Q, argmin
    action; -1 if none is legal; ties to the lowest code). Touches (inserts) every successor.

    Moves first: each legal move's ``seconds + V(cell)`` is computed once, and a move's Q is
    ``(1 - slip)`` of its own plus ``slip / k`` of each of the k other legal moves'."""
    cell, done, carried = unpack(P[0], T[1][sid])
    V = T[2]
    slip = P[3][0]
    hold = 1.0 - P[3][1]
    mv = P[4]
    n_legal = 0
    for d in range(8):
        c2, d2, k2, sec = step_inline(M[0], M[1], M[2], M[3], M[4], M[5], M[6], M[7], M[8], M[9], M[10], M[11],
                                       cell, done, carried, d)
        if sec < 0.0:
            mv[d] = -1.0
            continue
        key = pack(P[0], c2, d2, k2)
        s2 = find(T, key)
        if s2 < 0:
            s2 = _touch(T, M, Hh, P, key, c2, d2, k2, d)
        mv[d] = sec + V[s2]
        n_legal += 1
    best_q, best_a = _best_move(mv, n_legal, slip)
    for a in range(8, 9 + len(M[2])):
        if not may_be_legal(P[2], cell, done, carried, a):
            continue
        c2, d2, k2, sec = step_inline(M[0], M[1], M[2], M[3], M[4], M[5], M[6], M[7], M[8], M[9], M[10], M[11],
                                       cell, done, carried, a)
        if sec < 0.0:
            continue
        if a >= 9:
            sec = sec / hold  # the expected seconds of trying until the grasp holds
        key = pack(P[0], c2, d2, k2)
        s2 = find(T, key)
        if s2 < 0:
            s2 = _touch(T, M, Hh, P, key, c2, d2, k2, a)
        q = sec + V[s2]
        if q < best_q or best_a < 0:
            best_q = q
            best_a = a
    return best_q, best_a


@nb.njit(cache=True)
def backup(T, M, Hh, P, sid):
    """Bellman update of ``sid`` (value and greedy action); returns the residual."""
    q, a = greedy(T, M, Hh, P, sid)
    T[6][M_BACKUPS] += 1
    old = T[2][sid]
    T[2][sid] = q
    T[4][sid] = a
    return 0.0 if q == old else abs(q - old)


@nb.njit(cache=True)
def uniform(meta):
    """Next uniform in [0, 1) of the table's own splitmix64 stream (state in ``meta[M_RNG]``), so a
    solve is reproducible from ``seed`` whatever else draws random numbers, and the Python backend
    draws the identical stream."""
    x = np.uint64(meta[M_RNG]) + np.uint64(0x9E3779B97F4A7C15)
    meta[M_RNG] = np.int64(x)
    x ^= x >> np.uint64(30)
    x *= np.uint64(0xBF58476D1CE4E5B9)
    x ^= x >> np.uint64(27)
    x *= np.uint64(0x94D049BB133111EB)
    x ^= x >> np.uint64(31)
    return np.float64(x >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@nb.njit(cache=True)
def _sample(T, M, Hh, P, sid, a, B):
    """A successor of (sid, a) drawn by the outcome probabilities (a draw only when there are
    several outcomes). ``B``: outcome buffers."""
    cell, done, carried = unpack(P[0], T[1][sid])
    oc, od, ok, op, osec = B
    m = outcomes_into(M, P, cell, done, carried, a, oc, od, ok, op, osec)
    o = 0
    if m > 1:
        u = uniform(T[6])
        acc = 0.0
        for j in range(m):
            acc += op[j]
            o = j
            if u < acc:
                break
    key = pack(P[0], oc[o], od[o], ok[o])
    s2 = find(T, key)
    return s2 if s2 >= 0 else _touch(T, M, Hh, P, key, oc[o], od[o], ok[o], a)


@nb.njit(cache=True)
def _push(stack, n, v):
    if n == len(stack):
        bigger = np.empty(2 * len(stack), dtype=stack.dtype)
        bigger[:n] = stack[:n]
        stack = bigger
    stack[n] = v
    return stack, n + 1


# ----------------------------------------------------------------------------- LRTDP
#: Gauss-Seidel sweeps per status layer at most when a CheckSolved under slip fails (see check_solved).
SWEEPS_PER_LAYER = 30


@nb.njit(cache=True, inline="always")
def _popcount(x):
    c = 0
    while x:
        x &= x - 1
        c += 1
    return c


@nb.njit(cache=True)
def _graph_rows(T, M, P, ids, i0, i1, mv_sid, mv_sec, h_ptr, h_a, h_sid, h_sec):
    """Rows ``i0 <= i < i1`` of the local graph of states ``ids`` (for sweeps without hashing or
    stepping): per state the successor id and seconds of each move (-1: illegal) and a CSR list of
    (action, successor id, seconds) of the legal handling actions (place, then picks; a pick's
    seconds are its expected cost), appended after ``h_ptr[i0]`` entries. Every successor must be
    in the table already (``greedy`` touched it). Returns the CSR arrays (they grow)."""
    hold = 1.0 - P[3][1]
    m = h_ptr[i0]
    cap = len(h_a)
    for i in range(i0, i1):
        cell, done, carried = unpack(P[0], T[1][ids[i]])
        for a in range(9 + len(M[2])):
            if a >= 8 and not may_be_legal(P[2], cell, done, carried, a):
                continue
            c2, d2, k2, sec = step_inline(M[0], M[1], M[2], M[3], M[4], M[5], M[6], M[7], M[8], M[9], M[10],
                                           M[11], cell, done, carried, a)
            if sec < 0.0:
                continue
            s2 = find(T, pack(P[0], c2, d2, k2))
            if a < 8:
                mv_sid[i, a] = s2
                mv_sec[i, a] = sec
                continue
            if m == cap:
                cap = 2 * cap + 8
                h_a2, h_sid2, h_sec2 = np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64), np.empty(cap)
                h_a2[:m], h_sid2[:m], h_sec2[:m] = h_a[:m], h_sid[:m], h_sec[:m]
                h_a, h_sid, h_sec = h_a2, h_sid2, h_sec2
            h_a[m] = a
            h_sid[m] = s2
            h_sec[m] = sec / hold if a >= 9 else sec
            m += 1
        h_ptr[i + 1] = m
    return h_a, h_sid, h_sec


@nb.njit(cache=True)
def _local_backup(T, P, G, i, sid):
    """``backup`` of state ``sid`` (row ``i`` of the local graph ``G``): the same arithmetic and
    tie rule as ``greedy``, so the values are bit-identical. Returns the residual."""
    mv_sid, mv_sec, h_ptr, h_a, h_sid, h_sec = G
    V = T[2]
    slip = P[3][0]
    mv = P[4]
    n_legal = 0
    for d in range(8):
        s2 = mv_sid[i, d]
        if s2 < 0:
            mv[d] = -1.0
        else:
            mv[d] = mv_sec[i, d] + V[s2]
            n_legal += 1
    best_q, best_a = _best_move(mv, n_legal, slip)
    for h in range(h_ptr[i], h_ptr[i + 1]):
        q = h_sec[h] + V[h_sid[h]]
        if q < best_q or best_a < 0:
            best_q = q
            best_a = h_a[h]
    T[6][M_BACKUPS] += 1
    old = V[sid]
    V[sid] = best_q
    T[4][sid] = best_a
    return 0.0 if best_q == old else abs(best_q - old)


# The LRTDP run is a resumable state machine: ``advance`` does at most ``max_work`` units of work
# (a Bellman backup, a greedy evaluation in CheckSolved, a sweep backup, a local-graph row) and
# returns, so that the caller can read its clock between calls and stop at a deadline even inside
# one long trial or one long labelling check. Where it stands lives in the job W:
# W = (reg int64[16], freg float64[2], visited, open_, closed, ids, lrank, mv_sid, mv_sec, h_ptr, h_a, h_sid, h_sec).
# Values only ever rise by backups of lower bounds and labels are set only when a CheckSolved walk
# completes, so stopping anywhere (and never resuming) leaves a valid table.
R_PHASE, R_S, R_NV, R_NOPEN, R_NCLOSED, R_RV, R_STAMP, R_K, R_LI, R_LJ, R_SWEEP, R_T, R_TRIALS = range(13)
PH_IDLE, PH_DESCENT, PH_POP, PH_WALK, PH_BACKUPS, PH_GRAPH, PH_SWEEPS = 0, 1, 2, 3, 4, 5, 6
#: advance's status: the work quota ran out (call again), s0 is solved, the trial quota is met, the
#: max_states guard stopped it.
ST_WORK, ST_SOLVED, ST_TRIALS, ST_GUARD = 0, 1, 2, 3


@nb.njit(cache=True)
def new_job():
    """An idle job (no trial under way)."""
    return (np.zeros(16, dtype=np.int64), np.zeros(2), np.empty(256, dtype=np.int64), np.empty(64, dtype=np.int64),
            np.empty(64, dtype=np.int64), np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64),
            np.empty((0, 8), dtype=np.int64), np.empty((0, 8)), np.zeros(1, dtype=np.int64),
            np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64), np.empty(0))


@nb.njit(cache=True)
def job_idle(W):
    """True when no trial is under way (the last one completed, or none started)."""
    return W[0][R_PHASE] == PH_IDLE


@nb.njit(cache=True, inline="always")
def _end_trial(reg):
    """The trial under way is complete: the job goes idle and counts it (``reg[R_TRIALS]``)."""
    reg[R_PHASE] = PH_IDLE
    reg[R_TRIALS] += 1


@nb.njit(cache=True, inline="always")
def _count_down(reg, r):
    """Pop the stack whose depth register ``r`` holds: the new depth, the index of the entry to
    work on; when the stack is empty the trial is complete instead (``_end_trial``) and -1 comes
    back."""
    k = reg[r]
    if k == 0:
        _end_trial(reg)
        return np.int64(-1)
    reg[r] = k - 1
    return k - 1


@nb.njit(cache=True)
def advance(T, W, M, Hh, P, eps, s0, max_trials, max_states, max_work):
    """LRTDP from ``s0``, resumed where ``W`` stands: trials (greedy descent with backups, outcomes
    sampled, to a solved state; then CheckSolved back up the visited states) until ``s0`` is
    solved, ``max_trials`` more trials are complete, the table passes ``max_states`` or
    ``max_work`` units of work are done. Returns (T, W, trials completed, status ST_*).

    CheckSolved labels the greedy graph below a state (every stochastic successor of each greedy
    action) solved when every residual in it is <= eps. Otherwise, with slip = 0 (the greedy
    graph is a path), the collected states are backed up once in reverse order, as Bonet and
    Geffner do; with slip > 0 (cycles inside status layers) the walk goes on below unconverged
    states too, so it collects the whole current greedy graph, and the collected states get
    layered sweeps: by status layers in reverse topological order (a handling action always
    leads to a later layer), each layer swept forward/backward (Gauss-Seidel) until no value in
    it moves by more than eps (at most SWEEPS_PER_LAYER), on their transitions compiled once into
    arrays (``_graph_rows``). The order of every operation is that of the Python reference."""
    reg, freg, visited, open_, closed, ids, lrank, mv_sid, mv_sec, h_ptr, h_a, h_sid, h_sec = W
    room = len(M[2]) + 9
    cyclic = P[3][0] > 0.0
    B = _buffers()
    oc, od, ok, op, osec = B
    work = 0
    trials0 = reg[R_TRIALS]
    status = ST_WORK
    while True:
        ph = reg[R_PHASE]
        if ph == PH_IDLE:
            if T[3][s0] != 0:
                status = ST_SOLVED
                break
            if reg[R_TRIALS] - trials0 >= max_trials:
                status = ST_TRIALS
                break
            reg[R_S] = s0
            reg[R_NV] = 0
            reg[R_PHASE] = PH_DESCENT
            continue
        if work >= max_work:
            break
        if ph == PH_DESCENT:
            s = reg[R_S]
            if T[3][s] != 0:
                reg[R_PHASE] = PH_POP
                continue
            visited, nv = _push(visited, reg[R_NV], s)
            reg[R_NV] = nv
            T = ensure(T, room)
            backup(T, M, Hh, P, s)
            work += 1
            if T[4][s] < 0:  # no legal action at all: a dead end
                T[2][s] = np.inf
                T[3][s] = 1
                reg[R_PHASE] = PH_POP
                continue
            if T[6][M_COUNT] > max_states or nv > max_states:  # the second: an undetected dead end
                status = ST_GUARD
                break
            reg[R_S] = _sample(T, M, Hh, P, s, T[4][s], B)
        elif ph == PH_POP:  # CheckSolved of the next visited state, deepest first
            nv = _count_down(reg, R_NV)
            if nv < 0:
                continue
            s = visited[nv]
            T[6][M_STAMP] += 1
            reg[R_STAMP] = T[6][M_STAMP]
            reg[R_RV] = 1
            reg[R_NOPEN] = 0
            reg[R_NCLOSED] = 0
            if T[3][s] == 0:
                open_, n_open = _push(open_, 0, s)
                reg[R_NOPEN] = n_open
                T[5][s] = reg[R_STAMP]
            reg[R_PHASE] = PH_WALK
        elif ph == PH_WALK:
            n_open = reg[R_NOPEN]
            if n_open == 0:
                n_closed = reg[R_NCLOSED]
                if reg[R_RV] == 1:
                    for i in range(n_closed):
                        T[3][closed[i]] = 1
                    reg[R_PHASE] = PH_POP
                    if T[6][M_COUNT] > max_states:
                        status = ST_GUARD
                        break
                elif cyclic:  # order the collected states by layer, then compile their graph
                    rank = np.empty(n_closed, dtype=np.int64)
                    for i in range(n_closed):
                        _, done, carried = unpack(P[0], T[1][closed[i]])
                        rank[i] = -(2 * _popcount(done) + (1 if carried >= 0 else 0))
                    order = np.argsort(rank, kind="mergesort")
                    ids = np.empty(n_closed, dtype=np.int64)
                    lrank = np.empty(n_closed, dtype=np.int64)
                    for i in range(n_closed):
                        ids[i] = closed[order[i]]
                        lrank[i] = rank[order[i]]
                    mv_sid = np.full((n_closed, 8), -1, dtype=np.int64)
                    mv_sec = np.zeros((n_closed, 8))
                    h_ptr = np.zeros(n_closed + 1, dtype=np.int64)
                    h_a = np.empty(2 * n_closed + 8, dtype=np.int64)
                    h_sid = np.empty(2 * n_closed + 8, dtype=np.int64)
                    h_sec = np.empty(2 * n_closed + 8)
                    work += n_closed // 8
                    reg[R_K] = 0
                    reg[R_PHASE] = PH_GRAPH
                else:
                    reg[R_K] = n_closed
                    reg[R_PHASE] = PH_BACKUPS
                continue
            if T[6][M_COUNT] > max_states:
                status = ST_GUARD
                break
            n_open -= 1
            s = open_[n_open]
            closed, n_closed = _push(closed, reg[R_NCLOSED], s)
            reg[R_NCLOSED] = n_closed
            T = ensure(T, room)
            q, a = greedy(T, M, Hh, P, s)
            work += 1
            T[4][s] = a
            if abs(q - T[2][s]) > eps:
                reg[R_RV] = 0
                if not cyclic:
                    reg[R_NOPEN] = n_open
                    continue
            if a >= 0:
                cell, done, carried = unpack(P[0], T[1][s])
                m = outcomes_into(M, P, cell, done, carried, a, oc, od, ok, op, osec)
                stamp = reg[R_STAMP]
                for o in range(m):
                    s2 = find(T, pack(P[0], oc[o], od[o], ok[o]))
                    if T[3][s2] == 0 and T[5][s2] != stamp:
                        T[5][s2] = stamp
                        open_, n_open = _push(open_, n_open, s2)
            reg[R_NOPEN] = n_open
        elif ph == PH_BACKUPS:  # a failed check with slip 0: one reverse pass, then the trial ends
            k = _count_down(reg, R_K)
            if k < 0:
                continue
            T = ensure(T, room)
            backup(T, M, Hh, P, closed[k])
            work += 1
        elif ph == PH_GRAPH:
            n = reg[R_NCLOSED]
            i0 = reg[R_K]
            i1 = min(n, i0 + max(1, max_work - work))
            h_a, h_sid, h_sec = _graph_rows(T, M, P, ids, i0, i1, mv_sid, mv_sec, h_ptr, h_a, h_sid, h_sec)
            work += i1 - i0
            reg[R_K] = i1
            if i1 == n:
                reg[R_LI] = 0
                reg[R_LJ] = -1
                reg[R_PHASE] = PH_SWEEPS
        else:  # PH_SWEEPS
            n = reg[R_NCLOSED]
            i = reg[R_LI]
            if i >= n:
                _end_trial(reg)
                continue
            j = reg[R_LJ]
            if j < 0:
                j = i
                while j < n and lrank[j] == lrank[i]:
                    j += 1
                reg[R_LJ] = j
                reg[R_SWEEP] = 0
                reg[R_T] = 0
                freg[0] = 0.0
            m = j - i
            t = reg[R_T]
            k = i + t if t < m else i + 2 * m - 1 - t
            r = _local_backup(T, P, (mv_sid, mv_sec, h_ptr, h_a, h_sid, h_sec), k, ids[k])
            work += 1
            if r > freg[0]:
                freg[0] = r
            t += 1
            if t < 2 * m:
                reg[R_T] = t
            elif freg[0] <= eps or reg[R_SWEEP] + 1 >= SWEEPS_PER_LAYER:
                reg[R_LI] = j
                reg[R_LJ] = -1
            else:
                reg[R_SWEEP] += 1
                reg[R_T] = 0
                freg[0] = 0.0
    return (T, (reg, freg, visited, open_, closed, ids, lrank, mv_sid, mv_sec, h_ptr, h_a, h_sid, h_sec),
            reg[R_TRIALS] - trials0, status)


@nb.njit(cache=True)
def policy_walk(T, M, Hh, P, cell, done, carried, full):
    """Follow the greedy policy (``peek_action``, intended outcomes) from (cell, done, carried) to the
    goal; on a repeated state (a greedy policy of unconverged values can loop) cut back to its
    first visit, and stop there or where no action is legal. Returns (actions, seconds of each,
    end cell, end done, end carried, reached the goal?) with the seconds summed by the caller in
    order (the MDP's own step)."""
    cap = 1024
    acts = np.empty(cap, dtype=np.int64)
    secs = np.empty(cap)
    hmask = 4095
    hkey = np.full(hmask + 1, EMPTY, dtype=np.int64)
    hidx = np.zeros(hmask + 1, dtype=np.int64)
    n = 0
    cb = P[0]
    key = pack(cb, cell, done, carried)
    hkey[_slot(key, hmask)] = key
    while done != full:
        a = peek_action(T, M, Hh, P, cell, done, carried)
        if a < 0:
            return acts[:n], secs[:n], cell, done, carried, False
        c2, d2, k2, sec = step_kernel(M[0], M[1], M[2], M[3], M[4], M[5], M[6], M[7], M[8], M[9], M[10], M[11],
                                      cell, done, carried, a)
        key = pack(cb, c2, d2, k2)
        i = _slot(key, hmask)
        while hkey[i] != EMPTY and hkey[i] != key:
            i = (i + 1) & hmask
        if hkey[i] == key:  # a loop: back to the first visit of that state
            n = hidx[i]
            return acts[:n], secs[:n], c2, d2, k2, False
        if n == cap:
            cap *= 2
            acts2, secs2 = np.empty(cap, dtype=np.int64), np.empty(cap)
            acts2[:n], secs2[:n] = acts[:n], secs[:n]
            acts, secs = acts2, secs2
        acts[n] = a
        secs[n] = sec
        n += 1
        hkey[i] = key
        hidx[i] = n
        cell, done, carried = c2, d2, k2
        if 2 * n > hmask:  # keep the visited set's load <= 1/2
            keys_old, idx_old = hkey, hidx
            hmask = 2 * hmask + 1
            hkey = np.full(hmask + 1, EMPTY, dtype=np.int64)
            hidx = np.zeros(hmask + 1, dtype=np.int64)
            for j in range(len(keys_old)):
                if keys_old[j] != EMPTY:
                    t = _slot(keys_old[j], hmask)
                    while hkey[t] != EMPTY:
                        t = (t + 1) & hmask
                    hkey[t] = keys_old[j]
                    hidx[t] = idx_old[j]
    return acts[:n], secs[:n], cell, done, carried, True


@nb.njit(cache=True)
def seed_rng(T, seed):
    """Start the table's outcome stream (``uniform``) at ``seed``."""
    T[6][M_RNG] = seed


@nb.njit(cache=True)
def root(T, M, Hh, P, cell, done, carried):
    """Id of state (cell, done, carried), inserted with its initial value if new; returns (T, id).
    A carried root gets the dead-end check of a state entered by a pick."""
    T = ensure(T, 1)
    key = pack(P[0], cell, done, carried)
    sid = find(T, key)
    if sid < 0:
        sid = _touch(T, M, Hh, P, key, cell, done, carried, np.int64(9 if carried >= 0 else -1))
    return T, sid


@nb.njit(cache=True)
def peek_action(T, M, Hh, P, cell, done, carried):
    """Greedy action in a state without touching the table: a solved state's labelled action, else
    the argmin of Q with table values (initial values for untouched successors); -1 if none."""
    sid = find(T, pack(P[0], cell, done, carried))
    if sid >= 0 and T[3][sid] == 1 and T[4][sid] >= 0:
        return T[4][sid]
    oc, od, ok, op, osec = _buffers()
    best_q = np.inf
    best_a = np.int64(-1)
    for a in range(9 + len(M[2])):
        if not may_be_legal(P[2], cell, done, carried, a):
            continue
        m = outcomes_into(M, P, cell, done, carried, a, oc, od, ok, op, osec)
        if m == 0:
            continue
        q = 0.0
        for o in range(m):
            s2 = find(T, pack(P[0], oc[o], od[o], ok[o]))
            v = T[2][s2] if s2 >= 0 else initial_value(M, Hh, P[1], oc[o], od[o], ok[o], a)[0]
            q += op[o] * (osec[o] + v)
        if q < best_q or best_a < 0:
            best_q = q
            best_a = a
    return best_a


def model_params(mdp, cb: int) -> tuple:
    """P for the kernels: (cell bits, all-done mask, near masks, (slip, grasp_fail), scratch)."""
    dyn = mdp.dynamics
    return (np.int64(cb), np.int64(mdp.full_mask), near_masks(mdp.world),
            np.array([dyn.slip, dyn.grasp_fail], dtype=np.float64), np.empty(8))
