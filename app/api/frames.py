"""Scene frames: the cell states the worker recorded for the 3D view."""

from __future__ import annotations

from fastapi import APIRouter, Query
from pydantic import BaseModel

from app.api.deps import AfterSeq, DbDep
from app.api.schemas import error_responses
from app.store import queries as q

router = APIRouter(prefix="/jobs", tags=["frames"])


class SceneFramePublic(BaseModel):
    seq: int
    step_index: int | None
    sim_time: float
    joints: list[float]
    parts: dict[str, dict[str, list[float]]]
    wall: float | None = None  # Unix time the worker recorded it: how live a view is


@router.get("/{job_id}/frames", response_model=list[SceneFramePublic],
            responses=error_responses(404, 422))
def job_frames(job_id: str, db: DbDep, after: AfterSeq = 0,
               limit: int = Query(1000, ge=1, le=5000)) -> list[SceneFramePublic]:
    """The job's scene frames with seq > `after` (arm joints, part poses), in order."""
    q.get_job(db, job_id)
    return [SceneFramePublic(seq=f.seq, step_index=f.step_index, sim_time=f.sim_time,
                             joints=(f.data or {}).get("joints", []),
                             parts=(f.data or {}).get("parts", {}),
                             wall=(f.data or {}).get("wall"))
            for f in q.scene_frames_after(db, job_id, after, limit)]
