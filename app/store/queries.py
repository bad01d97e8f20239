"""The store's queries for jobs, steps, events, the trace, blobs, scene frames, products and
workers. Callers pass a `Database`; nothing outside `app/store` issues SQL.

The helpers that work inside a caller's transaction (`clock`, `lock_job`, `locked_job`,
`owned_job`, `add_event`, `end_steps`) are public: `control.py` (pause, stop, resume, cancel)
and `questions.py` (a person's prompts) build on them.
"""

from __future__ import annotations

import hashlib
import math
import time
import uuid
from typing import Any, NamedTuple, TypeVar

from sqlalchemy import func, or_, update
from sqlalchemy import text as sql
from sqlalchemy.dialects.postgresql import insert as pg_insert
from sqlmodel import Session, select

from app.errors import Conflict, LeaseLost, NotFound, QueueFull
from app.store.db import Database, make_restart_safe
from app.store.events import EVENT_TYPES
from app.store.outcome import NOT_RUN, UNFINISHED, job_outcome
from app.store.tables import (
    Blob,
    Event,
    Job,
    ModelCall,
    Product,
    SceneFrame,
    Step,
    WorkerBeat,
)

T = TypeVar("T")
# The channel PostgreSQL notifies (payload: the job id) when a job's events change.
EVENTS_CHANNEL = "actflex_events"


def _postgres(s: Session) -> bool:
    bind = s.get_bind()
    return bind.dialect.name == "postgresql"


def clock(s: Session) -> float:
    """The store's clock inside a transaction: the database server's on PostgreSQL (lease,
    heartbeat and prompt-expiry times all come from it, so hosts with skewed clocks agree)."""
    if not _postgres(s):
        return time.time()
    return float(s.execute(sql("SELECT extract(epoch FROM clock_timestamp())")).scalar_one())


_DB_EPOCH = func.extract("epoch", func.clock_timestamp())  # the server's clock, in SQL


def lock_job(s: Session, job_id: str) -> Job | None:
    """The job row, locked for this write transaction on PostgreSQL (FOR UPDATE), so writers
    of one job (its worker, the API, a reclaiming worker) take turns; on SQLite the write
    transaction already holds the whole file."""
    return s.get(Job, job_id, with_for_update=_postgres(s) or None)


def locked_job(s: Session, job_id: str) -> Job:
    """The job row, locked as by `lock_job`; NotFound if there is no such job."""
    job = lock_job(s, job_id)
    if job is None:
        raise NotFound(f"no job {job_id}")
    return job


# ---- blobs -------------------------------------------------------------------------------


def put_blob(s: Session, data: bytes, media_type: str) -> str:
    """Store `data` under its SHA-256 (once) inside the caller's transaction; return the hash."""
    sha = hashlib.sha256(data).hexdigest()
    if s.get(Blob, sha) is not None:
        return sha
    if _postgres(s):  # two workers storing the same camera frame at once: one row wins
        s.execute(pg_insert(Blob).values(sha256=sha, media_type=media_type, size=len(data),
                                         data=data, created_at=time.time())
                  .on_conflict_do_nothing(index_elements=["sha256"]))
    else:
        s.add(Blob(sha256=sha, media_type=media_type, size=len(data), data=data,
                   created_at=time.time()))
    return sha


def save_blob(db: Database, data: bytes, media_type: str) -> str:
    """Store one blob in its own transaction."""
    with db.write() as s:
        return put_blob(s, data, media_type)


def get_row(db: Database, table: type[T], key: object, what: str) -> T:
    """One row by primary key, or NotFound naming it."""
    with db.read() as s:
        row = s.get(table, key)
    if row is None:
        raise NotFound(f"no {what} {key}")
    return row


def get_blob(db: Database, sha: str) -> Blob:
    """The blob with this hash, or NotFound."""
    return get_row(db, Blob, sha, "blob")


def count_rows(db: Database) -> dict[str, int]:
    """Row counts per table (for tests and health)."""
    with db.read() as s:
        return {t.__name__.lower(): s.exec(select(func.count()).select_from(t)).one()
                for t in (Job, Step, ModelCall, Event, Blob)}


