"""The fleet ``ordering`` search (issue 21 item 4): assignment and sequencing together.

A giant tour (nearest neighbour on static set-to-set distances from robot 0's start) is split
among the robots by dynamic programming (consecutive segments, each cut into trips of its robot's
capacity: pick them, then deliver nearest receptacle first), then improved by an iterated local
search on static distances (objects not blocking, collisions ignored: an estimate), compiled in
``tidyplan.fleet.route_search`` (relocate, swap, 2-opt, 2-opt*; kicks of the best routes).
Halfway, the best routes are executed by the fleet baseline's machinery
(``fleet_baseline(orders=...)``: the same legs, waits and SIPP paths) and judged, and the estimate
is calibrated on that execution (seconds per object); at the end the best distinct local optima
are executed and judged. The fleet greedy plan is the floor, so the result is never worse than
greedy's. Where one pass of its moves fits, half of the budget left after greedy refines the best
plan on the judged objective itself (``tidyplan.fleet.refine``: moves on the robots' job
sequences, each candidate executed and judged).
"""

from __future__ import annotations

import math
import numpy as np

from tidyplan.budget import BudgetMeter
from tidyplan.errors import FleetPlanError, PlannerRefusedError, TidyplanError
from tidyplan.fleet.baseline import fleet_baseline
from tidyplan.fleet.bound import StaticTables, static_tables
from tidyplan.fleet.judge import FleetResult, judge
from tidyplan.fleet.plan import FleetPlan
from tidyplan.fleet.refine import Evaluator, refine, scripts_of
from tidyplan.fleet.route_search import RouteTables, descend
from tidyplan.fleet.world import FleetWorld

#: the share of the budget left after the greedy floor that refine takes where one pass of its
#: moves fits in it, and where it does not (the static search has the rest; on fleet.yaml's floor
#: refine judged 1-7 candidates in its 10% of 10 s and never improved on the search's plan)
REFINE_SHARE, REFINE_SHARE_LARGE = 0.5, 0.0
#: the routes whose estimates ``_Pricer`` keeps (about 100 MB at most on a 60-object floor)
MEMO_SIZE = 200_000
#: the best local optima (distinct, by estimate) executed and judged after the static search, at
#: most: the estimate ignores objects in the way, so the best estimate is not always the best plan
EXECUTIONS = 12
#: the share of the search's time kept for those executions (at least one execution's time): on
#: fleet.yaml's floor the judged makespans of estimates within 0.5% of each other differ by 2-4%
EXECUTE_SHARE = 0.3
#: a local optimum is executed and judged only where its estimate is within this share of the
#: best estimate (an execution costs as much as millions of priced moves)
EXECUTE_SLACK = 0.02


def _refine_share(fw: FleetWorld, meter: BudgetMeter, exec_s: float) -> float:
    """``REFINE_SHARE`` where one pass of refine's moves (about ``4 k n^2`` judged candidates, each
    an execution of about ``exec_s`` seconds or ``n`` iterations) fits in that share of what is
    left, else ``REFINE_SHARE_LARGE``: on larger floors the static search's cheap moves matter more."""
    n, k = fw.n_objects, fw.n_robots
    one_pass = 4 * k * n * n + 1
    b = meter.budget
    fits = True
    if b.iterations is not None:
        fits = one_pass * max(1, n) <= REFINE_SHARE * (b.iterations - meter.iterations)
    if meter.deadline is not None:
        fits = fits and one_pass * exec_s <= REFINE_SHARE * meter.remaining()
    return REFINE_SHARE if fits else REFINE_SHARE_LARGE


