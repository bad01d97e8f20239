"""The end of a job: the cell scored against ground truth (for the result only) and stored."""

from __future__ import annotations

import math
from typing import Any

from app.errors import LeaseLost
from app.jobs.telemetry import CHECKS
from app.sim.cell import SimCell
from app.store import queries as q
from app.store.db import Database
from app.store.tables import Job

# What a run answers when the job is no longer this worker's (its lease went to another): not
# a status the job has, only what this worker knows of it.
LOST = "lost"

def not_applicable(cell: SimCell, scores: dict[str, Any]) -> dict[str, str]:
    """Metrics that average over no part (shown as n/a, not as a score of 0), and why."""
    scored = set(scores.get("r") or {})
    cells = [p.id for p in cell.product.parts if p.type == "cell"]
    if not cells:
        return {"cells": "the product has no cells"}
    if not scored & set(cells):
        return {"cells": "every cell was left out of the work cell"}
    return {}


MOVED_M = 0.03  # a part whose frames put it this far from where it was has been moved
MAX_FRAMES = 100_000  # every frame of a job (FB at real-time pace records about 600)


def moved_by(db: Database, job_id: str) -> dict[str, int]:
    """Per part, the step during which it first moved MOVED_M from where it first showed (from
    the stored scene frames, the truth the 3D view draws; a part a person put back shows from
    then): what ties the scores' part ids (cell_1) to the steps that took them."""
    first: dict[str, list[float]] = {}
    out: dict[str, int] = {}
    for frame in q.scene_frames_after(db, job_id, 0, MAX_FRAMES):
        for pid, pose in ((frame.data or {}).get("parts") or {}).items():
            start = first.setdefault(pid, pose["pos"])
            if pid not in out and frame.step_index is not None \
                    and math.dist(start, pose["pos"]) > MOVED_M:
                out[pid] = frame.step_index
    return out


def finish_scored(db: Database, job: Job, owner: str, status: str, cell: SimCell | None,
                  reason: str | None = None, error: str | None = None,
                  left_in_place: list[dict[str, Any]] | None = None) -> str:
    """Score the cell (ground truth, for the result only) and close the job; `left_in_place`
    is what the camera's final look still saw (app/pipeline/reconcile.py)."""
    result = None
    if cell is not None:
        scores = cell.score()
        metrics = {k: round(scores.pop(k), 4) for k in ("cells", "cells_and_case", "all")}
        result = {"metrics": metrics, **scores, "not_applicable": not_applicable(cell, scores),
                  "left_out": sorted(cell.withheld), "left_in_place": left_in_place or [],
                  "moved_by": moved_by(db, job.id),
                  "model_calls": q.call_totals(db, job.id, leave_out=CHECKS)}
    try:
        q.finish_job(db, job.id, owner, status=status, result=result, reason=reason, error=error)
    except LeaseLost:
        return LOST
    return status
