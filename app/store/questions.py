"""The questions a job puts to a person: asking (which parks the job), answers, and expiry.

A prompt is `open` until the first valid answer (`answered`) or its timeout (`expired`); the
worker that resumes the job then acts on it once (`take_answer` marks it `applied`).
"""

from __future__ import annotations

import time

from sqlmodel import Session, select

from app.errors import BadInput, Conflict, NotFound
from app.store.control import park
from app.store.engines import Database
from app.store.event_log import add_event
from app.store.jobs import Admission, admit
from app.store.leases import end_steps, locked_job, owned_job
from app.store.retry import make_restart_safe
from app.store.shared import clock
from app.store.tables import TERMINAL_STATES, HumanPrompt, Job

CHOICES = ["placed", "skip", "abort"]
# A region of a colour the plan does not know (app/pipeline/reconcile.py): remove it first,
# leave it, or stop.
UNPLANNED_CHOICES = ["remove", "ignore", "abort"]


def choices_for(kind: str) -> list[str]:
    """The answers a prompt of this kind takes."""
    return UNPLANNED_CHOICES if kind == "unplanned_part" else CHOICES
# The settings an expired prompt follows, named in the error so a reader knows what to change.
TIMEOUT_SETTING = "ACTFLEX_PROMPT_TIMEOUT_S"
POLICY_SETTING = "ACTFLEX_PROMPT_TIMEOUT_POLICY"


def ask_human(db: Database, job_id: str, owner: str, *, step_index: int, kind: str,
              question: str, part: dict, frame_sha256: str | None, timeout_s: float) -> int:
    """Open a prompt and park the job until someone answers; returns the prompt id."""
    with db.write() as s:
        job = owned_job(s, job_id, owner)
        now = clock(s)
        prompt = HumanPrompt(job_id=job_id, step_index=step_index, kind=kind, question=question,
                             part=part, frame_sha256=frame_sha256, choices=choices_for(kind),
                             created_at=now, expires_at=now + timeout_s)
        s.add(prompt)
        s.flush()
        add_event(s, job_id, "prompt.opened", {"prompt_id": prompt.id, "step": step_index,
                                               "question": question, "choices": CHOICES})
        park(s, job, kind, now)
        assert prompt.id is not None
        return prompt.id


def list_prompts(db: Database, job_id: str) -> list[HumanPrompt]:
    """The job's prompts, oldest first."""
    with db.read() as s:
        if s.get(Job, job_id) is None:
            raise NotFound(f"no job {job_id}")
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
                  simulate: bool = False, admission: Admission | None = None) -> HumanPrompt:
    """The first valid answer wins (409 after that); an unknown choice is 422; an answer
    that queues the job again passes `admission` first (429 when the queue is full)."""
    now = time.time()
    with db.write() as s:
        job = locked_job(s, job_id)
        prompt = s.get(HumanPrompt, prompt_id, populate_existing=True)
        if prompt is None or prompt.job_id != job_id:
            raise NotFound(f"no prompt {prompt_id} on job {job_id}")
        if choice not in (prompt.choices or []):
            raise BadInput(f"choice must be one of {', '.join(prompt.choices or [])}")
        if prompt.status != "open":
            raise Conflict(f"prompt {prompt_id} is already {prompt.status}")
        if job.status in TERMINAL_STATES:
            raise Conflict(f"job {job_id} has already ended ({job.status})")
        if admission is not None and choice != "abort":
            admit(s, admission, job.submitted_by)
        _settle(s, prompt, job, {"choice": choice, "simulate": simulate}, now)
    return prompt


def part_words(part: dict) -> str:
    """The part as a question names it: 'the green cell'."""
    return " ".join(w for w in ("the", part.get("color"), part.get("name")) if w)


def timeout_message(prompt: HumanPrompt, policy: str) -> str:
    """What an unanswered prompt was about, how long it waited and what follows, naming the
    two settings: 'step 2: the green cell was not seen in the work cell and nobody answered
    within 30 s (ACTFLEX_PROMPT_TIMEOUT_S); the job fails (ACTFLEX_PROMPT_TIMEOUT_POLICY=fail)'."""
    what = part_words(prompt.part or {})
    problem = (f"{what} did not end up in the deposit after two tries"
               if prompt.kind == "verify_failed" else f"{what} was not seen in the work cell")
    waited = (prompt.expires_at or prompt.created_at) - prompt.created_at
    then = "the job fails" if policy == "fail" else "the step is skipped"
    return (f"step {prompt.step_index + 1}: {problem} and nobody answered within {waited:g} s "
            f"({TIMEOUT_SETTING}); {then} ({POLICY_SETTING}={policy})")


def _expired(now: float):  # type: ignore[no-untyped-def]
    """The SQL condition of a prompt whose time is up."""
    return (HumanPrompt.status == "open") & (HumanPrompt.expires_at < now)


def _fail_job(s: Session, prompt: HumanPrompt, job: Job, now: float) -> None:
    """The fail policy: close the prompt and fail its job, saying why."""
    prompt.status, prompt.applied = "expired", True
    s.add(prompt)
    job.status, job.reason, job.finished_at = "failed", "prompt_timeout", now
    job.error = timeout_message(prompt, "fail")
    job.updated_at = now
    s.add(job)
    add_event(s, job.id, "prompt.expired", {"prompt_id": prompt.id})
    add_event(s, job.id, "job.failed", {"status": "failed", "reason": job.reason,
                                        "error": job.error,
                                        "not_run": end_steps(s, job.id, job.reason)})


def expire_prompts(db: Database, policy: str) -> int:
    """Apply the timeout policy (skip or fail) to prompts nobody answered in time."""
    # Every idle worker calls this; a snapshot read first keeps them off the write lock.
    with db.read() as s:
        if s.exec(select(HumanPrompt.id).where(_expired(clock(s))).limit(1)).first() is None:
            return 0
    with db.write() as s:
        now = clock(s)
        stale = list(s.exec(select(HumanPrompt).where(_expired(now))))
        for prompt in stale:
            job = locked_job(s, prompt.job_id)
            s.refresh(prompt)  # an answer may have come in before the job's row was ours
            if prompt.status != "open":
                continue
            if job.status in TERMINAL_STATES:  # cancelled while waiting: just close the prompt
                prompt.status = "expired"
                s.add(prompt)
            elif policy == "skip":  # the resumed worker skips the step (`take_answer`)
                choice = "ignore" if prompt.kind == "unplanned_part" else "skip"
                _settle(s, prompt, job, {"choice": choice, "simulate": False}, now, "expired")
            else:
                _fail_job(s, prompt, job, now)
        return len(stale)


def take_answer(db: Database, job_id: str, owner: str) -> HumanPrompt | None:
    """The answered (or expired and skipped) prompt the worker has not acted on yet, marking
    it acted on."""
    with db.write() as s:
        owned_job(s, job_id, owner)
        prompt = s.exec(select(HumanPrompt).where(
            HumanPrompt.job_id == job_id, HumanPrompt.applied == False,  # noqa: E712
            HumanPrompt.status != "open")).first()
        if prompt is not None:
            prompt.applied = True
            s.add(prompt)
        return prompt


make_restart_safe(globals())  # a PostgreSQL restart costs a retry, not an error