class _Pricer:
    """Static-distance estimate of each robot's completion time for a list of objects."""

    def __init__(self, fw: FleetWorld, tab: StaticTables):
        self.fw, self.tab = fw, tab
        self.rt = RouteTables(fw, tab)  # the compiled pricer's arrays (``tidyplan.fleet.route_search``)
        self.memo: dict = {}  # (robot, route) -> its estimate: local search prices a route many times
        self.base_handling = self.rt.handling.copy()
        self.per_object = 0.0

    def calibrate(self, per_object: float) -> None:
        """Add ``per_object`` seconds to every object's handling in the estimate (what executing
        costs beyond the set-to-set distances, per object: the robot cannot stand on the nearest
        reaching cell for both its way in and its way out); forgets the memo."""
        self.per_object = per_object
        self.rt.handling = self.base_handling + per_object
        self.memo.clear()

    def trips(self, r: int, objs: list) -> list:
        c = int(self.fw.capacity[r])
        return [objs[a:a + c] for a in range(0, len(objs), c)]

    def robot(self, r: int, objs: list) -> float:
        """Robot ``r``'s estimated time to complete ``objs`` in order, trips of its capacity
        (memoised, at most ``MEMO_SIZE`` routes kept)."""
        key = (r, tuple(objs))
        got = self.memo.get(key)
        if got is None:
            if len(self.memo) >= MEMO_SIZE:
                self.memo.clear()
            got = self.memo[key] = self._robot(r, objs)
        return got

    def _robot(self, r: int, objs: list) -> float:
        return self.rt.price(r, objs)

    def objective(self, times: list) -> tuple:
        total = float(sum(times))
        return (max(times), total) if self.fw.objective == "makespan" else (total, max(times))


def split_tour(pr: _Pricer, tour: list) -> list:
    """The tour cut into one consecutive segment per robot (robots in index order), minimising
    the objective's estimate (max or sum of the robots' times) by dynamic programming."""
    k, n = pr.fw.n_robots, len(tour)
    mk = pr.fw.objective == "makespan"
    best = [[math.inf] * (n + 1) for _ in range(k + 1)]
    cut = [[0] * (n + 1) for _ in range(k + 1)]
    best[0][0] = 0.0
    for r in range(k):
        for a in range(n + 1):
            if not math.isfinite(best[r][a]):
                continue
            for b in range(a, n + 1):
                c = pr.robot(r, tour[a:b])
                v = max(best[r][a], c) if mk else best[r][a] + c
                if v < best[r + 1][b]:
                    best[r + 1][b], cut[r + 1][b] = v, a
    out, b = [], n
    for r in range(k, 0, -1):
        a = cut[r][b]
        out.append(list(tour[a:b]))
        b = a
    return out[::-1]


def nearest_tour(tab: StaticTables) -> list:
    """Nearest neighbour over the objects from robot 0's start (static set-to-set distances)."""
    n = tab.obj_obj.shape[0]
    left = set(range(n))
    cur = min(left, key=lambda i: (tab.start_obj[0, i], i))
    tour = [cur]
    left.remove(cur)
    while left:
        cur = min(left, key=lambda i: (tab.obj_obj[cur, i], i))
        tour.append(cur)
        left.remove(cur)
    return tour