# ---- events ------------------------------------------------------------------------------


_LOCK_LAST_NOTIFY = sql("SELECT (SELECT max(seq) FROM event WHERE job_id = :j), "
                        "pg_notify(:c, :j) FROM job WHERE id = :j FOR UPDATE")


def add_event(s: Session, job_id: str, type_: str, data: dict | None = None) -> int:
    """Append an event inside the caller's write transaction; returns its per-job seq."""
    if type_ not in EVENT_TYPES:  # clients subscribe by type: an unlisted one would be lost
        raise ValueError(f"unknown event type {type_!r}: add it to app/store/events.py")
    if _postgres(s):
        # seq = max + 1 is safe only while one writer of the job holds its row: lock it, read
        # the last seq and notify the event streams (delivered at commit) in one round trip.
        s.flush()  # events added earlier in this transaction count
        row = s.execute(_LOCK_LAST_NOTIFY, {"c": EVENTS_CHANNEL, "j": job_id}).first()
        last = row[0] if row else None
    else:
        last = s.exec(select(func.max(Event.seq)).where(Event.job_id == job_id)).one()
    seq = (last or 0) + 1
    s.add(Event(job_id=job_id, seq=seq, type=type_, data=data or {}, created_at=time.time()))
    return seq


def events_after(db: Database, job_id: str, after: int = 0, limit: int = 500) -> list[Event]:
    """The job's events with seq > after, in order."""
    with db.read() as s:
        stmt = (select(Event).where(Event.job_id == job_id, Event.seq > after)
                .order_by(Event.seq).limit(limit))
        return list(s.exec(stmt))


# ---- jobs: API side ----------------------------------------------------------------------


class Admission(NamedTuple):
    """How many jobs may wait: in the whole queue, and per API key (queued or running)."""

    max_queued: int
    max_per_key: int


def create_job(db: Database, *, cad_bytes: bytes, media_type: str, task: str, robot: str,
               scene: str, placement: dict, models: dict, origin: dict | None = None,
               scene_options: dict | None = None, pipeline: dict | None = None,
               submitted_by: str | None = None, admission: Admission | None = None) -> Job:
    """Store the drawing and a queued job in one transaction; `origin` (e.g. the job it
    re-runs) goes into the job.queued event. With `admission`, a full queue raises QueueFull
    (counted in the same write transaction, so concurrent submissions cannot overshoot)."""
    with db.write() as s:
        now = clock(s)
        if admission is not None:
            admit(s, admission, submitted_by)
        sha = put_blob(s, cad_bytes, media_type)
        job = Job(id=uuid.uuid4().hex, task=task, robot=robot, scene=scene, placement=placement,
                  scene_options=scene_options, models=models, pipeline=pipeline,
                  cad_sha256=sha, created_at=now, updated_at=now, submitted_by=submitted_by)
        s.add(job)
        s.flush()
        add_event(s, job.id, "job.queued", {"status": "queued", **(origin or {})})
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


def list_jobs(db: Database, *, limit: int = 50, status: str | None = None) -> list[Job]:
    """The newest jobs first."""
    with db.read() as s:
        stmt = select(Job).order_by(Job.created_at.desc()).limit(limit)  # type: ignore[attr-defined]
        if status:
            stmt = stmt.where(Job.status == status)
        return list(s.exec(stmt))


def job_steps(db: Database, job_id: str) -> list[Step]:
    """The job's steps in plan order."""
    with db.read() as s:
        return list(s.exec(select(Step).where(Step.job_id == job_id).order_by(Step.index)))


def job_with_steps(db: Database, job_id: str) -> tuple[Job, list[Step]]:
    """The job and its steps from one snapshot."""
    with db.read() as s:
        job = s.get(Job, job_id)
        if job is None:
            raise NotFound(f"no job {job_id}")
        steps = list(s.exec(select(Step).where(Step.job_id == job_id).order_by(Step.index)))
    return job, steps


# ---- jobs: worker side -------------------------------------------------------------------


