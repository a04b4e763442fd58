"""How much of a 2 s budget ordering spends on setup at scale (issue 9, point 3).

For 200x200/150 and 200x200/100 furnished floors (3 seeds, benchmarks/_instances.py), after JIT
warm-up: wall seconds of ``plan``, the setup (fallback plan + static model + first exact
evaluation, from the plan's stats) as a share of the budget, the LNS iterations that follow, and
what was cut.

    python benchmarks/bench_setup.py
"""
import sys, time
sys.path.insert(0, "benchmarks")
from _instances import random_instances
import tidyplan as tp
from tidyplan.planners.base import Budget
from tidyplan.study.warmup import warm_up
warm_up(["ordering"])
for size, n, furn in ((200, 150, False), (200, 100, True)):
    for seed in range(3):
        sc = random_instances(size, n, n // 2, seed=seed, furniture=furn)[0]
        w = tp.World.from_scenario(sc)
        t0 = time.perf_counter()
        pl = tp.make_planner("ordering").plan(tp.CleanupMDP(w), Budget(seconds=2.0))
        dt = time.perf_counter() - t0
        st = pl.stats
        setup = st.get("fallback_s", 0) + st.get("static_model_s", 0) + st.get("exact_eval_s", 0)
        print(f"{size}x{size}/{n}{' f' if furn else ''} seed {seed}: wall {dt:.2f} s, setup (fallback+model+first exact) {setup:.3f} s = {100*setup/2:.1f}% of 2 s, "
              f"lower bound {st.get('lower_bound_s', 0):.3f} s after the search, iterations {st.get('iterations')}, model {st.get('model')}, cut {st['budget']['cut']}")