def fleet_ordering(fw: FleetWorld, meter: BudgetMeter, seed: int = 0, who: str = "ordering"
                   ) -> tuple[FleetPlan, FleetResult, dict]:
    """The fleet ordering plan of ``fw`` (see the module docstring), its judged result and stats.
    The greedy plan is planned and judged first (the floor); the search and the execution of its
    best order are skipped when the budget would not cover them (noted in ``meter.cut``). Where the
    judge rejects greedy's plan (a gap of the baseline's path layer), the search goes on and the
    judge's error is raised only if no searched order is valid either."""
    clock = meter.clock
    t = clock()
    best_plan = fleet_baseline(fw, who=who)
    floor_error = None
    try:
        best = judge(fw, best_plan, planner=who)
    except FleetPlanError as exc:  # the baseline's path layer has gaps: the search may still succeed
        floor_error, best_plan, best = exc, None, None
    greedy_s = clock() - t
    stats: dict = {"greedy_t_total": None if best is None else best.t_total, "chosen": "greedy", "moves": 0}
    if floor_error is None and (fw.n_objects == 0 or meter.remaining() < 1.3 * greedy_s or meter.exhausted()):
        if fw.n_objects:
            meter.cut("the search (the greedy floor used the budget)")
        return best_plan, best, stats
    tab = static_tables(fw)
    pr = _Pricer(fw, tab)
    rng = np.random.default_rng(seed)
    routes = split_tour(pr, nearest_tour(tab))
    exec_s = greedy_s  # what executing one order costs, about: greedy's own time at first
    share = 1.0 - _refine_share(fw, meter, greedy_s)  # refine has the rest
    half = _Reserve(meter, 0.0, share=share)
    # the static search keeps ``EXECUTE_SHARE`` of its time for executing its best orders
    left = share * meter.remaining()
    reserve = 1.5 * exec_s if math.isinf(left) else max(1.5 * exec_s, EXECUTE_SHARE * left)
    search = _Reserve(meter, reserve + 0.01, share=share)
    # its first half, after which the best order is executed and the estimate calibrated on it
    first = (search if math.isinf(left) or fw.n_objects < 2
             else _Reserve(meter, reserve + 0.5 * max(0.0, left - reserve) + 0.01, share=share))
    rs = _Search(pr, rng, stats, clock)
    rs.run(routes, first)
    executed: dict = {}  # routes' key -> the judged t_total (None where the path layer failed)

    def execute(key, est, routes, calibrate: bool = False) -> None:
        nonlocal best_plan, best, exec_s
        t = clock()
        got = _execute(fw, pr, routes, who, stats)
        exec_s = max(exec_s, clock() - t)
        executed[key] = None if got is None else got[1].t_total
        stats.setdefault("executions", []).append((round(est[0], 1), None if got is None else round(got[1].t_total, 1)))
        if got is not None and (best is None or got[1].t_total < best.t_total - 1e-9):
            best_plan, best, stats["chosen"] = got[0], got[1], "search"
            stats["estimate"] = est[0]
        if calibrate and got is not None and fw.n_objects:
            done = [pr.robot(r, routes[r]) for r in range(fw.n_robots)]
            over = sum(max(0.0, x.finish - e) for x, e in zip(got[1].robots, done))
            pr.calibrate(over / fw.n_objects)
            stats["per_object_s"] = pr.per_object
            rs.reprice()

    if first is not search and not search.exhausted() and meter.remaining() >= 1.2 * exec_s:
        key, est, routes = rs.best()
        execute(key, est, routes, calibrate=True)
        rs.run(rs.best()[2], search)
    for key, est, routes in rs.ranked(EXECUTIONS):
        if key in executed:
            continue
        if est[0] > rs.best()[1][0] * (1.0 + EXECUTE_SLACK) + 1e-9 or (executed and meter.deadline is not None
                                                                        and half.exhausted()):
            break
        if meter.remaining() < 1.2 * exec_s:
            if not executed:
                meter.cut("executing a searched order (no budget left for its legs)")
            break
        execute(key, est, routes)
    stats.update(rounds=rs.rounds, executed=len(executed), search_s=rs.seconds, execute_s=exec_s, greedy_s=greedy_s)
    if best is None:
        raise floor_error
    # the rest: job sequences priced by the judge itself (its first candidate is a whole execution:
    # not started where that would not fit)
    if fw.n_objects and not meter.exhausted() and meter.remaining() > 2.5 * exec_s:
        ev = Evaluator(fw, who)
        t = clock()
        key, plan, res, _ = refine(fw, scripts_of(fw, best_plan), ev, _Reserve(meter, 1.2 * exec_s + 0.01), rng)
        stats.update(refined=ev.evals, refine_s=clock() - t)
        if res is not None and res.t_total < best.t_total - 1e-9:
            best_plan, best, stats["chosen"] = plan, res, "refine"
    return best_plan, best, stats


