"""Jobs as the API sees them: submission (with admission to a bounded queue), and reading
jobs, their steps and counts. What workers do with a job is in `leases.py` and `steps.py`."""

from __future__ import annotations

import math
import uuid
from dataclasses import dataclass
from typing import Any, NamedTuple

from sqlalchemy import func, or_, tuple_
from sqlmodel import Session, select

from app.errors import NotFound, QueueFull
from app.store.blobs import put_blob
from app.store.engines import Database
from app.store.event_log import add_event
from app.store.retry import make_restart_safe
from app.store.shared import clock, get_row
from app.store.tables import Blob, Event, Job, ModelCall, Step


class Admission(NamedTuple):
    """How many jobs may wait: in the whole queue, and per API key (queued or running)."""

    max_queued: int
    max_per_key: int


def create_job(db: Database, *, cad_bytes: bytes, media_type: str, task: str, robot: str,
               scene: str, placement: dict, models: dict, origin: dict | None = None,
               scene_options: dict | None = None, pipeline: dict | None = None,
               submitted_by: str | None = None, admission: Admission | None = None,
               warnings: list[str] | None = None) -> Job:
    """Store the drawing and a queued job in one transaction; `origin` (e.g. the job it
    re-runs) goes into the job.queued event, `warnings` (what it was accepted despite) into
    the job and that event. With `admission`, a full queue raises QueueFull (counted in the
    same write transaction, so concurrent submissions cannot overshoot)."""
    with db.write() as s:
        now = clock(s)
        if admission is not None:
            admit(s, admission, submitted_by)
        sha = put_blob(s, cad_bytes, media_type)
        job = Job(id=uuid.uuid4().hex, task=task, robot=robot, scene=scene, placement=placement,
                  scene_options=scene_options, models=models, pipeline=pipeline,
                  cad_sha256=sha, created_at=now, updated_at=now, submitted_by=submitted_by,
                  warnings=warnings or None)
        s.add(job)
        s.flush()
        add_event(s, job.id, "job.queued", {"status": "queued", **(origin or {}),
                                            **({"warnings": warnings} if warnings else {})})
    return job


def admit(s: Session, admission: Admission, submitted_by: str | None) -> None:
    """Raise QueueFull when the queue or this key's share of it is full."""
    queued = s.exec(select(func.count()).select_from(Job)
                    .where(Job.status == "queued")).one()
    if queued >= admission.max_queued:
        raise QueueFull(f"{queued} jobs are queued, the limit is {admission.max_queued}; "
                        "try again later", retry_after_s=_retry_after(s))
    if submitted_by is None:
        return
    mine = s.exec(select(func.count()).select_from(Job).where(
        Job.submitted_by == submitted_by,
        Job.status.in_(("queued", "running")))).one()  # type: ignore[attr-defined]
    if mine >= admission.max_per_key:
        raise QueueFull(f"key {submitted_by!r} has {mine} jobs queued or running, the limit "
                        f"is {admission.max_per_key}; try again when one ends",
                        retry_after_s=_retry_after(s))


def _retry_after(s: Session) -> int:
    """Seconds until a slot is likely free: the median run time of the last 20 jobs, 1-300."""
    rows = s.exec(select(Job.started_at, Job.finished_at)
                  .where(Job.finished_at.is_not(None), Job.started_at.is_not(None))  # type: ignore
                  .order_by(Job.finished_at.desc()).limit(20)).all()  # type: ignore[union-attr]
    spans = sorted(end - start for start, end in rows)
    median = spans[len(spans) // 2] if spans else 10.0
    return int(min(300, max(1, math.ceil(median))))


def get_job(db: Database, job_id: str) -> Job:
    """The job, or NotFound."""
    return get_row(db, Job, job_id, "job")


@dataclass
class JobFilter:
    """Which jobs a list holds: each field given narrows it (`since`: created at or after)."""

    status: str | None = None
    robot: str | None = None
    scene: str | None = None
    submitted_by: str | None = None
    since: float | None = None
    q: str | None = None  # words of the task, or the start of the job's id

    def where(self) -> list[Any]:
        """The SQL conditions."""
        out: list[Any] = [getattr(Job, name) == value for name, value in (
            ("status", self.status), ("robot", self.robot), ("scene", self.scene),
            ("submitted_by", self.submitted_by)) if value is not None]
        if self.since is not None:
            out.append(Job.created_at >= self.since)
        for word in (self.q or "").split():
            out.append(or_(Job.task.ilike(f"%{_like(word)}%", escape="\\"),  # type: ignore
                           Job.id.startswith(word.lower(), autoescape=True)))  # type: ignore
        return out


def _like(word: str) -> str:
    """A word as a LIKE pattern's literal part (its % and _ escaped)."""
    return word.replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_")


def list_jobs(db: Database, *, limit: int = 50, status: str | None = None,
              only: JobFilter | None = None, before: tuple[float, str] | None = None
              ) -> list[Job]:
    """The newest jobs first (ties by id); `before` (created_at, id): the page after that job."""
    only = only or JobFilter(status=status)
    with db.read() as s:
        stmt = select(Job).where(*only.where())
        if before is not None:
            stmt = stmt.where(tuple_(Job.created_at, Job.id) < tuple_(*before))
        return list(s.exec(stmt.order_by(Job.created_at.desc(), Job.id.desc())  # type: ignore[attr-defined]
                           .limit(limit)))


def count_jobs(db: Database, only: JobFilter) -> int:
    """How many jobs the filter holds (one indexed count)."""
    with db.read() as s:
        return int(s.exec(select(func.count()).select_from(Job).where(*only.where())).one())


def steps_of(s: Session, job_id: str) -> list[Step]:
    """The job's steps in plan order, inside the caller's transaction."""
    return list(s.exec(select(Step).where(Step.job_id == job_id).order_by(Step.index)))


def job_steps(db: Database, job_id: str) -> list[Step]:
    """The job's steps in plan order."""
    with db.read() as s:
        return steps_of(s, job_id)


def job_with_steps(db: Database, job_id: str) -> tuple[Job, list[Step]]:
    """The job and its steps from one snapshot."""
    with db.read() as s:
        job = s.get(Job, job_id)
        if job is None:
            raise NotFound(f"no job {job_id}")
        steps = steps_of(s, job_id)
    return job, steps


def step_status_counts(db: Database, job_ids: list[str]) -> dict[str, dict[str, int]]:
    """Per job, how many of its steps are in each status (one query for a job list)."""
    if not job_ids:
        return {}
    with db.read() as s:
        rows = s.exec(select(Step.job_id, Step.status, func.count())
                      .where(Step.job_id.in_(job_ids))  # type: ignore[attr-defined]
                      .group_by(Step.job_id, Step.status)).all()
    out: dict[str, dict[str, int]] = {}
    for job_id, status, n in rows:
        out.setdefault(job_id, {})[status] = n
    return out


def count_jobs_by_status(db: Database) -> dict[str, int]:
    """How many jobs are in each state."""
    with db.read() as s:
        rows = s.exec(select(Job.status, func.count()).group_by(Job.status)).all()
    return {status: n for status, n in rows}


def count_rows(db: Database) -> dict[str, int]:
    """Row counts per table (for tests and health)."""
    with db.read() as s:
        return {t.__name__.lower(): s.exec(select(func.count()).select_from(t)).one()
                for t in (Job, Step, ModelCall, Event, Blob)}


make_restart_safe(globals())  # a PostgreSQL restart costs a retry, not an error
