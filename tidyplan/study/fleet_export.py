"""Fleet plan files (``tidyplan run FLEETFILE --out DIR``): the plan and its judged, timed steps.

``name.json`` holds the scenario, episode, planner and budget, the judged ``makespan``, ``t_sum``
and ``objective``, the plan itself in ``FleetPlan``'s JSON form (``plan``; ``read_fleet_plan``
gives it back exactly) and every robot's steps; ``name.csv`` the same steps one per row. A step
is one action of one robot with its cell after it in metres (the scenario's frame), the object
and receptacle it concerns and its judged start and end seconds, all read from the judge's
schedule (``tidyplan.fleet.replay``).
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Optional, Union

from tidyplan.errors import TidyplanError
from tidyplan.fleet.plan import FleetPlan, action_label
from tidyplan.fleet.replay import replay_fleet
from tidyplan.fleet.world import FleetWorld
from tidyplan.study.export import _write_text, frame_of

#: the columns of a fleet plan's steps (JSON keys and CSV header), in order
FLEET_STEP_FIELDS = ("robot", "step", "action", "kind", "x", "y", "object", "receptacle", "t_start", "t_end")


def fleet_plan_steps(fw: FleetWorld, plan) -> tuple[list[dict], dict]:
    """(every robot's judged steps, robot by robot, as rows of ``FLEET_STEP_FIELDS``; the judged
    figures ``makespan``, ``t_sum``, ``objective``)."""
    rp = replay_fleet(fw, plan)
    sc = fw.scenario
    fr = frame_of(fw.world)
    names = [o.name for o in sc.objects]
    recs = [name for name, _ in sc.receptacles]
    rows = []
    for r, steps in enumerate(rp.result.schedule):
        track = rp.robots[r]
        for k, st in enumerate(steps):
            x, y = fr.metres_of(fw.world.xy(int(st.target)))
            i = int(track.obj[k])
            rows.append({"robot": r, "step": k, "action": action_label(st.action), "kind": st.kind,
                         "x": round(x, 6), "y": round(y, 6), "object": names[i] if i >= 0 else "",
                         "receptacle": recs[int(fw.world.obj_rec[i])] if i >= 0 and st.kind == "place" else "",
                         "t_start": st.t0, "t_end": st.t1})
    res = rp.result
    return rows, {"makespan": res.makespan, "t_sum": res.t_sum, "objective": res.objective}


def write_fleet_plan(out_dir: Union[str, Path], stem: str, fw: FleetWorld, plan,
                     meta: Optional[dict] = None) -> list[Path]:
    """Write ``stem.json`` and ``stem.csv`` under ``out_dir`` (each whole or not at all)."""
    plan = plan if isinstance(plan, FleetPlan) else FleetPlan.from_json(plan)
    rows, figures = fleet_plan_steps(fw, plan)
    fr = frame_of(fw.world)
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    starts = [dict(zip(("x", "y"), fr.metres_of(fw.world.xy(int(c))))) for c in fw.starts]
    doc = {"frame": "map", "cell_m": fr.cell_m, "origin": list(fr.origin), **(meta or {}), **figures,
           "starts": starts, "plan": plan.to_json(), "steps": rows}
    js = d / f"{stem}.json"
    _write_text(js, json.dumps(doc, indent=1) + "\n")
    buf = io.StringIO()
    wr = csv.DictWriter(buf, fieldnames=FLEET_STEP_FIELDS, lineterminator="\n")
    wr.writeheader()
    wr.writerows(rows)
    cs = d / f"{stem}.csv"
    _write_text(cs, buf.getvalue())
    return [js, cs]


def read_fleet_plan(path: Union[str, Path]) -> FleetPlan:
    """The ``FleetPlan`` of a fleet plan file (``write_fleet_plan``'s JSON, or a bare
    ``{"robots": [...]}``); a file that is neither is refused naming it."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise TidyplanError(f"{p}: cannot read a fleet plan from it ({exc}); give a plan file that tidyplan run "
                            f"--out wrote") from None
    data = doc.get("plan", doc) if isinstance(doc, dict) else doc
    return FleetPlan.from_json(data)
