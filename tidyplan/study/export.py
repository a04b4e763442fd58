"""A plan handed back to the robot: timed steps in the map frame, as JSON, CSV or nav2 waypoints.

Everything is read from the simulator's replay (``simulate(...).trajectory``), never from the
planner: each step is one primitive action with the robot's pose after it (x, y in metres in the
map frame, heading in radians), the action, the object and receptacle it concerns, and its
simulated start and end seconds. ``nav2_waypoints`` groups the moves into drives (the moves
between two manipulations) and writes each drive as a list of ``geometry_msgs/PoseStamped``
dictionaries (frame ``map``), the layout a nav2 waypoint follower takes. No ROS is needed.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any, Optional, Sequence, Union

import numpy as np

from tidyplan.model.actions import N_MOVES, PICK0, PLACE, action_name
from tidyplan.model.points import MetreFrame
from tidyplan.model.world import World

#: The columns of a plan's steps (JSON keys and CSV header), in order.
STEP_FIELDS = ("step", "action", "kind", "x", "y", "yaw", "object", "receptacle", "t_start", "t_end")
FORMATS = ("json", "csv", "nav2")


def frame_of(world: World) -> MetreFrame:
    """The metre frame of a world: its map's, else origin 0 with the scenario's ``cell_m``."""
    sc = world.scenario
    fr = getattr(sc, "map_frame", None)
    return fr if fr is not None else MetreFrame((0.0, 0.0), sc.cell_m)


def map_record(sc) -> Optional[dict]:
    """What a record carries about a robot's map (None without one): the frame, its origin and
    ``cell_m``, the map file, and the robot's start in metres. Records keep cells everywhere else."""
    fr = getattr(sc, "map_frame", None)
    if fr is None:
        return None
    x, y = fr.metres_of(sc.start)
    return {"frame": "map", "source": fr.source, "origin": list(fr.origin), "cell_m": fr.cell_m,
            "start_m": [round(x, 6), round(y, 6)]}


