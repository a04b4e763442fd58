"""Compile a Scenario into flat numpy arrays (the World) and check feasibility (SPEC section 5).

Cells are indexed ``y * W + x``. Every kernel (distance fields, the MDP, the simulator) reads the
same arrays, so there is one definition of what is enterable and what reaches what.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from tidyplan.errors import InfeasibleScenarioError, ScenarioError
from tidyplan.model.scenario import Cell, Scenario


@dataclass(frozen=True, eq=False)
class World:
    """Array form of one Scenario.

    Attributes (n objects, m receptacles, C = W*H cells):
        static_free: bool[C], cells that are neither obstacles nor receptacles.
        obj_cell: int64[n]; obj_toss: bool[n]; obj_rec: int64[n] (receptacle index).
        rec_cell: int64[m]; obj_at: int64[C], the object on a cell or -1.
        start: robot start cell; reach: Chebyshev reach; s_per_cell: seconds per cell of travel
        (``2 * cell_m / v_peak``).
    """

    scenario: Scenario
    width: int
    height: int
    static_free: np.ndarray
    obj_cell: np.ndarray
    obj_toss: np.ndarray
    obj_rec: np.ndarray
    rec_cell: np.ndarray
    obj_at: np.ndarray
    start: int
    reach: int
    s_per_cell: float
    t_toss: float
    t_pick: float

    def __post_init__(self) -> None:
        """A World made by hand is held to the arrays ``from_scenario`` would make."""
        def bad(fld: str, msg: str) -> ScenarioError:
            return ScenarioError("World", fld, msg)

        if not isinstance(self.scenario, Scenario):
            raise bad("scenario", f"expected a tidyplan.Scenario, got {type(self.scenario).__name__}; "
                                  f"use World.from_scenario")
        sc = self.scenario
        if (self.width, self.height) != (sc.width, sc.height):
            raise bad("width/height", f"expected the scenario's {sc.width}x{sc.height}, got {self.width}x{self.height}")
        C, n, m = sc.width * sc.height, len(sc.objects), len(sc.receptacles)
        for fld, arr, shape, kind in (("static_free", self.static_free, (C,), "b"), ("obj_at", self.obj_at, (C,), "i"),
                                      ("obj_cell", self.obj_cell, (n,), "i"), ("obj_toss", self.obj_toss, (n,), "b"),
                                      ("obj_rec", self.obj_rec, (n,), "i"), ("rec_cell", self.rec_cell, (m,), "i")):
            if not isinstance(arr, np.ndarray) or arr.shape != shape or arr.dtype.kind != kind:
                got = f"{arr.dtype}{list(arr.shape)}" if isinstance(arr, np.ndarray) else type(arr).__name__
                raise bad(fld, f"expected an array of shape {list(shape)} and kind {kind!r}, got {got}")
        for fld, arr, hi in (("obj_cell", self.obj_cell, C), ("rec_cell", self.rec_cell, C), ("obj_rec", self.obj_rec, m)):
            if len(arr) and (arr.min() < 0 or arr.max() >= hi):
                raise bad(fld, f"expected values in 0..{hi - 1}")
        if not (isinstance(self.start, (int, np.integer)) and 0 <= self.start < C):
            raise bad("start", f"expected a cell index in 0..{C - 1}, got {self.start!r}")
        if not (np.isfinite(self.s_per_cell) and self.s_per_cell > 0):
            raise bad("s_per_cell", f"expected a positive finite number, got {self.s_per_cell!r}")

    @classmethod
    def from_scenario(cls, sc: Scenario) -> "World":
        if not isinstance(sc, Scenario):
            raise ScenarioError("World", "scenario", f"expected a tidyplan.Scenario, got {type(sc).__name__}")
        w, h = sc.width, sc.height
        free = np.ones(w * h, dtype=np.bool_)
        if len(sc.obstacles):
            obs = np.asarray(sc.obstacles, dtype=np.int64).reshape(-1, 2)
            free[obs[:, 1] * w + obs[:, 0]] = False
        rec_cell = np.array([y * w + x for _, (x, y) in sc.receptacles], dtype=np.int64)
        free[rec_cell] = False
        obj_cell = np.array([o.cell[1] * w + o.cell[0] for o in sc.objects], dtype=np.int64)
        obj_at = np.full(w * h, -1, dtype=np.int64)
        obj_at[obj_cell] = np.arange(len(obj_cell))
        return cls(
            scenario=sc,
            width=w,
            height=h,
            static_free=free,
            obj_cell=obj_cell,
            obj_toss=np.array([o.primitive == "toss" for o in sc.objects], dtype=np.bool_),
            obj_rec=np.array([sc.receptacle_index(o.receptacle) for o in sc.objects], dtype=np.int64),
            rec_cell=rec_cell,
            obj_at=obj_at,
            start=sc.start[1] * w + sc.start[0],
            reach=sc.reach,
            s_per_cell=2.0 * sc.cell_m / sc.v_peak,
            t_toss=sc.t_toss,
            t_pick=sc.t_pick,
        )

    # -- small helpers -------------------------------------------------------------------------
    @property
    def n_objects(self) -> int:
        return len(self.obj_cell)

    @property
    def n_cells(self) -> int:
        return self.width * self.height

    @property
    def t_handling(self) -> float:
        """Handling time owed by every complete plan (SPEC section 4)."""
        n_toss = int(self.obj_toss.sum())
        return n_toss * self.t_toss + 2 * (self.n_objects - n_toss) * self.t_pick

    def xy(self, cell: int) -> Cell:
        return (int(cell) % self.width, int(cell) // self.width)

    def cell(self, x: int, y: int) -> int:
        return y * self.width + x

    def enterable(self, on_floor: Optional[np.ndarray] = None) -> np.ndarray:
        """bool[C]: cells the robot may enter while the objects flagged in ``on_floor`` lie there."""
        free = self.static_free.copy()
        if on_floor is None:
            free[self.obj_cell] = False
        else:
            free[self.obj_cell[np.asarray(on_floor, dtype=np.bool_)]] = False
        return free

    def reach_cells(self, target_cell: int, enterable: np.ndarray) -> np.ndarray:
        """Enterable cells from which an item on ``target_cell`` is reached (Chebyshev <= reach)."""
        tx, ty = self.xy(target_cell)
        r = self.reach
        x0, x1 = max(0, tx - r), min(self.width - 1, tx + r)
        y0, y1 = max(0, ty - r), min(self.height - 1, ty + r)
        xs, ys = np.meshgrid(np.arange(x0, x1 + 1), np.arange(y0, y1 + 1), indexing="xy")
        cells = (ys * self.width + xs).ravel()
        return np.sort(cells[enterable[cells]])

    def object_label(self, i: int) -> str:
        o = self.scenario.objects[i]
        return f"object {i} ({o.name}, {o.primitive} at {list(o.cell)})"


# ----------------------------------------------------------------------------- feasibility
def _component(world: World, enterable: np.ndarray, start: int) -> np.ndarray:
    """Cells connected to ``start`` by legal moves (flood fill; corner cutting is irrelevant here)."""
    from tidyplan.model.paths import reachable_mask

    return reachable_mask(enterable, world.width, world.height, start)


def feasibility_report(world: World, robots: Optional[list] = None) -> tuple[list[int], list[int]]:
    """Run the SPEC section 5 fixpoint; return (objects never done, receptacles never reached).

    Doing an object only ever frees cells, so the set of objects that can be done is the same in
    whatever order they are done: each round floods the floor once and does every object it can
    (a second flood only for a place object whose receptacle needs that object lifted first).
    ``robots``: one World per robot of a fleet (its start and reach; SPEC 9: any robot may do any
    job); default the world's one robot."""
    on_floor = np.ones(world.n_objects, dtype=np.bool_)
    while on_floor.any():
        done = np.zeros(world.n_objects, dtype=np.bool_)
        for rw in robots if robots is not None else [world]:
            ent = rw.enterable(on_floor)
            comp = _component(rw, ent, rw.start)
            for i in np.flatnonzero(on_floor):
                if done[i] or not comp[rw.reach_cells(int(rw.obj_cell[i]), ent)].any():
                    continue
                rec = int(rw.rec_cell[rw.obj_rec[i]])
                if rw.obj_toss[i] or comp[rw.reach_cells(rec, ent)].any():
                    done[i] = True
                    continue
                lifted = on_floor.copy()
                lifted[i] = False
                ent2 = rw.enterable(lifted)
                if _component(rw, ent2, rw.start)[rw.reach_cells(rec, ent2)].any():
                    done[i] = True
        if not done.any():
            break
        on_floor[done] = False
    stuck = [int(i) for i in np.flatnonzero(on_floor)]
    # A receptacle is to blame when a stuck place object could be reached but its receptacle not.
    bad_recs: set[int] = set()
    if stuck:
        ent = world.enterable(on_floor)
        comp = _component(world, ent, world.start)
        for i in stuck:
            if world.obj_toss[i]:
                continue
            if comp[world.reach_cells(int(world.obj_cell[i]), ent)].any():
                bad_recs.add(int(world.obj_rec[i]))
    return stuck, sorted(bad_recs)


def check_feasible(world: World, path: str = "<scenario>", robots: Optional[list] = None) -> None:
    """Raise ``InfeasibleScenarioError`` naming what can never be reached (``robots``: as for
    ``feasibility_report``)."""
    stuck, recs = feasibility_report(world, robots)
    if not stuck:
        return
    sc = world.scenario
    parts = []
    if recs:
        parts.append(
            "receptacle(s) never reachable: "
            + ", ".join(f"{sc.receptacles[r][0]} at {list(sc.receptacles[r][1])}" for r in recs)
        )
    parts.append("object(s) that can never be done: " + ", ".join(world.object_label(i) for i in stuck))
    fld = f"episode {sc.episode}" if sc.seed is not None else "objects"
    raise InfeasibleScenarioError(
        path, fld, "infeasible scenario; " + "; ".join(parts) + ". Move them, or clear a path to them."
    )