def claim_job(db: Database, owner: str, lease_seconds: float, max_attempts: int) -> Job | None:
    """Take the oldest queued job, or a running one whose lease expired; None if there is none.

    A reclaimed job that has already used `max_attempts` claims is failed with `worker_lost`
    instead, so a job that kills its worker cannot loop forever. Leases are compared with the
    store's clock (the database server's on PostgreSQL). On PostgreSQL the candidate row is
    locked with FOR UPDATE SKIP LOCKED: workers claiming at once each get another job and
    none waits for another's transaction.
    """
    def claimable(now: float):  # type: ignore[no-untyped-def]
        return or_(Job.status == "queued",
                   (Job.status == "running") & (Job.lease_expires_at < now))

    # Idle workers poll often; a snapshot read first keeps them off the write lock.
    with db.read() as s:
        now_expr = _DB_EPOCH if _postgres(s) else time.time()
        if s.exec(select(Job.id).where(claimable(now_expr)).limit(1)).first() is None:
            return None
    with db.write() as s:
        postgres = _postgres(s)
        while True:
            now = clock(s)
            stmt = select(Job).where(claimable(now)).order_by(Job.created_at).limit(1)
            if postgres:
                stmt = stmt.with_for_update(skip_locked=True)
            job = s.exec(stmt).first()
            if job is None:
                return None
            reclaimed = job.status == "running"
            if reclaimed and (job.attempts >= max_attempts or job.cancel_requested):
                lost = not job.cancel_requested
                job.status = "failed" if lost else "cancelled"
                job.reason = "worker_lost" if lost else "cancelled"
                job.error = (f"worker {job.lease_owner} stopped renewing its lease "
                             f"after {job.attempts} attempt(s)") if lost else None
                job.finished_at = job.updated_at = now
                job.lease_owner = job.lease_expires_at = None
                s.add(job)
                not_run = end_steps(s, job.id, job.reason)
                add_event(s, job.id, f"job.{job.status}", {"status": job.status,
                                                           "reason": job.reason,
                                                           "not_run": not_run})
                continue
            if reclaimed:
                add_event(s, job.id, "job.reclaimed", {"previous_owner": job.lease_owner,
                                                       "attempt": job.attempts + 1})
            job.status = "running"
            job.lease_owner, job.lease_expires_at = owner, now + lease_seconds
            job.attempts += 1
            job.started_at = job.started_at or now
            job.updated_at = now
            s.add(job)
            add_event(s, job.id, "job.running", {"status": "running", "worker": owner,
                                                 "attempt": job.attempts})
            return job


def owned_job(s: Session, job_id: str, owner: str) -> Job:
    """The job, if `owner` still holds its lease; else LeaseLost."""
    job = lock_job(s, job_id)
    if job is None or job.lease_owner != owner or job.status != "running":
        raise LeaseLost(job_id)
    return job


class Requests(NamedTuple):
    """What users asked of a running job since it started."""

    cancel: bool
    pause: bool
    stop: bool


def renew_lease(db: Database, job_id: str, owner: str, lease_seconds: float) -> Requests:
    """Extend the lease and report cancel/pause requests. LeaseLost if not ours."""
    with db.write() as s:
        job = owned_job(s, job_id, owner)
        job.lease_expires_at = clock(s) + lease_seconds
        s.add(job)
        return Requests(job.cancel_requested, job.pause_requested, job.stop_requested)


def job_requests(db: Database, job_id: str) -> Requests:
    """The job's pending requests, read without taking the write lock (polled often)."""
    with db.read() as s:
        job = s.get(Job, job_id)
        if job is None:
            raise NotFound(f"no job {job_id}")
        return Requests(job.cancel_requested, job.pause_requested, job.stop_requested)


def record_plan(db: Database, job_id: str, owner: str, plan: dict, steps: list[str]) -> None:
    """Store the decoded plan and create one pending step row per step."""
    with db.write() as s:
        job = owned_job(s, job_id, owner)
        job.plan, job.steps_planned, job.updated_at = plan, len(steps), time.time()
        s.add(job)
        for i, text in enumerate(steps):
            s.add(Step(job_id=job_id, index=i, text=text))
        add_event(s, job_id, "plan.decoded", {"steps": steps, "components": plan["components"]})


