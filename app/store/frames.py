"""Scene frames: the cell's poses over time, as the live 3D view and replays read them."""

from __future__ import annotations

from typing import Any

from sqlalchemy import func, insert
from sqlmodel import select

from app.store.engines import Database
from app.store.leases import owned_job
from app.store.retry import make_restart_safe
from app.store.tables import SceneFrame


def add_scene_frames(db: Database, job_id: str, owner: str, step_index: int | None,
                     frames: list[dict[str, Any]]) -> int:
    """Append a batch of the cell's scene frames ({"t", ...}) in one transaction; returns the
    last seq (0 if the job has none). The job's `sim_time` follows the newest frame's, so the
    API, the monitor and the 3D view read one simulated clock while a step runs."""
    with db.write() as s:
        job = owned_job(s, job_id, owner)
        last = s.exec(select(func.max(SceneFrame.seq)).where(SceneFrame.job_id == job_id)).one()
        seq = last or 0
        rows = []
        for frame in frames:
            seq += 1
            data = {k: v for k, v in frame.items() if k != "t"}
            wall = getattr(frame, "wall", None)  # app.sim.primitives.SceneFrame
            if wall is not None:
                data["wall"] = wall
            rows.append({"job_id": job_id, "step_index": step_index, "seq": seq,
                         "sim_time": float(frame["t"]), "data": data})
        if rows:  # one multi-row INSERT: the ORM's unit of work per frame cost ~4 ms a batch
            s.execute(insert(SceneFrame), rows)
            job.sim_time = max(job.sim_time, rows[-1]["sim_time"])
            s.add(job)
        return seq


def scene_frames_after(db: Database, job_id: str, after: int = 0,
                       limit: int = 1000) -> list[SceneFrame]:
    """The job's scene frames with seq > after, in order."""
    with db.read() as s:
        stmt = (select(SceneFrame).where(SceneFrame.job_id == job_id, SceneFrame.seq > after)
                .order_by(SceneFrame.seq).limit(limit))
        return list(s.exec(stmt))


def newest_scene_frame_seq(db: Database, job_id: str) -> int:
    """The seq of the job's newest scene frame (0 if none): one index lookup, cheap enough
    for the live 3D view to ask many times a second."""
    with db.read() as s:
        return s.exec(select(func.max(SceneFrame.seq))
                      .where(SceneFrame.job_id == job_id)).one() or 0


make_restart_safe(globals())  # a PostgreSQL restart costs a retry, not an error
