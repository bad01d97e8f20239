"""Steering a job from outside its worker: pause, safety stop, resume and cancel.

A request for a running job is a flag its worker's heartbeat notices; a queued or paused job
has no worker, so the request takes effect here at once. The questions that park a job until
a person answers are in `questions.py`.
"""

from __future__ import annotations

import time

from sqlalchemy import text
from sqlmodel import Session, select

from app.errors import Conflict
from app.store.db import Database, make_restart_safe
from app.store.queries import add_event, end_steps, locked_job, owned_job
from app.store.tables import TERMINAL_STATES, HumanPrompt, Job


def park(s: Session, job: Job, reason: str, now: float) -> None:
    """Put a job in `paused`, releasing its worker."""
    job.status, job.reason, job.updated_at = "paused", reason, now
    job.lease_owner = job.lease_expires_at = None
    job.pause_requested = job.stop_requested = False
    job.attempts = max(0, job.attempts - 1)  # a pause is not a lost worker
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


def request_stop(db: Database, job_id: str) -> Job:
    """Safety stop: a running job's worker halts the arm and parks it `paused`; a queued job
    parks at once and a paused one stays parked. The request's time is kept for the halt's
    latency (`record_halt`)."""
    now = time.time()
    with db.write() as s:
        job = locked_job(s, job_id)
        if job.status in TERMINAL_STATES:
            raise Conflict(f"job {job_id} is {job.status}; it has ended and holds no arm")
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


def request_cancel(db: Database, job_id: str) -> Job:
    """Cancel a queued or paused job now; ask the worker to stop a running one."""
    now = time.time()
    with db.write() as s:
        job = locked_job(s, job_id)
        if job.status in TERMINAL_STATES:
            raise Conflict(f"job {job_id} is already {job.status}")
        if job.status == "running":
            job.cancel_requested = True
            add_event(s, job_id, "job.cancel_requested", {})
        else:
            job.status, job.reason, job.finished_at = "cancelled", "cancelled", now
            job.lease_owner = job.lease_expires_at = None
            not_run = end_steps(s, job_id, "cancelled")
            add_event(s, job_id, "job.cancelled", {"status": "cancelled", "not_run": not_run})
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
                step: int | None) -> float | None:
    """The worker saw the stop at `seen_at` and the arm is braked: a `job.halted` event with
    the latency from the stored request (ms; None if the request's time is unknown)."""
    with db.write() as s:
        job = locked_job(s, job_id)
        requested = job.stop_requested_at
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


def resume_job(db: Database, job_id: str) -> Job:
    """Queue a paused job again; 409 if it waits for an answer to a prompt."""
    with db.write() as s:
        job = locked_job(s, job_id)
        if job.status != "paused":
            raise Conflict(f"job {job_id} is {job.status}, not paused")
        open_prompt = s.exec(select(HumanPrompt).where(HumanPrompt.job_id == job_id,
                                                       HumanPrompt.status == "open")).first()
        if open_prompt is not None:
            raise Conflict(f"job {job_id} waits for an answer to prompt {open_prompt.id}")
        job.status, job.reason, job.updated_at = "queued", None, time.time()
        s.add(job)
        add_event(s, job_id, "job.resumed", {"status": "queued"})
    return job


make_restart_safe(globals())  # a PostgreSQL restart costs a retry, not an error
