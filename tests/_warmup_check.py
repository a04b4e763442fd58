"""Run by tests/test_warmup.py in a subprocess (``python -m _warmup_check``, NUMBA_CACHE_DIR set):
``warm_up()``, then one run of every built-in planner in every mode it acts in, on floors other
than the warm-up's, recording every entry into numba's compiler (a compile or a load from the
cache) inside ``runner.execute``. Prints one JSON line: runs, offenders (run -> kernels, lock
entries), what warm-up compiled and loaded, and its seconds."""

from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import replace

import numba.core.event as ev

_current: list = [None]
_locks: dict = defaultdict(int)
_kernels: dict = defaultdict(set)


class _Lock(ev.Listener):
    def on_start(self, event):
        if _current[0] is not None:
            _locks[_current[0]] += 1

    def on_end(self, event):
        pass


class _Compile(ev.Listener):
    def on_start(self, event):
        if _current[0] is not None:
            f = event.data["dispatcher"].py_func
            _kernels[_current[0]].add(f"{f.__module__}.{f.__qualname__}")

    def on_end(self, event):
        pass


def _floors() -> dict:
    """Per mode, floors the warm-up does not use: a 12x12 floor with 5 objects, a 50x50 one with
    15 (with and without noise), and for observe a 20x20 one with 6: radius 4 with and without
    occlusion, and the object count unknown."""
    from tidyplan.model.dynamics import Dynamics
    from tidyplan.model.observe import Observe
    from tidyplan.model.scenario import parse_scenario
    from tidyplan.model.instances import scenario_instances

    def one(size, objects, seed):
        sf = parse_scenario({"name": f"check{size}", "grid": {"size": size},
                             "receptacles": ["drawer", "closet", "recycling_bin", "storage_box"],
                             "obstacles": [{"rect": [2, size // 2, size - 3, size // 2]}],
                             "random": {"objects": objects, "toss": objects // 2, "seed": seed, "episodes": 1}})
        return scenario_instances(sf)[0]

    noise = Dynamics(slip=0.1, grasp_fail=0.1)
    small, mid = one(12, 5, 1), one(50, 15, 2)
    seen = replace(one(20, 6, 3), observe=Observe(radius=4))
    return {"plain": {"small": small, "mid": mid},
            "noise": {"small": replace(small, dynamics=noise, mc_episodes=2), "mid": replace(mid, dynamics=noise, mc_episodes=1)},
            "observe": {"occluded": seen, "open": replace(seen, observe=Observe(radius=4, occlusion=False)),
                        "count-unknown": replace(seen, observe=Observe(radius=4, count_known=False))},
            "observe+noise": {"occluded": replace(seen, dynamics=noise, mc_episodes=1)}}


def main() -> None:
    from tidyplan.study import warmup
    from tidyplan.study.runner import RunTask, execute

    ev.register("numba:compiler_lock", _Lock())
    ev.register("numba:compile", _Compile())
    warm_s = warmup.warm_up()
    counts = warmup.kernel_counts()
    floors = _floors()
    runs = 0
    for name in warmup.builtin_planners():
        if name in warmup.OPTIONAL:
            continue
        for mode in warmup.planner_modes(name):
            for label, sc in floors[mode].items():
                if label == "mid" and (name == "vi" or (name == "rtdp" and mode == "noise")):
                    continue  # refused (vi: too many states) or minutes of search (rtdp under noise)
                budget = {"seconds": 0.2, "iterations": 200} if label == "mid" else None
                _current[0] = f"{name} {mode} {label}"
                execute(RunTask(sc, name, name, {}, budget, "check"))
                _current[0] = None
                runs += 1
    offenders = {k: {"locks": n, "kernels": sorted(_kernels[k])} for k, n in _locks.items() if n}
    print(json.dumps({"runs": runs, "offenders": offenders, "compiled": counts.compiled, "loaded": counts.loaded,
                      "warm_up_s": round(warm_s, 1)}))


if __name__ == "__main__":
    main()
