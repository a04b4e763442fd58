"""Concrete instances of a scenario file: explicit ones, or random ones drawn reproducibly.

Random contract: episode ``k`` uses ``numpy.random.default_rng(seed + k)``; on that generator, in
this order, the file's missing receptacle cells, the missing start, the object cells and each
object's receptacle are drawn from the free cells, then a fleet's missing starts of robots 1..
(SPEC 9: never on a cut cell of the free floor, nor is robot 0's); an infeasible draw is redrawn
from the same generator. The same file and seed give the same instances on every machine.

Free cells are an index array in row order (``y * W + x`` ascending), the same order and the same
generator calls as a list of cells would give, so the draws are those of the documented contract;
nothing here builds a Python object per floor cell.

Sweep files: their instances are the sweep's drawn instances, setting by setting (sizes outer,
object counts inner, or the explicit ``settings`` in order, as ``tidyplan.study.sweep.expand_sweep``
lists them), each with its seeds.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

import tidyplan.model.limits as L
from tidyplan.errors import InfeasibleScenarioError, ScenarioError
from tidyplan.model.cut_cells import is_cut_cell
from tidyplan.model.scenario import (Cell, ObjectSpec, Scenario, ScenarioFile, explicit_instance, file_layout, fleet_starts,
                                     make_instance, resolve_fleet)
from tidyplan.model.world import World, check_feasible

MAX_DRAWS = 1000
#: Redraw work cap: an episode makes at most ``MAX_DRAW_WORK // (cells + 10000 * objects)`` draws
#: (and at most MAX_DRAWS), so hopeless dense floors are refused instead of redrawn for hours.
MAX_DRAW_WORK = 200_000_000


def max_draws(width: int, height: int, n_objects: int) -> int:
    """How many draws an episode may make before its file is refused (deterministic)."""
    return max(10, min(MAX_DRAWS, MAX_DRAW_WORK // (width * height + 10_000 * n_objects)))


def _pick(free: np.ndarray, w: int, i) -> Cell:
    c = int(free[int(i)])
    return (c % w, c // w)


def _draw_start(rng: np.random.Generator, taken: np.ndarray, w: int, on_object: Optional[np.ndarray],
                floor: Optional[np.ndarray]) -> Cell:
    """One start drawn on a cell not ``taken`` (redrawn while on an explicit object or, with a
    ``floor`` given (fleets, SPEC 9), on a cut cell of it)."""
    free = np.flatnonzero(~taken)
    start = _pick(free, w, rng.integers(len(free)))
    while ((on_object is not None and on_object[start[1] * w + start[0]])
           or (floor is not None and is_cut_cell(floor, w, len(taken) // w, start[1] * w + start[0]))):
        start = _pick(free, w, rng.integers(len(free)))
    return start


def _draw(sf: ScenarioFile, rng: np.random.Generator, k: int, seed: int, base_taken: np.ndarray,
          obstacles: tuple, on_object: Optional[np.ndarray], starts: list) -> Optional[Scenario]:
    w, _ = sf.size
    taken = base_taken.copy()
    if isinstance(sf.receptacles, dict):
        recs = list(sf.receptacles.items())
    else:
        free = np.flatnonzero(~taken)
        idx = rng.choice(len(free), size=len(sf.receptacles), replace=False)
        recs = [(name, _pick(free, w, i)) for name, i in zip(sf.receptacles, idx)]
        if starts[0] is not None and tuple(starts[0]) in {c for _, c in recs}:
            return None  # a receptacle drawn on the given start: an infeasible draw, redrawn
        for _, (x, y) in recs:
            taken[y * w + x] = True
    floor = None
    if sf.fleet is not None:  # SPEC 9: a drawn start is never a cut cell of the free floor
        floor = ~base_taken
        for _, (x, y) in recs:
            floor[y * w + x] = False
        for c in starts[1:]:
            if c is not None:
                taken[c[1] * w + c[0]] = True
    start = starts[0]
    if start is None:
        start = _draw_start(rng, taken, w, on_object, floor)
    taken[start[1] * w + start[0]] = True
    if sf.random is None:
        return explicit_instance(sf, start, k, seed, fleet=_fleet_of(sf, rng, starts, start, taken, w, on_object, floor))
    r = sf.random
    free = np.flatnonzero(~taken)
    idx = rng.choice(len(free), size=r.objects, replace=False)
    rec_ids = rng.integers(len(recs), size=r.objects)
    objs = tuple(
        ObjectSpec(_pick(free, w, i), "toss" if j < r.toss else "place", recs[int(q)][0], f"{'toss' if j < r.toss else 'place'}{j}")
        for j, (i, q) in enumerate(zip(idx, rec_ids))
    )
    for o in objs:
        taken[o.cell[1] * w + o.cell[0]] = True
    fleet = _fleet_of(sf, rng, starts, start, taken, w, None, floor)
    return make_instance(sf, start, recs, objs, k, seed, obstacles=obstacles, fleet=fleet)


def _fleet_of(sf: ScenarioFile, rng: np.random.Generator, starts: list, start0: Cell, taken: np.ndarray, w: int,
              on_object: Optional[np.ndarray], floor: Optional[np.ndarray]):
    """The fleet of a draw: robot 0 on ``start0``, the given starts, the missing ones drawn (in
    robot order, after everything else of the episode) on cells nobody else holds."""
    if sf.fleet is None:
        return None
    cells = [start0]
    for c in starts[1:]:
        if c is None:
            c = _draw_start(rng, taken, w, on_object, floor)
            taken[c[1] * w + c[0]] = True
        cells.append(tuple(c))
    return resolve_fleet(sf, cells)


def _check_overrides(path: str, seed: Optional[int], episodes: Optional[int]) -> None:
    if seed is not None and not (isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed <= L.MAX_SEED):
        raise ScenarioError(path, "--seed", f"expected an integer in 0..{L.MAX_SEED}, got {L.quote(seed)}")
    if episodes is not None and not (isinstance(episodes, int) and not isinstance(episodes, bool)
                                     and 1 <= episodes <= L.MAX_EPISODES):
        raise ScenarioError(path, "--episodes", f"expected an integer in 1..{L.MAX_EPISODES}, got {L.quote(episodes)}")


def scenario_instances(
    sf: ScenarioFile, *, seed: Optional[int] = None, episodes: Optional[int] = None, path: str = "<scenario>"
) -> list[Scenario]:
    """All instances of a validated file (``seed``/``episodes`` override the file's ``random:``).

    Explicit files with a fixed start give one instance; random files give ``episodes`` instances;
    sweep files give every setting's instances (``seed``/``episodes`` override the sweep's
    ``seed``/``seeds``). Raises ``InfeasibleScenarioError`` for an infeasible explicit file.
    """
    _check_overrides(path, seed, episodes)
    if sf.sweep is not None:
        from tidyplan.study.sweep import as_sweep_error, expand_sweep, setting_field

        out = []
        for k, sub in enumerate(expand_sweep(sf, path)):
            try:
                out += scenario_instances(sub, seed=seed, episodes=episodes, path=path)
            except ScenarioError as exc:
                raise as_sweep_error(exc, sub, setting_field(sf.sweep, k)) from None
        return out
    starts = [c for c, _ in fleet_starts(sf, path)]
    random = sf.random is not None or any(c is None for c in starts) or not isinstance(sf.receptacles, dict)
    if not random:
        sc = explicit_instance(sf, starts[0], path=path, fleet=resolve_fleet(sf, starts))
        check_instance_feasible(sc, path)
        return [sc]
    base = seed if seed is not None else (sf.random.seed if sf.random is not None else 0)
    n_ep = episodes if episodes is not None else (sf.random.episodes if sf.random is not None else 1)
    if base + n_ep - 1 > L.MAX_SEED:
        raise ScenarioError(path, "--seed", f"seed + episodes - 1 must be at most {L.MAX_SEED}; use a smaller seed")
    lay = file_layout(sf, path)
    base_taken = lay.blocked.copy()  # obstacles and fixed receptacles are never drawn on
    if isinstance(sf.receptacles, dict):
        for x, y in sf.receptacles.values():
            base_taken[y * lay.w + x] = True
    on_object = None
    if sf.objects is not None:  # explicit objects with a random start (redrawn if on an object)
        on_object = np.zeros_like(base_taken)
        for o in sf.objects:
            on_object[o.at[1] * lay.w + o.at[0]] = True
    obstacles = sf.obstacle_cells
    n_obj = len(sf.objects) if sf.objects is not None else sf.random.objects if sf.random is not None else 0
    draws = max_draws(lay.w, lay.h, n_obj)
    out = []
    for k in range(n_ep):
        rng = np.random.default_rng(base + k)
        for _attempt in range(draws):
            sc = _draw(sf, rng, k, base, base_taken, obstacles, on_object, starts)
            if sc is None:
                continue
            try:
                check_instance_feasible(sc, path)
            except InfeasibleScenarioError:
                if sf.random is None and isinstance(sf.receptacles, dict):
                    raise  # nothing random but the start: the file itself is at fault
                continue
            out.append(sc)
            break
        else:
            raise ScenarioError(
                path, "random", f"no feasible instance in {draws} draws for episode {k}; clear obstacles or use fewer objects"
            )
    return out


def check_instance_feasible(sc: Scenario, path: str) -> None:
    """SPEC 5 for one robot; for a fleet (SPEC 9) the same fixpoint with any robot doing any job."""
    if sc.fleet is None:
        check_feasible(World.from_scenario(sc), path)
        return
    from tidyplan.fleet.world import FleetWorld, check_fleet_feasible

    check_fleet_feasible(FleetWorld.from_scenario(sc), path)


def load_instances(path, *, seed: Optional[int] = None, episodes: Optional[int] = None,
                   allow_import: bool = False) -> list[Scenario]:
    """Load a scenario file (every YAML document in it, sweep files included) and return its
    concrete instances; ``module:Class`` planners in it import nothing unless ``allow_import``."""
    from tidyplan.model.scenario import load_scenarios

    return [sc for sf in load_scenarios(path, allow_import=allow_import)
            for sc in scenario_instances(sf, seed=seed, episodes=episodes, path=str(path))]
