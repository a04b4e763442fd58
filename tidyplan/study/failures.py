"""Failed runs: what kind of failure an exception is, whether noise stranded an episode, and the
counts a summary reports.

A study never aborts because one run fails: the runner turns the exception into a record with
``valid: false``, ``failure`` (the message, one line) and ``failure_kind``:

- ``invalid plan``: the simulator (or a controller) rejected an action: a planner bug;
- ``step limit``: a closed-loop episode did not finish within its step limit (heavy noise, or a
  planner that loops);
- ``stranded by noise``: after noise acted, the true floor left some object that can never be done;
- ``stranded``: under ``observe:``, objects seen only after a place object was lifted cut every way
  to its receptacle (the true floor, not the planner, ends the episode);
- ``planner error``: the planner raised a deliberate ``TidyplanError``;
- ``planner crash``: the planner raised any other exception (a bug; the message names its type).

``KeyboardInterrupt`` and other ``BaseException``s that are not ``Exception`` are never caught.
"""

from __future__ import annotations

from collections import Counter
from typing import Optional, Sequence

import numpy as np

from tidyplan.errors import EpisodeFailedError, InvalidPlanError, StrandedError, TidyplanError
from tidyplan.study.records import Record

INVALID_PLAN, STEP_LIMIT, STRANDED, STRANDED_PO, PLANNER_ERROR, PLANNER_CRASH = (
    "invalid plan", "step limit", "stranded by noise", "stranded", "planner error", "planner crash")
FAILURE_KINDS = (INVALID_PLAN, STEP_LIMIT, STRANDED, STRANDED_PO, PLANNER_ERROR, PLANNER_CRASH)
#: a failure message is cut to this many characters (the record keeps one line)
MAX_MESSAGE = 500


def classify(exc: Exception) -> tuple[str, str]:
    """(kind, one-line message) of an exception a run raised."""
    if isinstance(exc, EpisodeFailedError):  # stranded, stranded by noise, step limit: the error says which
        kind = exc.kind
    elif isinstance(exc, InvalidPlanError):
        kind = INVALID_PLAN
    elif isinstance(exc, TidyplanError):
        kind = PLANNER_ERROR
    else:
        kind = PLANNER_CRASH
    text = str(exc) if isinstance(exc, TidyplanError) else f"{type(exc).__name__}: {exc}"
    text = " ".join(text.split())
    return kind, text if len(text) <= MAX_MESSAGE else text[: MAX_MESSAGE - 3] + "..."


def stranded_objects(world, cell: int, carried: int, status: np.ndarray, obj_cell: np.ndarray) -> Optional[str]:
    """What can never be done from this true state of an episode (the robot on ``cell`` carrying
    ``carried`` or -1; per object ``status`` 0 floor / 1 carried / 2 done, on ``obj_cell``), or
    None when every object can still be done (or the state cannot be judged)."""
    from tidyplan.model.observation import EpisodeView, residual_scenario
    from tidyplan.model.paths import reachable_mask
    from tidyplan.model.world import World, feasibility_report

    try:
        res, keep = residual_scenario(EpisodeView(world, int(cell), int(carried), np.asarray(status),
                                                  np.asarray(obj_cell)))
        rest = World.from_scenario(res)
        parts = []
        if carried >= 0:
            ent = rest.enterable()
            comp = reachable_mask(ent, rest.width, rest.height, rest.start)
            rec = int(world.rec_cell[world.obj_rec[carried]])
            if not comp[rest.reach_cells(rec, ent)].any():
                parts.append(f"the carried {world.object_label(carried)} cannot reach its receptacle")
        stuck, _ = feasibility_report(rest)
    except Exception:  # noqa: BLE001 - a state we cannot judge is not called stranded
        return None
    if stuck:
        parts.append("object(s) that can never be done: "
                     + ", ".join(f"{world.object_label(keep[i])} now at {list(world.xy(obj_cell[keep[i]]))}"
                                 for i in stuck))
    return "; ".join(parts) or None


def raise_if_stranded(exc: Exception, world, cell: int, carried: int, status, obj_cell, deviations: int) -> None:
    """Raise ``StrandedError`` (from ``exc``) when noise has acted in this episode (``deviations``)
    and the true state can no longer be finished; otherwise return, so the caller re-raises ``exc``."""
    if deviations <= 0:
        return
    why = stranded_objects(world, cell, carried, status, obj_cell)
    if why is None:
        return
    err = StrandedError(f"noise (dynamics:) stranded the episode: {why} (then: {classify(exc)[1]})")
    err.kind = STRANDED
    raise err from exc


def failure_counts(records: Sequence[Record]) -> Counter:
    """How many records failed, per ``failure_kind``."""
    return Counter(r.failure_kind or "failed" for r in records if r.failure is not None or
                   (not r.valid and r.refused is None))


def failure_note(records: Sequence[Record]) -> Optional[str]:
    """One line for under a table: how many runs failed and of what kind, and that the summaries
    leave them out (None when nothing failed)."""
    counts = failure_counts(records)
    n = sum(counts.values())
    if not n:
        return None
    kinds = ", ".join(f"{c} {k}" for k, c in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))
    return (f"{n} of {len(records)} run{'s' if len(records) != 1 else ''} failed ({kinds}); means, CIs and "
            f"comparisons are over the valid runs only.")


def failed_record(base: dict, exc: Exception, plan_s: float, *, episode: Optional[int] = None,
                  episodes: int = 1, stats: Optional[dict] = None) -> Record:
    """The record of a run that raised ``exc``: ``valid: false``, no times, ``failure`` and
    ``failure_kind``; ``episode`` (of ``episodes``) names the Monte Carlo episode that failed
    (its generator is ``default_rng(mc_seed + episode)``), also kept as ``stats["failed_episode"]``."""
    kind, text = classify(exc)
    st = dict(stats or {})
    if episode is not None and episodes > 1:
        text = f"Monte Carlo episode {episode} of {episodes}: {text}"
        st["failed_episode"] = episode
    return Record(**base, t_total=None, t_travel=None, t_handling=None, plan_s=float(plan_s), optimal=False,
                  valid=False, failure=text, failure_kind=kind, stats=st)
