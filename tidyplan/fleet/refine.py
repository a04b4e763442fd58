"""Local search over the robots' job sequences, every candidate executed by the path layer and
judged (fleet ``ordering``'s last phase, issue 21 item 4).

A job sequence ("script", as ``tidyplan.fleet.baseline.Run`` takes it) is a robot's picks
(``i >= 0``) and places (``-1 - m``: every carried object of receptacle ``m``) in order; what a
script leaves carried is delivered nearest receptacle first. The moves, between robots and within
one: relocate an object (its place with the next place of its receptacle, or right after its
pick), swap two objects, move a place (cutting or merging trips, reordering deliveries), and
exchange the tails of two robots' sequences at trip boundaries. Each candidate is priced by its
judged objective (the exact evaluation; the static estimate cannot see objects in the way or robots
waiting for each other), first improvement, until a local optimum or the budget ends.
"""

from __future__ import annotations

import math
from typing import Iterator, Optional

import numpy as np

from tidyplan.errors import TidyplanError
from tidyplan.fleet.baseline import Run
from tidyplan.fleet.judge import FleetResult, judge
from tidyplan.fleet.plan import FleetPlan, Place
from tidyplan.fleet.world import FleetWorld


def scripts_of(fw: FleetWorld, plan: FleetPlan) -> list[list[int]]:
    """The job sequences of ``plan``: its picks and its places, by receptacle (one step for the
    places of one receptacle in a row)."""
    wd = fw.world
    out = []
    for acts in plan.robots:
        steps: list[int] = []
        held: list[int] = []
        for a in acts:
            if isinstance(a, int) and a >= 9:
                steps.append(a - 9)
                if not wd.obj_toss[a - 9]:
                    held.append(a - 9)
            elif (isinstance(a, int) and a == 8) or isinstance(a, Place):
                i = held[0] if not isinstance(a, Place) else a.obj
                held.remove(i)
                step = -1 - int(wd.obj_rec[i])
                if not steps or steps[-1] != step:
                    steps.append(step)
        out.append(steps)
    return out


def normalise(fw: FleetWorld, r: int, script: list) -> Optional[list]:
    """``script`` for robot ``r`` with the places that would place nothing dropped; None when a
    pick would find its basket full."""
    wd, cap = fw.world, int(fw.capacity[r])
    held: list[int] = []
    out = []
    for s in script:
        if s >= 0:
            if len(held) >= cap:
                return None
            if not wd.obj_toss[s]:
                held.append(s)
            out.append(s)
        else:
            here = [i for i in held if -1 - int(wd.obj_rec[i]) == s]
            if here and (not out or out[-1] != s):
                held = [i for i in held if i not in here]
                out.append(s)
    return out


class Evaluator:
    """Judged objective of job sequences, cached: ``(key, plan, result)`` with key ``(objective,
    the other figure)``, ``(inf, inf)`` where the path layer finds no plan."""

    def __init__(self, fw: FleetWorld, who: str):
        self.fw, self.who = fw, who
        self.cache: dict = {}
        self.evals = 0

    def __call__(self, scripts: list) -> tuple:
        key = tuple(tuple(s) for s in scripts)
        got = self.cache.get(key)
        if got is None:
            self.evals += 1
            got = (math.inf, math.inf), None, None
            run = Run(self.fw, self.who, ranking=tuple(range(self.fw.n_robots)), scripts=scripts)
            try:
                run.advance()
                plan = run.plan()
                res = judge(self.fw, plan, planner=self.who, strict=False)
                if res.valid and sum(x.objects for x in res.robots) == self.fw.n_objects:
                    got = _key(res), plan, res
            except TidyplanError:
                pass
            self.cache[key] = got
        return got


def _key(res: FleetResult) -> tuple:
    return (res.t_total, res.t_sum if res.objective == "makespan" else res.makespan)


