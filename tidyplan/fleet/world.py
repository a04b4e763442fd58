"""The fleet's floor in array form (SPEC section 9): the single-robot ``World`` plus every robot.

A ``FleetWorld`` keeps one ``World`` (robot 0's start and ``robot:``'s values, the arrays of the
floor and its objects) and, per robot, its start cell, reach, capacity and seconds per cell.
``robot_world(r)`` is the single-robot view of robot ``r`` (its start, reach and speed), so the
single-robot tools (distance fields, reach cells, feasibility) serve each robot unchanged.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from tidyplan.errors import ScenarioError
from tidyplan.model.scenario import Scenario
from tidyplan.model.world import World, check_feasible


@dataclass(frozen=True, eq=False)
class FleetWorld:
    """Array form of a fleet scenario (k robots; a plain ``Scenario`` is a fleet of one).

    Attributes:
        world: the single-robot World of the floor (robot 0's start, ``robot:``'s values).
        starts, reach, capacity: int64[k]; s_per_cell: float64[k] (``2 * cell_m / v_peak``).
        collisions: ``avoid`` or ``ignore``; objective: ``makespan`` or ``sum``.
    """

    world: World
    starts: np.ndarray
    reach: np.ndarray
    capacity: np.ndarray
    s_per_cell: np.ndarray
    collisions: str = "avoid"
    objective: str = "makespan"

    @classmethod
    def from_scenario(cls, sc: Scenario) -> "FleetWorld":
        """The fleet of ``sc`` (its ``fleet:``, or its one robot with ``robot.capacity``)."""
        if not isinstance(sc, Scenario):
            raise ScenarioError("FleetWorld", "scenario", f"expected a tidyplan.Scenario, got {type(sc).__name__}")
        world = World.from_scenario(sc)
        robots = sc.robots
        fl = sc.fleet
        return cls(
            world=world,
            starts=np.array([world.cell(*rb.start) for rb in robots], dtype=np.int64),
            reach=np.array([rb.reach for rb in robots], dtype=np.int64),
            capacity=np.array([rb.capacity for rb in robots], dtype=np.int64),
            s_per_cell=np.array([2.0 * sc.cell_m / rb.v_peak for rb in robots], dtype=np.float64),
            collisions=fl.collisions if fl is not None else "avoid",
            objective=fl.objective if fl is not None else "makespan",
        )

    @property
    def scenario(self) -> Scenario:
        return self.world.scenario

    @property
    def n_robots(self) -> int:
        return len(self.starts)

    @property
    def n_objects(self) -> int:
        return self.world.n_objects

    def robot_world(self, r: int) -> World:
        """Robot ``r``'s single-robot view: the floor with its start, reach and speed."""
        return self._robot_worlds[r]

    @cached_property
    def _robot_worlds(self) -> tuple[World, ...]:
        return tuple(dataclasses.replace(self.world, start=int(self.starts[r]), reach=int(self.reach[r]),
                                         s_per_cell=float(self.s_per_cell[r])) for r in range(self.n_robots))


def check_fleet_feasible(fw: FleetWorld, path: str = "<scenario>") -> None:
    """SPEC 9's feasibility: section 5's fixpoint with any robot doing any job (robots are not
    obstacles to it: a planner that finds no collision-free plan says so). Raises
    ``InfeasibleScenarioError`` naming what no robot can ever do."""
    check_feasible(fw.world, path, [fw.robot_world(r) for r in range(fw.n_robots)])
