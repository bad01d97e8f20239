"""Jobs as workers hold them: the row lock every writer of a job takes, claims (and reclaims
of expired leases), renewing a lease with the requests users made, handing a job back, and
ending it with its steps closed."""

from __future__ import annotations

import time
from typing import NamedTuple

from sqlalchemy import func, or_
from sqlmodel import Session, select

from app.errors import LeaseLost, NotFound
from app.store.engines import Database
from app.store.event_log import add_event
from app.store.jobs import steps_of
from app.store.outcome import NOT_RUN, UNDER_WAY, UNFINISHED, job_outcome
from app.store.retry import make_restart_safe
from app.store.shared import DB_EPOCH, clock, on_postgres
from app.store.tables import Event, Job


def lock_job(s: Session, job_id: str) -> Job | None:
    """The job row, locked for this write transaction on PostgreSQL (FOR UPDATE), so writers
    of one job (its worker, the API, a reclaiming worker) take turns; on SQLite the write
    transaction already holds the whole file."""
    return s.get(Job, job_id, with_for_update=on_postgres(s) or None)


def locked_job(s: Session, job_id: str) -> Job:
    """The job row, locked as by `lock_job`; NotFound if there is no such job."""
    job = lock_job(s, job_id)
    if job is None:
        raise NotFound(f"no job {job_id}")
    return job


def owned_job(s: Session, job_id: str, owner: str) -> Job:
    """The job, if `owner` still holds its lease; else LeaseLost."""
    job = lock_job(s, job_id)
    if job is None or job.lease_owner != owner or job.status != "running":
        raise LeaseLost(job_id)
    return job


def _claimable(now):  # type: ignore[no-untyped-def]
    return or_(Job.status == "queued", (Job.status == "running") & (Job.lease_expires_at < now))


def claim_job(db: Database, owner: str, lease_seconds: float, max_attempts: int) -> Job | None:
    """Take the oldest queued job, or a running one whose lease expired; None if there is none.

    A reclaimed job whose workers were lost `max_attempts` times (this expiry included) is
    failed with `worker_lost` instead, so a job that kills its worker cannot loop forever;
    pauses and clean hand-backs are claims too (`Job.attempts` counts every claim) but lose
    no worker. Leases are compared with the
    store's clock (the database server's on PostgreSQL). On PostgreSQL the candidate row is
    locked with FOR UPDATE SKIP LOCKED: workers claiming at once each get another job and
    none waits for another's transaction.
    """
    # Idle workers poll often; a snapshot read first keeps them off the write lock.
    with db.read() as s:
        now_expr = DB_EPOCH if on_postgres(s) else time.time()
        if s.exec(select(Job.id).where(_claimable(now_expr)).limit(1)).first() is None:
            return None
    with db.write() as s:
        postgres = on_postgres(s)
        while True:
            now = clock(s)
            stmt = select(Job).where(_claimable(now)).order_by(Job.created_at).limit(1)
            if postgres:
                stmt = stmt.with_for_update(skip_locked=True)
            job = s.exec(stmt).first()
            if job is None:
                return None
            reclaimed = job.status == "running"
            if reclaimed and (_lost_claims(s, job.id) >= max_attempts or job.cancel_requested):
                _end_unclaimable(s, job, now)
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


def _lost_claims(s: Session, job_id: str) -> int:
    """How many of the job's claims ended with a lost worker, counting the one expiring now:
    one more than the times it was reclaimed before."""
    reclaims = s.exec(select(func.count()).select_from(Event).where(
        Event.job_id == job_id, Event.type == "job.reclaimed")).one()
    return reclaims + 1


def _end_unclaimable(s: Session, job: Job, now: float) -> None:
    """End a job whose lease expired and that may not be claimed again: failed with
    `worker_lost` after its last attempt, or cancelled when a user asked for that."""
    lost = not job.cancel_requested
    job.status = "failed" if lost else "cancelled"
    job.reason = "worker_lost" if lost else "cancelled"
    job.error = (f"worker {job.lease_owner} stopped renewing its lease "
                 f"after {job.attempts} attempt(s)") if lost else None
    job.finished_at = job.updated_at = now
    job.lease_owner = job.lease_expires_at = None
    s.add(job)
    not_run = end_steps(s, job.id, job.reason)
    add_event(s, job.id, f"job.{job.status}", {"status": job.status, "reason": job.reason,
                                               "not_run": not_run})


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


def requeue_job(db: Database, job_id: str, owner: str) -> None:
    """Give a job back to the queue (its worker is shutting down); progress is kept."""
    with db.write() as s:
        job = owned_job(s, job_id, owner)
        job.status, job.updated_at = "queued", time.time()
        job.lease_owner = job.lease_expires_at = None
        s.add(job)
        add_event(s, job_id, "job.requeued", {"status": "queued", "reason": "worker_stopping"})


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
        outcome = job_outcome(status, steps_of(s, job_id), (result or {}).get("left_in_place"))
        add_event(s, job_id, f"job.{status}", {"status": status, "reason": reason,
                                                "error": error, "result": result,
                                                "outcome": outcome, "not_run": not_run})


def end_steps(s: Session, job_id: str, reason: str | None) -> list[int]:
    """Close the steps of a job that is ending. Cancelled (`reason` "cancelled"), a step under
    way (running, stopped by a safety stop, waiting for a person) is `cancelled`; otherwise
    one still `running` (its worker died) fails with the job's reason. The steps it never got
    to become `not_run`. Returns the not_run indices. No ended job keeps a step that looks
    alive."""
    not_run = []
    for step in steps_of(s, job_id):
        if reason == "cancelled" and step.status in UNDER_WAY:
            step.status, step.reason = "cancelled", "cancelled"
            step.finished_at = step.finished_at or time.time()
            s.add(step)
        elif step.status == "running":
            step.status, step.reason = "failed", step.reason or reason
            step.finished_at = step.finished_at or time.time()
            s.add(step)
        elif step.status in UNFINISHED:
            step.status = NOT_RUN
            s.add(step)
            not_run.append(step.index)
    return not_run


make_restart_safe(globals())  # a PostgreSQL restart costs a retry, not an error
