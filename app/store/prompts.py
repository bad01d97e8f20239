"""Pausing and resuming jobs, and the human prompts that pause them."""

from __future__ import annotations

import time

from sqlalchemy import text
from sqlmodel import Session, select

from app.errors import BadInput, Conflict, NotFound
from app.store.db import Database, make_restart_safe
from app.store.queries import _clock, _owned, add_event, end_steps, lock_job
from app.store.tables import TERMINAL_STATES, HumanPrompt, Job

CHOICES = ["placed", "skip", "abort"]


def _job(s: Session, job_id: str) -> Job:
    job = lock_job(s, job_id)
    if job is None:
        raise NotFound(f"no job {job_id}")
    return job


def _park(s: Session, job: Job, reason: str, now: float) -> None:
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
        job = _job(s, job_id)
        if job.status == "queued":
            _park(s, job, "paused_by_user", now)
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
        job = _job(s, job_id)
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
                _park(s, job, "safety_stop", now)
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
        job = _job(s, job_id)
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
        job = _owned(s, job_id, owner)
        if cell_state is not None:
            job.cell_state = cell_state
        _park(s, job, reason, time.time())


def resume_job(db: Database, job_id: str) -> Job:
    """Queue a paused job again; 409 if it waits for an answer to a prompt."""
    with db.write() as s:
        job = _job(s, job_id)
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


def ask_human(db: Database, job_id: str, owner: str, *, step_index: int, kind: str,
              question: str, part: dict, frame_sha256: str | None, timeout_s: float) -> int:
    """Open a prompt and park the job until someone answers; returns the prompt id."""
    with db.write() as s:
        job = _owned(s, job_id, owner)
        now = _clock(s)
        prompt = HumanPrompt(job_id=job_id, step_index=step_index, kind=kind, question=question,
                             part=part, frame_sha256=frame_sha256, choices=CHOICES,
                             created_at=now, expires_at=now + timeout_s)
        s.add(prompt)
        s.flush()
        add_event(s, job_id, "prompt.opened", {"prompt_id": prompt.id, "step": step_index,
                                               "question": question, "choices": CHOICES})
        _park(s, job, kind, now)
        assert prompt.id is not None
        return prompt.id


def list_prompts(db: Database, job_id: str) -> list[HumanPrompt]:
    """The job's prompts, oldest first."""
    with db.read() as s:
        _job(s, job_id)
        return list(s.exec(select(HumanPrompt).where(HumanPrompt.job_id == job_id)
                           .order_by(HumanPrompt.id)))


def _settle(s: Session, prompt: HumanPrompt, job: Job, answer: dict, now: float,
            status: str = "answered") -> None:
    """Record the answer and move the job on: abort cancels, anything else queues it."""
    prompt.status, prompt.answer, prompt.answered_at = status, answer, now
    s.add(prompt)
    add_event(s, job.id, f"prompt.{status}", {"prompt_id": prompt.id, **answer})
    if answer["choice"] == "abort":
        job.status, job.reason, job.finished_at = "cancelled", "aborted_by_human", now
        prompt.applied = True
        add_event(s, job.id, "job.cancelled", {"status": "cancelled", "reason": job.reason,
                                               "not_run": end_steps(s, job.id, job.reason)})
    else:
        job.status, job.reason = "queued", None
        add_event(s, job.id, "job.resumed", {"status": "queued", "answer": answer["choice"]})
    job.updated_at = now
    s.add(job)


def answer_prompt(db: Database, job_id: str, prompt_id: int, choice: str,
                  simulate: bool = False) -> HumanPrompt:
    """The first valid answer wins (409 after that); an unknown choice is 422."""
    now = time.time()
    with db.write() as s:
        job = _job(s, job_id)
        prompt = s.get(HumanPrompt, prompt_id, populate_existing=True)
        if prompt is None or prompt.job_id != job_id:
            raise NotFound(f"no prompt {prompt_id} on job {job_id}")
        if choice not in (prompt.choices or []):
            raise BadInput(f"choice must be one of {', '.join(prompt.choices or [])}")
        if prompt.status != "open":
            raise Conflict(f"prompt {prompt_id} is already {prompt.status}")
        if job.status in TERMINAL_STATES:
            raise Conflict(f"job {job_id} has already ended ({job.status})")
        _settle(s, prompt, job, {"choice": choice, "simulate": simulate}, now)
    return prompt


def expire_prompts(db: Database, policy: str) -> int:
    """Apply the timeout policy (skip or fail) to prompts nobody answered in time."""
    def expired(now: float):  # type: ignore[no-untyped-def]
        return (HumanPrompt.status == "open") & (HumanPrompt.expires_at < now)

    # Every idle worker calls this; a snapshot read first keeps them off the write lock.
    with db.read() as s:
        if s.exec(select(HumanPrompt.id).where(expired(_clock(s))).limit(1)).first() is None:
            return 0
    with db.write() as s:
        now = _clock(s)
        stale = list(s.exec(select(HumanPrompt).where(expired(now))))
        for prompt in stale:
            job = _job(s, prompt.job_id)
            s.refresh(prompt)  # an answer may have come in before the job's row was ours
            if prompt.status != "open":
                continue
            if job.status in TERMINAL_STATES:  # cancelled while waiting: just close the prompt
                prompt.status = "expired"
                s.add(prompt)
                continue
            if policy == "skip":
                _settle(s, prompt, job, {"choice": "skip", "simulate": False}, now, "expired")
            else:
                prompt.status, prompt.applied = "expired", True
                s.add(prompt)
                job.status, job.reason, job.finished_at = "failed", "prompt_timeout", now
                job.error = f"nobody answered prompt {prompt.id} within the timeout"
                job.updated_at = now
                s.add(job)
                add_event(s, job.id, "prompt.expired", {"prompt_id": prompt.id})
                add_event(s, job.id, "job.failed", {"status": "failed",
                                                    "reason": "prompt_timeout",
                                                    "not_run": end_steps(s, job.id, job.reason)})
        return len(stale)


def take_answer(db: Database, job_id: str, owner: str) -> HumanPrompt | None:
    """The answered prompt the worker has not acted on yet (marking it acted on)."""
    with db.write() as s:
        _owned(s, job_id, owner)
        prompt = s.exec(select(HumanPrompt).where(
            HumanPrompt.job_id == job_id, HumanPrompt.applied == False,  # noqa: E712
            HumanPrompt.status != "open")).first()
        if prompt is not None:
            prompt.applied = True
            s.add(prompt)
        return prompt


make_restart_safe(globals())  # a PostgreSQL restart costs a retry, not an error
