"""Compiled static pricing and local search of the robots' routes (fleet ``ordering``, issue 21 item 4).

A route is a robot's objects in order, cut into trips of its capacity (pick them, then deliver
nearest receptacle first); its estimate is the time to complete it on static set-to-set distances
(objects not blocking, collisions ignored), exactly ``fleet.ordering._Pricer``'s rule. The search
is first-improvement descent over five moves, each candidate priced by re-pricing the routes it
changes: relocate one object or a segment of two or three (to any place of any robot, the segment
also reversed), swap two objects of different robots, reverse a segment of one route (2-opt), and
exchange the tails of two routes (2-opt*). A move is kept when it lowers the objective's estimate
(makespan: the longest route, then the sum; sum: the sum, then the longest). Compiled with numba
because Python priced about 2,000 routes a second, so a 10 s run on 60 objects reached one local
optimum; the kernel prices millions.
"""

from __future__ import annotations

import numba as nb
import numpy as np

#: estimates differing by less than this (s) are equal: a move must improve by more
EPS = 1e-9


class RouteTables:
    """The arrays the kernels read, from ``StaticTables`` and the fleet (one object per search)."""

    def __init__(self, fw, tab):
        wd = fw.world
        self.start_obj = np.ascontiguousarray(tab.start_obj, dtype=np.float64)
        self.obj_obj = np.ascontiguousarray(tab.obj_obj, dtype=np.float64)
        self.obj_rec = np.ascontiguousarray(tab.obj_rec, dtype=np.float64)
        self.rec_obj = np.ascontiguousarray(tab.rec_obj, dtype=np.float64)
        self.rec_rec = np.ascontiguousarray(tab.rec_rec, dtype=np.float64)
        self.toss = np.ascontiguousarray(wd.obj_toss, dtype=np.bool_)
        self.rec = np.ascontiguousarray(wd.obj_rec, dtype=np.int64)
        self.handling = np.where(wd.obj_toss, float(wd.t_toss), float(wd.t_pick)).astype(np.float64)
        self.t_pick = float(wd.t_pick)
        self.cap = np.ascontiguousarray(fw.capacity, dtype=np.int64)
        self.s = np.ascontiguousarray(fw.s_per_cell, dtype=np.float64)
        self.makespan = fw.objective == "makespan"

    def args(self) -> tuple:
        return (self.start_obj, self.obj_obj, self.obj_rec, self.rec_obj, self.rec_rec, self.toss, self.rec,
                self.handling, self.t_pick, self.cap, self.s)

    def price(self, r: int, objs) -> float:
        """Robot ``r``'s estimated time to complete ``objs`` in order."""
        a = np.asarray(objs, dtype=np.int64)
        return float(_price(a, len(a), r, *self.args()))


@nb.njit(cache=True)
def _price(route, n, r, start_obj, obj_obj, obj_rec, rec_obj, rec_rec, toss, rec, handling, t_pick, cap, s):
    """Robot ``r``'s estimate for ``route[:n]`` (trips of ``cap[r]``, deliveries nearest first)."""
    c = cap[r]
    sc = s[r]
    m_count = rec_rec.shape[0]
    t = 0.0
    kind = 0  # where it is: 0 its start, 1 object ``at``, 2 receptacle ``at``
    at = 0
    todo = np.zeros(m_count, dtype=np.int64)  # per receptacle: objects of the trip to place there
    a = 0
    while a < n:
        b = min(n, a + c)
        pending = 0
        for p in range(a, b):
            i = route[p]
            if kind == 0:
                d = start_obj[r, i]
            elif kind == 1:
                d = obj_obj[at, i]
            else:
                d = rec_obj[at, i]
            t += sc * d + handling[i]
            kind, at = 1, i
            if not toss[i]:
                if todo[rec[i]] == 0:
                    pending += 1
                todo[rec[i]] += 1
        while pending > 0:
            best, bd = -1, np.inf
            for m in range(m_count):  # in index order: the first nearest, as np.argmin over sorted ones
                if todo[m] > 0:
                    d = obj_rec[at, m] if kind == 1 else rec_rec[at, m]
                    if best < 0 or d < bd:
                        best, bd = m, d
            t += sc * bd + todo[best] * t_pick
            todo[best] = 0
            pending -= 1
            kind, at = 2, best
        a = b
    return t


@nb.njit(cache=True)
def _better(mx, tot, cur_mx, cur_tot, makespan):
    if makespan:
        return mx < cur_mx - EPS or (mx <= cur_mx + EPS and tot < cur_tot - EPS)
    return tot < cur_tot - EPS or (tot <= cur_tot + EPS and mx < cur_mx - EPS)