def reorder_steps(db: Database, job_id: str, owner: str, steps: list[str], start: int,
                  why: str = "rehearsal") -> None:
    """The plan's steps in a new order from `start` on (a rehearsal moved one ahead, or
    memory's order): the plan and those step rows take the new texts, with a
    `plan.reordered` event saying why."""
    with db.write() as s:
        job = owned_job(s, job_id, owner)
        job.plan = {**(job.plan or {}), "disassembly_steps": list(steps)}
        job.updated_at = time.time()
        s.add(job)
        rows = s.exec(select(Step).where(Step.job_id == job_id, Step.index >= start)).all()
        for row in rows:
            row.text = steps[row.index]
            s.add(row)
        add_event(s, job_id, "plan.reordered", {"from_step": start, "steps": list(steps),
                                                "why": why})


def amend_steps(db: Database, job_id: str, owner: str, steps: list[str], start: int,
                record: dict[str, Any]) -> None:
    """Steps added from the camera (app/pipeline/reconcile.py): the plan and the step rows
    from `start` on take the amended texts, new rows are made for the added length, and a
    `plan.amended` event says what was seen and why; the plan keeps `added_from_camera`."""
    with db.write() as s:
        job = owned_job(s, job_id, owner)
        job.plan = {**(job.plan or {}), "disassembly_steps": list(steps),
                    "added_from_camera": record.get("added_from_camera", [])}
        job.steps_planned, job.updated_at = len(steps), time.time()
        s.add(job)
        rows = {r.index: r for r in s.exec(select(Step).where(Step.job_id == job_id,
                                                               Step.index >= start))}
        for index in range(start, len(steps)):
            row = rows.get(index) or Step(job_id=job_id, index=index, text=steps[index])
            row.text = steps[index]
            s.add(row)
        add_event(s, job_id, "plan.amended", {"from_step": start, "steps": list(steps),
                                              **record})


def update_plan(db: Database, job_id: str, owner: str, fields: dict[str, Any]) -> None:
    """Merge `fields` into the job's stored plan (a person's answer about a region)."""
    with db.write() as s:
        job = owned_job(s, job_id, owner)
        job.plan, job.updated_at = {**(job.plan or {}), **fields}, time.time()
        s.add(job)


def update_step(db: Database, job_id: str, owner: str, index: int, *,
                event: tuple[str, dict] | None = None, **fields: Any) -> None:
    """Set fields of one step (and append an event) in one transaction."""
    with db.write() as s:
        owned_job(s, job_id, owner)
        step = s.exec(select(Step).where(Step.job_id == job_id, Step.index == index)).one()
        for key, value in fields.items():
            setattr(step, key, value)
        s.add(step)
        if event:
            add_event(s, job_id, event[0], {"step": index, **event[1]})


def finish_step(db: Database, job_id: str, owner: str, index: int, *, status: str,
                cell_state: dict, sim_time: float, event_data: dict, **fields: Any) -> None:
    """Close a step, save the cell snapshot resumption needs, and count progress, atomically."""
    now = time.time()
    with db.write() as s:
        job = owned_job(s, job_id, owner)
        step = s.exec(select(Step).where(Step.job_id == job_id, Step.index == index)).one()
        step.status, step.finished_at = status, now
        for key, value in fields.items():
            setattr(step, key, value)
        s.add(step)
        job.cell_state, job.sim_time, job.updated_at = cell_state, sim_time, now
        job.steps_done = index + 1
        s.add(job)
        add_event(s, job_id, f"step.{status}", {"step": index, **event_data})


def add_job_event(db: Database, job_id: str, type_: str, data: dict | None = None) -> int:
    """Append one event in its own transaction."""
    with db.write() as s:
        return add_event(s, job_id, type_, data)


def finish_job(db: Database, job_id: str, owner: str, *, status: str, result: dict | None = None,
               reason: str | None = None, error: str | None = None) -> None:
    """Move the job to a terminal state and release its lease."""
    now = time.time()
    with db.write() as s:
        job = owned_job(s, job_id, owner)
        job.status, job.result, job.reason, job.error = status, result, reason, error
        job.finished_at = job.updated_at = now
        job.lease_owner = job.lease_expires_at = None
        s.add(job)
        not_run = end_steps(s, job_id, reason)
        outcome = job_outcome(status, _steps(s, job_id), (result or {}).get("left_in_place"))
        add_event(s, job_id, f"job.{status}", {"status": status, "reason": reason,
                                                "error": error, "result": result,
                                                "outcome": outcome, "not_run": not_run})