class _Search:
    """The static search: descents (``route_search.descend``) from kicks of the best routes, every
    local optimum kept with its estimate (``pool``), resumable under another budget view."""

    def __init__(self, pr: _Pricer, rng: np.random.Generator, stats: dict, clock):
        self.pr, self.rng, self.stats, self.clock = pr, rng, stats, clock
        self.pool: dict = {}  # routes' key -> (estimate, routes)
        self.rounds, self.seconds = 0, 0.0

    def _estimate(self, routes: list) -> tuple:
        return self.pr.objective([self.pr.robot(r, routes[r]) for r in range(self.pr.fw.n_robots)])

    def run(self, routes: list, view) -> None:
        """Descend from ``routes``, then from kicks of the best, until ``view`` ends (one descent at least)."""
        t = self.clock()
        while True:
            routes, priced = descend(self.pr.rt, routes, view, self.rng)
            self.stats["moves"] += priced
            self.rounds += 1
            self.pool.setdefault(tuple(tuple(r) for r in routes), (self._estimate(routes), routes))
            if view.exhausted() or self.pr.fw.n_objects < 2:
                break
            routes = _kick(self.best()[2], self.rng)
        self.seconds += self.clock() - t

    def reprice(self) -> None:
        """Every kept local optimum priced again (after ``_Pricer.calibrate``)."""
        self.pool = {key: (self._estimate(routes), routes) for key, (_, routes) in self.pool.items()}

    def ranked(self, n: int) -> list:
        """The ``n`` best kept local optima, ``(key, estimate, routes)``, best first."""
        got = sorted(self.pool.items(), key=lambda kv: kv[1][0])[:n]
        return [(key, est, routes) for key, (est, routes) in got]

    def best(self) -> tuple:
        return self.ranked(1)[0]


def _execute(fw: FleetWorld, pr: _Pricer, routes: list, who: str, stats: dict):
    """(plan, judged result) of ``routes`` by the baseline's legs; None when it deadlocks or sticks."""
    orders = [pr.trips(r, routes[r]) for r in range(fw.n_robots)]
    try:
        plan = fleet_baseline(fw, who=who, orders=orders)
        return plan, judge(fw, plan, planner=who)
    except (PlannerRefusedError, TidyplanError) as exc:  # a deadlock or a stuck order: skip it
        stats["failed_orders"] = stats.get("failed_orders", 0) + 1
        stats["last_failure"] = str(exc)
        return None


def _kick(routes: list, rng: np.random.Generator) -> list:
    """A perturbation for the next round: two or three objects moved to random robots and places."""
    out = [list(r) for r in routes]
    for _ in range(int(rng.integers(2, 4))):
        a = int(rng.choice([r for r in range(len(out)) if out[r]]))
        i = out[a].pop(int(rng.integers(len(out[a]))))
        b = int(rng.integers(len(out)))
        out[b].insert(int(rng.integers(len(out[b]) + 1)), i)
    return out


class _Reserve:
    """A meter's view that ends ``reserve`` seconds before its deadline (iterations unchanged), or
    with ``share`` at that share of what is left of both now, or when the view ``until`` ends."""

    def __init__(self, meter: BudgetMeter, reserve: float, share: float = 1.0, until=None):
        self.meter, self.reserve, self.until = meter, reserve, until
        b = meter.budget
        self.last_iteration = (None if b.iterations is None
                               else meter.iterations + share * (b.iterations - meter.iterations))
        self.deadline = None if meter.deadline is None else meter.clock() + share * meter.remaining()

    def tick(self, n: int = 1) -> None:
        self.meter.tick(n)

    def iterations_left(self):
        """Iterations before this view ends (None without an iterations budget)."""
        left = None if self.last_iteration is None else self.last_iteration - self.meter.iterations
        if self.until is not None:
            other = self.until.iterations_left()
            left = other if left is None else (left if other is None else min(left, other))
        return left

    def exhausted(self) -> bool:
        m = self.meter
        if self.until is not None and self.until.exhausted():
            return True
        if self.last_iteration is not None and m.iterations >= self.last_iteration:
            return True
        return self.deadline is not None and self.deadline - m.clock() <= self.reserve