@nb.njit(cache=True)
def _figures(times, k, a, ta, b, tb):
    """(max, sum) of ``times`` with robot a's time ``ta`` and robot b's ``tb`` (b < 0: none)."""
    mx, tot = 0.0, 0.0
    for r in range(k):
        v = times[r]
        if r == a:
            v = ta
        elif r == b:
            v = tb
        tot += v
        if v > mx:
            mx = v
    return mx, tot


@nb.njit(cache=True)
def _try_object(routes, lens, times, o_pos_a, o_pos_p, makespan, start_obj, obj_obj, obj_rec, rec_obj, rec_rec,
                toss, rec, handling, t_pick, cap, s, bufa, bufb):
    """Every move led by the object at route ``o_pos_a``, position ``o_pos_p``; applies the first
    that improves. Returns (candidates priced, 1 where a move was applied)."""
    k = routes.shape[0]
    a, p = o_pos_a, o_pos_p
    la = lens[a]
    cur_mx, cur_tot = _figures(times, k, -1, 0.0, -1, 0.0)
    priced = 0
    # -- relocate a segment of 1, 2 or 3 starting at p (forward or reversed) to any robot's place
    for seg in range(1, 4):
        if p + seg > la:
            break
        for rev in range(2 if seg > 1 else 1):
            # a's route without the segment
            na = 0
            for x in range(la):
                if x < p or x >= p + seg:
                    bufa[na] = routes[a, x]
                    na += 1
            ta_wo = _price(bufa, na, a, start_obj, obj_obj, obj_rec, rec_obj, rec_rec, toss, rec, handling,
                           t_pick, cap, s)
            priced += 1
            for b in range(k):
                src_len = na if b == a else lens[b]
                for q in range(src_len + 1):
                    if b == a and q == p and rev == 0:
                        continue  # the route itself
                    nb_ = 0
                    for x in range(q):
                        bufb[nb_] = bufa[x] if b == a else routes[b, x]
                        nb_ += 1
                    for y in range(seg):
                        bufb[nb_] = routes[a, p + (seg - 1 - y if rev else y)]
                        nb_ += 1
                    for x in range(q, src_len):
                        bufb[nb_] = bufa[x] if b == a else routes[b, x]
                        nb_ += 1
                    tb = _price(bufb, nb_, b, start_obj, obj_obj, obj_rec, rec_obj, rec_rec, toss, rec, handling,
                                t_pick, cap, s)
                    priced += 1
                    if b == a:
                        mx, tot = _figures(times, k, a, tb, -1, 0.0)
                    else:
                        mx, tot = _figures(times, k, a, ta_wo, b, tb)
                    if _better(mx, tot, cur_mx, cur_tot, makespan):
                        if b == a:
                            for x in range(nb_):
                                routes[a, x] = bufb[x]
                            times[a] = tb
                        else:
                            for x in range(na):
                                routes[a, x] = bufa[x]
                            lens[a] = na
                            times[a] = ta_wo
                            for x in range(nb_):
                                routes[b, x] = bufb[x]
                            lens[b] = nb_
                            times[b] = tb
                        return priced, 1
    # -- swap with an object of another robot
    for b in range(k):
        if b == a:
            continue
        for q in range(lens[b]):
            for x in range(la):
                bufa[x] = routes[a, x]
            for x in range(lens[b]):
                bufb[x] = routes[b, x]
            bufa[p], bufb[q] = routes[b, q], routes[a, p]
            ta = _price(bufa, la, a, start_obj, obj_obj, obj_rec, rec_obj, rec_rec, toss, rec, handling, t_pick,
                        cap, s)
            tb = _price(bufb, lens[b], b, start_obj, obj_obj, obj_rec, rec_obj, rec_rec, toss, rec, handling,
                        t_pick, cap, s)
            priced += 2
            mx, tot = _figures(times, k, a, ta, b, tb)
            if _better(mx, tot, cur_mx, cur_tot, makespan):
                routes[a, p], routes[b, q] = bufa[p], bufb[q]
                times[a], times[b] = ta, tb
                return priced, 1
    # -- reverse a segment of a's route from p (2-opt)
    for q in range(p + 2, la + 1):
        for x in range(la):
            bufa[x] = routes[a, x]
        for y in range(q - p):
            bufa[p + y] = routes[a, q - 1 - y]
        ta = _price(bufa, la, a, start_obj, obj_obj, obj_rec, rec_obj, rec_rec, toss, rec, handling, t_pick, cap, s)
        priced += 1
        mx, tot = _figures(times, k, a, ta, -1, 0.0)
        if _better(mx, tot, cur_mx, cur_tot, makespan):
            for x in range(la):
                routes[a, x] = bufa[x]
            times[a] = ta
            return priced, 1
    # -- exchange a's tail from p with another robot's tail from q (2-opt*)
    for b in range(k):
        if b == a:
            continue
        lb = lens[b]
        for q in range(lb + 1):
            na = 0
            for x in range(p):
                bufa[na] = routes[a, x]
                na += 1
            for x in range(q, lb):
                bufa[na] = routes[b, x]
                na += 1
            nb_ = 0
            for x in range(q):
                bufb[nb_] = routes[b, x]
                nb_ += 1
            for x in range(p, la):
                bufb[nb_] = routes[a, x]
                nb_ += 1
            ta = _price(bufa, na, a, start_obj, obj_obj, obj_rec, rec_obj, rec_rec, toss, rec, handling, t_pick, cap, s)
            tb = _price(bufb, nb_, b, start_obj, obj_obj, obj_rec, rec_obj, rec_rec, toss, rec, handling, t_pick,
                        cap, s)
            priced += 2
            mx, tot = _figures(times, k, a, ta, b, tb)
            if _better(mx, tot, cur_mx, cur_tot, makespan):
                for x in range(na):
                    routes[a, x] = bufa[x]
                lens[a] = na
                for x in range(nb_):
                    routes[b, x] = bufb[x]
                lens[b] = nb_
                times[a], times[b] = ta, tb
                return priced, 1
    return priced, 0