def _steps(s: Session, job_id: str) -> list[Step]:
    return list(s.exec(select(Step).where(Step.job_id == job_id).order_by(Step.index)))


def end_steps(s: Session, job_id: str, reason: str | None) -> list[int]:
    """Close the steps of a job that is ending: one still `running` (its worker died, or
    the job was cancelled under it) fails with the job's reason, the ones it never got to
    become `not_run`. Returns the not_run indices. No ended job keeps a step that looks alive."""
    not_run = []
    for step in _steps(s, job_id):
        if step.status == "running":
            step.status, step.reason = "failed", step.reason or reason
            step.finished_at = step.finished_at or time.time()
            s.add(step)
        elif step.status in UNFINISHED:
            step.status = NOT_RUN
            s.add(step)
            not_run.append(step.index)
    return not_run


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


# ---- trace -------------------------------------------------------------------------------


def add_model_call(db: Database, row: dict[str, Any], owner: str | None = None) -> int:
    """Store one trace row (and a `model_call` event when it belongs to a job).

    With `owner` the row is fenced: written only while that worker holds the job's lease
    (else LeaseLost), stamped with the claim it belongs to, and the first row of a claim for
    a step marks the rows earlier claims left for that step as superseded.
    """
    with db.write() as s:
        call = ModelCall(created_at=time.time(), **row)
        if owner is not None and call.job_id:
            call.claim = owned_job(s, call.job_id, owner).attempts
            s.exec(update(ModelCall)  # type: ignore[call-overload]
                   .where(ModelCall.job_id == call.job_id,
                          ModelCall.step_index.is_(None) if call.step_index is None  # type: ignore
                          else ModelCall.step_index == call.step_index,
                          ModelCall.claim < call.claim,  # type: ignore[operator]
                          ModelCall.superseded.is_(False))  # type: ignore[attr-defined]
                   .values(superseded=True))
        s.add(call)
        s.flush()
        if call.job_id:
            add_event(s, call.job_id, "model_call", {
                "call_id": call.id, "step": call.step_index, "module": call.module,
                "provider": call.provider, "model": call.model, "ok": call.ok,
                "attempt": call.attempt, "claim": call.claim, "latency_ms": call.latency_ms})
        assert call.id is not None
        return call.id


def job_trace(db: Database, job_id: str) -> list[ModelCall]:
    """Every model call of a job, in the order they were made."""
    with db.read() as s:
        return list(s.exec(select(ModelCall).where(ModelCall.job_id == job_id)
                           .order_by(ModelCall.id)))


def recorded_calls(db: Database, job_id: str) -> list[dict[str, Any]]:
    """A job's live trace rows as dicts, in order (what replay answers from: rows a later
    claim superseded are left out); NotFound if no job."""
    with db.read() as s:
        if s.get(Job, job_id) is None:
            raise NotFound(f"no job {job_id}")
        calls = s.exec(select(ModelCall).where(ModelCall.job_id == job_id,
                                               ModelCall.superseded.is_(False))  # type: ignore
                       .order_by(ModelCall.id))
        return [c.model_dump() for c in calls]


def get_model_call(db: Database, call_id: int) -> ModelCall:
    """One trace row, or NotFound."""
    return get_row(db, ModelCall, call_id, "model call")


def requeue_job(db: Database, job_id: str, owner: str) -> None:
    """Give a job back to the queue (its worker is shutting down); progress is kept."""
    with db.write() as s:
        job = owned_job(s, job_id, owner)
        job.status, job.updated_at = "queued", time.time()
        job.attempts -= 1  # a clean hand-back is not a lost worker
        job.lease_owner = job.lease_expires_at = None
        s.add(job)
        add_event(s, job_id, "job.requeued", {"status": "queued", "reason": "worker_stopping"})


