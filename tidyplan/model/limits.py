"""The limits on untrusted input: file size, YAML shape, value ranges and floor memory.

One place for every bound the loader and the model constructors enforce (docs/scenarios.md lists
them), so a file and a ``Scenario`` built in code are held to the same numbers.
"""

from __future__ import annotations

import os
from typing import Any, Optional

#: Largest scenario file read, in bytes.
MAX_FILE_BYTES = 8 * 1024 * 1024
#: Most YAML nodes in one file, counted with aliases expanded (stops alias "billion laughs" bombs).
MAX_YAML_NODES = 200_000
#: Deepest YAML nesting (a scenario file needs about 5 levels).
MAX_YAML_DEPTH = 40
#: Longest string anywhere in a file (names, primitives, planner names).
MAX_STRING = 200
#: How much of a bad value an error message quotes.
QUOTE_CHARS = 80

#: Most memory a floor's model may need: the World's arrays plus one distance field (2 GiB),
#: further bounded by the memory this machine has available.
MAX_MODEL_BYTES = 2 * 1024**3
#: Bytes per floor cell: World (static_free 1 + obj_at 8) + a distance field with its Dijkstra
#: work arrays (dist 8 + parent 8 + settled 1 + lastb 8 + buckets 12) + a reachability flood
#: (seen 1 + stack 8) and the enterable masks (2).
BYTES_PER_CELL = 9 + 37 + 9 + 2
#: Bytes per object on top of the floor (object arrays, reach cells, per-object bookkeeping).
BYTES_PER_OBJECT = 4096

MAX_SIDE = 1_000_000            # grid.size, each side
MAX_OBJECTS = 10_000            # objects listed or drawn
MAX_RECEPTACLES = 1_000
MAX_OBSTACLE_ENTRIES = 100_000  # entries of obstacles:
MAX_OBSTACLE_CELLS = 4_000_000  # cells they cover, after expanding rects
MAX_PLANNERS = 100
MAX_BUDGETS = 100               # entries of one budget ladder
MAX_SEED = 2**32 - 1            # seeds; seed + episodes - 1 must stay below too
MAX_EPISODES = 10_000           # random.episodes, sweep.seeds
MAX_MC_EPISODES = 10_000        # dynamics.episodes
MAX_ITERATIONS = 10**9          # budget.iterations
MAX_SECONDS = 86_400.0          # budget.seconds (a day)
CELL_M = (1e-3, 100.0)          # grid.cell_m, metres
V_PEAK = (1e-3, 100.0)          # robot.v_peak, m/s
MAX_HANDLING_S = 3_600.0        # robot.t_toss, robot.t_pick, seconds
MAX_REACH = 100                 # robot.reach, Chebyshev cells
MAX_ROBOTS = 1_000              # fleet.robots (SPEC 9)
MAX_CAPACITY = MAX_OBJECTS      # robot.capacity, objects carried at once (SPEC 9)


def vi_statuses(n_objects: int, n_place: int) -> int:
    """Object statuses of the full state space: every done mask with the gripper empty, plus every
    (mask, carried place object not in the mask)."""
    return (1 << n_objects) + (n_place << (n_objects - 1) if n_place else 0)


def vi_states(world) -> int:
    """States a full value iteration holds: cells x ``vi_statuses`` (``vi`` refuses past memory,
    ``rtdp`` reports the share of them it touched)."""
    n = int(world.n_objects)
    return int(world.n_cells) * vi_statuses(n, n - int(world.obj_toss.sum()))


def quote(value: Any, limit: int = QUOTE_CHARS) -> str:
    """``repr(value)`` cut to ``limit`` characters, so an error never echoes megabytes of input."""
    try:
        text = repr(value) if not isinstance(value, (list, dict, tuple)) or _small(value) else _short_repr(value)
    except Exception:  # pragma: no cover - exotic reprs
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def clip(text: str, limit: int = QUOTE_CHARS) -> str:
    """``text`` cut to ``limit`` characters (with ``...``)."""
    text = str(text)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _small(value: Any, budget: int = 64) -> bool:
    stack, n = [value], 0
    while stack:
        v = stack.pop()
        n += 1
        if n > budget:
            return False
        if isinstance(v, dict):
            stack += list(v.keys())[:budget] + list(v.values())[:budget]
        elif isinstance(v, (list, tuple)):
            stack += list(v[:budget])
        elif isinstance(v, str) and len(v) > QUOTE_CHARS:
            return False
    return True


def _short_repr(value: Any) -> str:
    if isinstance(value, dict):
        items = list(value.items())[:4]
        return "{" + ", ".join(f"{quote(k, 20)}: {quote(v, 20)}" for k, v in items) + (", ...}" if len(value) > 4 else "}")
    items = list(value[:4])
    open_, close = ("[", "]") if isinstance(value, list) else ("(", ")")
    return open_ + ", ".join(quote(v, 20) for v in items) + (", ...") * (len(value) > 4) + close


def available_memory() -> Optional[int]:
    """Bytes of memory available now (``MemAvailable``), or None where it cannot be read."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return None


def memory_limit() -> int:
    """The bytes a floor's model may use: ``MAX_MODEL_BYTES``, or less where less is available."""
    avail = available_memory()
    return MAX_MODEL_BYTES if avail is None else min(MAX_MODEL_BYTES, avail)


def estimate_bytes(width: int, height: int, n_objects: int = 0) -> int:
    """Bytes the World of a ``width`` x ``height`` floor and one distance field on it need."""
    return int(width) * int(height) * BYTES_PER_CELL + int(n_objects) * BYTES_PER_OBJECT


def floor_problem(width: int, height: int, n_objects: int = 0) -> Optional[str]:
    """None if the floor fits in memory, else the message (estimate, limit, fix)."""
    need, limit = estimate_bytes(width, height, n_objects), memory_limit()
    if need <= limit:
        return None
    side = int((limit / BYTES_PER_CELL) ** 0.5)
    return (f"a {width}x{height} floor needs about {_gib(need)} for its model and one distance field, over the "
            f"limit of {_gib(limit)} (tidyplan.model.limits.MAX_MODEL_BYTES, or the memory available); "
            f"use a smaller grid.size (at most about {side}x{side})")


def _gib(n: int) -> str:
    return f"{n / 1024**3:.2f} GiB" if n >= 1024**3 / 10 else f"{n / 1024**2:.0f} MiB"


def human_bytes(n: int) -> str:
    """``n`` bytes as the memory-guard messages write them (``1.23 GiB``, ``45 MiB``)."""
    return _gib(n)