@nb.njit(cache=True)
def _descend(routes, lens, times, order, state, max_priced, makespan, start_obj, obj_obj, obj_rec, rec_obj,
             rec_rec, toss, rec, handling, t_pick, cap, s):
    """First-improvement descent: objects in ``order`` (cyclic, from ``state[0]``), each leading
    its moves; ends after a whole pass with no improvement (``state[1]`` counts the quiet objects)
    or once ``max_priced`` candidates are priced (resumable from ``state``). Returns the candidates
    priced and the moves applied."""
    k = routes.shape[0]
    n = order.shape[0]
    bufa = np.empty(routes.shape[1], dtype=np.int64)
    bufb = np.empty(routes.shape[1], dtype=np.int64)
    priced, moves = 0, 0
    while state[1] < n and priced < max_priced:
        i = order[state[0] % n]
        state[0] += 1
        state[1] += 1
        fa, fp = -1, -1
        for r in range(k):
            for x in range(lens[r]):
                if routes[r, x] == i:
                    fa, fp = r, x
        got, applied = _try_object(routes, lens, times, fa, fp, makespan, start_obj, obj_obj, obj_rec, rec_obj,
                                   rec_rec, toss, rec, handling, t_pick, cap, s, bufa, bufb)
        priced += got
        if applied:
            moves += 1
            state[1] = 0
    return priced, moves


def descend(rt: RouteTables, routes: list, meter, rng: np.random.Generator, chunk: int = 20_000) -> tuple[list, int]:
    """``routes`` (one object list per robot) improved to a local optimum of the kernel's moves,
    or as far as ``meter`` (``tick``, ``exhausted``; one iteration per candidate priced) lets it,
    in chunks of ``chunk`` candidates; returns the routes and the candidates priced."""
    k = len(routes)
    n = sum(len(r) for r in routes)
    arr = np.full((k, max(1, n)), -1, dtype=np.int64)
    lens = np.zeros(k, dtype=np.int64)
    for r, route in enumerate(routes):
        arr[r, :len(route)] = route
        lens[r] = len(route)
    times = np.array([rt.price(r, routes[r]) for r in range(k)], dtype=np.float64)
    order = np.array([int(i) for i in rng.permutation(n)], dtype=np.int64) if n else np.zeros(0, dtype=np.int64)
    state = np.zeros(2, dtype=np.int64)
    total = 0
    while n and state[1] < n and not meter.exhausted():
        cap = chunk
        last = getattr(meter, "iterations_left", None)
        if last is not None:
            left = last()
            if left is not None:
                cap = max(1, min(chunk, int(left)))
        priced, _ = _descend(arr, lens, times, order, state, cap, rt.makespan, *rt.args())
        meter.tick(int(priced))
        total += int(priced)
    return [[int(x) for x in arr[r, :lens[r]]] for r in range(k)], total