def count_jobs_by_status(db: Database) -> dict[str, int]:
    """How many jobs are in each state."""
    with db.read() as s:
        rows = s.exec(select(Job.status, func.count()).group_by(Job.status)).all()
    return {status: n for status, n in rows}


# ---- scene frames (the 3D view) ----------------------------------------------------------


def add_scene_frames(db: Database, job_id: str, owner: str, step_index: int | None,
                     frames: list[dict[str, Any]]) -> int:
    """Append a batch of the cell's scene frames ({"t", ...}) in one transaction; returns the
    last seq (0 if the job has none)."""
    with db.write() as s:
        owned_job(s, job_id, owner)
        last = s.exec(select(func.max(SceneFrame.seq)).where(SceneFrame.job_id == job_id)).one()
        seq = last or 0
        for frame in frames:
            seq += 1
            data = {k: v for k, v in frame.items() if k != "t"}
            wall = getattr(frame, "wall", None)  # app.sim.primitives.SceneFrame
            if wall is not None:
                data["wall"] = wall
            s.add(SceneFrame(job_id=job_id, step_index=step_index, seq=seq,
                             sim_time=float(frame["t"]), data=data))
        return seq


def scene_frames_after(db: Database, job_id: str, after: int = 0,
                       limit: int = 1000) -> list[SceneFrame]:
    """The job's scene frames with seq > after, in order."""
    with db.read() as s:
        stmt = (select(SceneFrame).where(SceneFrame.job_id == job_id, SceneFrame.seq > after)
                .order_by(SceneFrame.seq).limit(limit))
        return list(s.exec(stmt))


# ---- uploaded products -------------------------------------------------------------------


def save_product(db: Database, name: str, spec: dict) -> None:
    """Store an uploaded product spec; Conflict if the name is taken."""
    with db.write() as s:
        if s.get(Product, name) is not None:
            raise Conflict(f"a scene named {name!r} already exists")
        s.add(Product(name=name, spec=spec, created_at=time.time()))


def product_specs(db: Database) -> dict[str, dict]:
    """Every uploaded product spec by name, oldest first."""
    with db.read() as s:
        rows = s.exec(select(Product).order_by(Product.created_at))  # type: ignore[arg-type]
        return {r.name: r.spec for r in rows}


def product_spec(db: Database, name: str) -> dict | None:
    """One uploaded product spec, or None when no product of that name was uploaded."""
    with db.read() as s:
        row = s.get(Product, name)
    return row.spec if row else None


# ---- workers -----------------------------------------------------------------------------


def worker_beat(db: Database, worker: str, *, host: str, pid: int, job_id: str | None,
                jobs_done: int) -> None:
    """Record that a worker is alive (upsert), with the job it runs now, at the store's
    clock."""
    with db.write() as s:
        now = clock(s)
        row = s.get(WorkerBeat, worker) or WorkerBeat(id=worker, host=host, pid=pid,
                                                       started_at=now, beat_at=now)
        row.beat_at, row.job_id, row.jobs_done = now, job_id, jobs_done
        s.add(row)


def worker_gone(db: Database, worker: str) -> None:
    """Forget a worker that stopped cleanly (a dead one just stops beating)."""
    with db.write() as s:
        row = s.get(WorkerBeat, worker)
        if row is not None:
            s.delete(row)


def live_workers(db: Database, within_s: float) -> tuple[list[WorkerBeat], float]:
    """Every worker, on any host, whose last heartbeat is at most `within_s` old by the
    store's clock, and that clock's time (to tell each beat's age)."""
    with db.read() as s:
        now = clock(s)
        rows = list(s.exec(select(WorkerBeat).where(WorkerBeat.beat_at >= now - within_s)
                           .order_by(WorkerBeat.started_at)))
    return rows, now


def newest_scene_frame_seq(db: Database, job_id: str) -> int:
    """The seq of the job's newest scene frame (0 if none): one index lookup, cheap enough
    for the live 3D view to ask many times a second."""
    with db.read() as s:
        return s.exec(select(func.max(SceneFrame.seq))
                      .where(SceneFrame.job_id == job_id)).one() or 0


make_restart_safe(globals())  # a PostgreSQL restart costs a retry, not an error
