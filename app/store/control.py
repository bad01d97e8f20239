"""Steering a job from outside its worker: pause, safety stop, resume and cancel.

A request for a running job is a flag its worker's heartbeat notices; a queued or paused job
has no worker, so the request takes effect here at once. The questions that park a job until
a person answers are in `questions.py`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from sqlalchemy import text
from sqlmodel import Session, select

from app.errors import Conflict, Forbidden
from app.store.engines import Database
from app.store.event_log import add_event
from app.store.jobs import Admission, admit
from app.store.leases import end_steps, locked_job, owned_job
from app.store.retry import make_restart_safe
from app.store.tables import TERMINAL_STATES, HumanPrompt, Job


@dataclass(frozen=True)
class Actor:
    """Who steers a job: the API key's name and whether it is an admin's."""

    name: str
    admin: bool = False


def check_owner(job: Job, actor: Actor | None, what: str) -> None:
    """A safety-stopped job is resumed or cancelled by its owner or an admin: whoever pressed
    stop may have reasons its owner should hear first (on an open service anyone may)."""
    if actor is None or actor.admin or job.reason != "safety_stop":
        return
    if job.submitted_by is not None and job.submitted_by != actor.name:
        raise Forbidden(f"job {job.id} was safety-stopped; only its owner "
                        f"{job.submitted_by!r} or an admin may {what} it")


def _by(actor: Actor | None) -> dict:
    return {"by": actor.name} if actor is not None else {}


def park(s: Session, job: Job, reason: str, now: float) -> None:
    """Put a job in `paused`, releasing its worker."""
    job.status, job.reason, job.updated_at = "paused", reason, now
    job.lease_owner = job.lease_expires_at = None
    job.pause_requested = job.stop_requested = False
    s.add(job)
    add_event(s, job.id, "job.paused", {"status": "paused", "reason": reason})


def request_pause(db: Database, job_id: str) -> Job:
    """Pause a queued job now, a running one at its next step boundary."""
    now = time.time()
    with db.write() as s:
        job = locked_job(s, job_id)
        if job.status == "queued":
            park(s, job, "paused_by_user", now)
        elif job.status == "running":
            job.pause_requested, job.updated_at = True, now
            s.add(job)
            add_event(s, job_id, "job.pause_requested", {})
        else:
            raise Conflict(f"job {job_id} is {job.status}; only queued or running jobs can "
                           "be paused")
    return job


def request_stop(db: Database, job_id: str, requested_at: float | None = None) -> Job:
    """Safety stop: a running job's worker halts the arm and parks it `paused`; a queued job
    parks at once and a paused one stays parked. The request's time (`requested_at`, when
    the stop line carried it first) is kept for the halt's latency (`record_halt`)."""
    now = requested_at or time.time()
    with db.write() as s:
        job = locked_job(s, job_id)
        if job.status in TERMINAL_STATES:
            raise Conflict(f"job {job_id} is {job.status}; it has ended and holds no arm")
        if job.status == "paused" and job.reason == "safety_stop":
            # The stop line got there first: the worker halted and parked it already. The
            # press's time is still the job's record of when it was stopped.
            if job.stop_requested_at is None:
                job.stop_requested_at = now
                s.add(job)
            add_event(s, job_id, "job.stop_requested", {"already_halted": True})
            return job
        if not job.stop_requested:  # a second press while halting keeps the first's time
            job.stop_requested_at = now
        add_event(s, job_id, "job.stop_requested", {})
        if job.status == "running":
            job.stop_requested, job.updated_at = True, now
        else:  # no worker holds it, so nothing moves: the halt is now
            add_event(s, job_id, "job.halted", {"latency_ms": 0.0, "phase": job.status,
                                                "halted_at": now})
            if job.status == "queued":
                park(s, job, "safety_stop", now)
        s.add(job)
    return job


def request_cancel(db: Database, job_id: str, actor: Actor | None = None) -> Job:
    """Cancel a queued or paused job now; ask the worker to stop a running one."""
    now = time.time()
    with db.write() as s:
        job = locked_job(s, job_id)
        if job.status in TERMINAL_STATES:
            raise Conflict(f"job {job_id} is already {job.status}")
        check_owner(job, actor, "cancel")
        if job.status == "running":
            job.cancel_requested = True
            add_event(s, job_id, "job.cancel_requested", _by(actor))
        else:
            job.status, job.reason, job.finished_at = "cancelled", "cancelled", now
            job.lease_owner = job.lease_expires_at = None
            not_run = end_steps(s, job_id, "cancelled")
            add_event(s, job_id, "job.cancelled", {"status": "cancelled", "not_run": not_run,
                                                   **_by(actor)})
        job.updated_at = now
        s.add(job)
    return job


STOP_QUERY = text("SELECT stop_requested FROM job WHERE id = :id")


def stop_requested(db: Database, job_id: str) -> bool:
    """Whether a safety stop waits for the job's worker. A running job's heartbeat asks 50
    times a second, so this is one column in one bare read (a quarter of a millisecond; the
    whole row with its JSON costs four times that)."""
    with db.reader.connect() as conn:
        row = conn.execute(STOP_QUERY, {"id": job_id}).first()
    return bool(row and row[0])


def record_halt(db: Database, job_id: str, seen_at: float, phase: str,
                step: int | None, requested_at: float | None = None) -> float | None:
    """The worker saw the stop at `seen_at` and the arm is braked: a `job.halted` event with
    the latency from the request (the stored time, else the stop line's `requested_at`; ms,
    None if neither is known)."""
    with db.write() as s:
        job = locked_job(s, job_id)
        requested = job.stop_requested_at or requested_at
        latency = None if requested is None else round((seen_at - requested) * 1000.0, 1)
        add_event(s, job_id, "job.halted", {"latency_ms": latency, "phase": phase,
                                            "step": step, "halted_at": seen_at})
    return latency


def pause_job(db: Database, job_id: str, owner: str, reason: str,
              cell_state: dict | None = None) -> None:
    """The worker parks its own job (a pause or stop request reached it); a cell state taken
    mid-action (safety stop) replaces the one saved at the last step boundary."""
    with db.write() as s:
        job = owned_job(s, job_id, owner)
        if cell_state is not None:
            job.cell_state = cell_state
        park(s, job, reason, time.time())


def resume_job(db: Database, job_id: str, actor: Actor | None = None,
               admission: Admission | None = None) -> Job:
    """Queue a paused job again; 409 if it waits for an answer to a prompt, 429 when the
    queue (or its owner's share) is full: a paused job counts for neither, so resuming is a
    submission again."""
    with db.write() as s:
        job = locked_job(s, job_id)
        if job.status != "paused":
            raise Conflict(f"job {job_id} is {job.status}, not paused")
        check_owner(job, actor, "resume")
        if admission is not None:
            admit(s, admission, job.submitted_by)
        open_prompt = s.exec(select(HumanPrompt).where(HumanPrompt.job_id == job_id,
                                                       HumanPrompt.status == "open")).first()
        if open_prompt is not None:
            raise Conflict(f"job {job_id} waits for an answer to prompt {open_prompt.id}")
        job.status, job.reason, job.updated_at = "queued", None, time.time()
        s.add(job)
        add_event(s, job_id, "job.resumed", {"status": "queued", **_by(actor)})
    return job


make_restart_safe(globals())  # a PostgreSQL restart costs a retry, not an error