def plan_steps(world: World, actions: Sequence[int]) -> list[dict]:
    """The replayed plan as timed steps in the map frame (see the module docstring)."""
    from tidyplan.model.simulate import simulate

    res = simulate(world, list(actions))
    tr = res.trajectory
    sc = world.scenario
    fr = frame_of(world)
    w = world.width
    names = [o.name for o in sc.objects]
    recs = [name for name, _ in sc.receptacles]
    t = 0.0
    yaw = 0.0
    steps = []
    for k, a in enumerate(int(x) for x in actions[:len(tr.seconds)]):
        c0, c1 = int(tr.cell[k]), int(tr.cell[k + 1])
        obj, rec, target = "", "", None
        if a < N_MOVES:
            kind = "move"
            target = c1
        elif a == PLACE:
            i = int(tr.carried[k])
            kind, obj, rec = "place", names[i], recs[int(world.obj_rec[i])]
            target = int(world.rec_cell[world.obj_rec[i]])
        else:
            i = a - PICK0
            kind = "toss" if bool(world.obj_toss[i]) else "pick"
            obj, rec = names[i], recs[int(world.obj_rec[i])]
            target = int(world.obj_cell[i])
        x0, y0 = fr.metres_of((c0 % w, c0 // w))
        if target is not None and target != c0:
            tx, ty = fr.metres_of((target % w, target // w))
            yaw = math.atan2(ty - y0, tx - x0)
        x, y = fr.metres_of((c1 % w, c1 // w))
        dt = float(tr.seconds[k])
        steps.append({"step": k, "action": action_name(a), "kind": kind, "x": round(x, 6), "y": round(y, 6),
                      "yaw": round(yaw, 6), "object": obj, "receptacle": rec, "t_start": t, "t_end": t + dt})
        t += dt
    return steps


def start_pose(world: World) -> dict:
    """The robot's start in metres (heading 0)."""
    sc = world.scenario
    x, y = frame_of(world).metres_of(sc.start)
    return {"x": x, "y": y, "yaw": 0.0}


def write_steps_json(path: Union[str, Path], world: World, steps: list[dict], meta: Optional[dict] = None) -> Path:
    """The steps as one JSON object: ``frame``, ``cell_m``, ``origin``, ``start``, ``t_total``, ``steps``."""
    fr = frame_of(world)
    doc = {"frame": "map", "cell_m": fr.cell_m, "origin": list(fr.origin), "start": start_pose(world),
           "t_total": steps[-1]["t_end"] if steps else 0.0, **(meta or {}), "steps": steps}
    p = Path(path)
    _write_text(p, json.dumps(doc, indent=1) + "\n")
    return p


def write_steps_csv(path: Union[str, Path], steps: list[dict]) -> Path:
    """The steps as CSV, one row per step, the columns ``STEP_FIELDS``."""
    import io

    buf = io.StringIO()
    wr = csv.DictWriter(buf, fieldnames=STEP_FIELDS, lineterminator="\n")
    wr.writeheader()
    wr.writerows(steps)
    p = Path(path)
    _write_text(p, buf.getvalue())
    return p


def _quaternion(yaw: float) -> dict:
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2.0), "w": math.cos(yaw / 2.0)}


def pose_stamped(x: float, y: float, yaw: float, t: float) -> dict:
    """A ``geometry_msgs/PoseStamped`` as a dictionary (frame ``map``, stamp = simulated seconds)."""
    sec = int(math.floor(t))
    return {"header": {"frame_id": "map", "stamp": {"sec": sec, "nanosec": int(round((t - sec) * 1e9)) % 1_000_000_000}},
            "pose": {"position": {"x": float(x), "y": float(y), "z": 0.0}, "orientation": _quaternion(yaw)}}


def nav2_waypoints(steps: list[dict]) -> list[dict]:
    """One entry per drive (the moves before a manipulation, or before the end): the drive's
    waypoint poses (one per move) and the manipulation it ends in."""
    drives, poses = [], []
    for s in steps:
        if s["kind"] == "move":
            poses.append(pose_stamped(s["x"], s["y"], s["yaw"], s["t_end"]))
            continue
        drives.append({"drive": len(drives), "poses": poses, "then": {"action": s["kind"], "object": s["object"],
                                                                       "receptacle": s["receptacle"],
                                                                       "t_start": s["t_start"], "t_end": s["t_end"]}})
        poses = []
    if poses:
        drives.append({"drive": len(drives), "poses": poses, "then": None})
    return drives


def write_nav2_yaml(path: Union[str, Path], steps: list[dict]) -> Path:
    """The drives as YAML: a list of ``{drive, poses: [PoseStamped...], then}``."""
    import yaml

    p = Path(path)
    _write_text(p, yaml.safe_dump(nav2_waypoints(steps), sort_keys=False))
    return p


def _write_text(p: Path, text: str) -> None:
    """Write whole or not at all: a temporary file renamed into place."""
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(p)


def write_plan(out_dir: Union[str, Path], stem: str, world: World, actions: Sequence[int],
               formats: Sequence[str] = ("json", "csv"), meta: Optional[dict] = None) -> list[Path]:
    """Write one plan as ``stem.json`` / ``stem.csv`` / ``stem.nav2.yaml`` under ``out_dir``."""
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    steps = plan_steps(world, actions)
    files = []
    if "json" in formats:
        files.append(write_steps_json(d / f"{stem}.json", world, steps, meta))
    if "csv" in formats:
        files.append(write_steps_csv(d / f"{stem}.csv", steps))
    if "nav2" in formats:
        files.append(write_nav2_yaml(d / f"{stem}.nav2.yaml", steps))
    return files


def safe_stem(*parts: Any) -> str:
    """A file name stem from labels: letters, digits, ``.``, ``-``, ``_`` and ``=`` kept, others ``_``."""
    text = "-".join(str(p) for p in parts if str(p))
    return "".join(ch if ch.isalnum() or ch in "._-=" else "_" for ch in text)[:150] or "plan"


def actions_from_steps(world: World, steps: list[dict]) -> list[int]:
    """The action codes back from exported steps, from their metres alone: each move is the
    direction from the previous pose's cell to this one's, each pick the object named."""
    from tidyplan.model.paths import DX, DY

    move_of = {(int(dx), int(dy)): d for d, (dx, dy) in enumerate(zip(DX, DY))}
    fr = frame_of(world)
    names = {o.name: i for i, o in enumerate(world.scenario.objects)}
    cell = tuple(world.scenario.start)
    out = []
    for s in steps:
        c = fr.cell_of(s["x"], s["y"])
        if s["kind"] == "move":
            out.append(move_of[(int(np.sign(c[0] - cell[0])), int(np.sign(c[1] - cell[1])))])
        elif s["kind"] == "place":
            out.append(PLACE)
        else:
            out.append(PICK0 + names[s["object"]])
        cell = c
    return out