def neighbours(fw: FleetWorld, scripts: list, rng: np.random.Generator) -> Iterator[list]:
    """Every move of the module docstring from ``scripts``, normalised, in a random order of kinds
    and robots (each distinct candidate once)."""
    k, wd = len(scripts), fw.world
    seen = {tuple(tuple(s) for s in scripts)}

    def emit(changed: dict) -> Optional[list]:
        out = []
        for r in range(k):
            s = changed.get(r, scripts[r])
            s = normalise(fw, r, s) if r in changed else s
            if s is None:
                return None
            out.append(s)
        key = tuple(tuple(s) for s in out)
        if key in seen:
            return None
        seen.add(key)
        return out

    def place_after(s: list, q: int, i: int) -> list:
        """``s`` with object ``i``'s pick at ``q``: placed by the next place of its receptacle, or
        appended (the two variants of relocate: here, and right after its pick)."""
        s = s[:q] + [i] + s[q:]
        if wd.obj_toss[i]:
            return [s]
        m = -1 - int(wd.obj_rec[i])
        own = s[:q + 1] + [m] + s[q + 1:]
        return [s if m in s[q + 1:] else s + [m], own]

    kinds = ["relocate", "swap", "place", "tails"]
    for kind in [kinds[j] for j in rng.permutation(len(kinds))]:
        for a in (int(x) for x in rng.permutation(k)):
            picks = [p for p, s in enumerate(scripts[a]) if s >= 0]
            if kind == "relocate":
                for p in picks:
                    i = scripts[a][p]
                    base = scripts[a][:p] + scripts[a][p + 1:]
                    for b in range(k):
                        src = base if b == a else scripts[b]
                        for q in range(len(src) + 1):
                            for s in place_after(src, q, i):
                                got = emit({a: base, b: s} if b != a else {a: s})
                                if got is not None:
                                    yield got
            elif kind == "swap":
                for p in picks:
                    for b in range(a + 1, k):
                        for q, j in enumerate(scripts[b]):
                            if j < 0:
                                continue
                            sa, sb = list(scripts[a]), list(scripts[b])
                            sa[p], sb[q] = j, scripts[a][p]
                            got = emit({a: _fix_places(fw, sa), b: _fix_places(fw, sb)})
                            if got is not None:
                                yield got
            elif kind == "place":
                for p, s in enumerate(scripts[a]):
                    if s >= 0:
                        continue
                    base = scripts[a][:p] + scripts[a][p + 1:]
                    for q in range(len(base) + 1):
                        got = emit({a: _fix_places(fw, base[:q] + [s] + base[q:])})
                        if got is not None:
                            yield got
            else:
                for b in range(a + 1, k):
                    for p in _boundaries(fw, a, scripts[a]):
                        for q in _boundaries(fw, b, scripts[b]):
                            got = emit({a: scripts[a][:p] + scripts[b][q:], b: scripts[b][:q] + scripts[a][p:]})
                            if got is not None:
                                yield got


def _fix_places(fw: FleetWorld, s: list) -> list:
    """``s`` with a place appended for every object it picks and never places."""
    wd = fw.world
    held: list[int] = []
    for x in s:
        if x >= 0 and not wd.obj_toss[x]:
            held.append(x)
        elif x < 0:
            held = [i for i in held if -1 - int(wd.obj_rec[i]) != x]
    tail = []
    for i in held:
        m = -1 - int(wd.obj_rec[i])
        if m not in tail:
            tail.append(m)
    return s + tail


def _boundaries(fw: FleetWorld, r: int, s: list) -> list:
    """The positions of ``s`` where robot ``r`` carries nothing (trip boundaries), its end included."""
    wd = fw.world
    held: set = set()
    out = [0]
    for p, x in enumerate(s):
        if x >= 0 and not wd.obj_toss[x]:
            held.add(x)
        elif x < 0:
            held = {i for i in held if -1 - int(wd.obj_rec[i]) != x}
        if not held:
            out.append(p + 1)
    return out


def refine(fw: FleetWorld, scripts: list, ev: Evaluator, meter, rng: np.random.Generator) -> tuple:
    """First-improvement local search from ``scripts`` on the judged objective, with a random kick
    (two objects relocated) at each local optimum, while ``meter`` (a budget view: ``tick``,
    ``exhausted``) lasts; one candidate costs ``n_objects`` iterations (an execution has about
    one leg per object, where a static move is priced in one). Returns the best ``(key, plan, result, scripts)`` seen."""
    cur_key, cur_plan, cur_res = ev(scripts)
    best = (cur_key, cur_plan, cur_res, scripts)
    while not meter.exhausted():
        improved = False
        for cand in neighbours(fw, scripts, rng):
            if meter.exhausted():
                break
            meter.tick(max(1, fw.n_objects))  # an execution costs about one priced move per object
            key, plan, res = ev(cand)
            if key < tuple(x - 1e-9 for x in cur_key):
                scripts, cur_key, improved = cand, key, True
                if key < best[0]:
                    best = (key, plan, res, cand)
                break
        if not improved:
            if fw.n_objects < 2 or meter.exhausted():
                break
            scripts = _kick(fw, best[3], rng)
            cur_key = ev(scripts)[0]
    return best


def _kick(fw: FleetWorld, scripts: list, rng: np.random.Generator) -> list:
    """Two random objects moved to random robots and places (their places after their picks)."""
    out = [list(s) for s in scripts]
    for _ in range(2):
        a = int(rng.choice([r for r in range(len(out)) if any(x >= 0 for x in out[r])]))
        p = int(rng.choice([j for j, x in enumerate(out[a]) if x >= 0]))
        i = out[a].pop(p)
        b = int(rng.integers(len(out)))
        q = int(rng.integers(len(out[b]) + 1))
        out[b].insert(q, i)
    for r in range(len(out)):
        fixed = normalise(fw, r, _fix_places(fw, out[r]))
        if fixed is None:  # a basket overfilled: deliver right after each pick instead
            fixed = normalise(fw, r, _fix_places(fw, _one_by_one(fw, out[r])))
        out[r] = fixed
    return out


def _one_by_one(fw: FleetWorld, s: list) -> list:
    """The picks of ``s``, each place object placed right after its pick."""
    wd = fw.world
    out = []
    for x in s:
        if x >= 0:
            out.append(x)
            if not wd.obj_toss[x]:
                out.append(-1 - int(wd.obj_rec[x]))
    return out
