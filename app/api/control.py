"""Steering a job: pause, resume, and the human prompts a job asks."""

from __future__ import annotations

from fastapi import APIRouter

from app.api.deps import DbDep, RowId
from app.api.schemas import JobPublic, PromptAnswer, PromptPublic, error_responses
from app.store import control, questions

router = APIRouter(prefix="/jobs", tags=["control"], responses=error_responses(404, 422))


@router.post("/{job_id}/pause", response_model=JobPublic, responses=error_responses(409))
def pause(job_id: str, db: DbDep) -> JobPublic:
    """Pause a queued job now, a running one at its next step; it keeps its progress."""
    return JobPublic.of(control.request_pause(db, job_id))


@router.post("/{job_id}/stop", response_model=JobPublic, responses=error_responses(409))
def stop(job_id: str, db: DbDep) -> JobPublic:
    """Safety stop: the arm halts wherever the job is (a motion at its next control tick, a
    model call, IK or planning given up; event job.halted), the cup keeps what it holds and
    the job parks paused with reason safety_stop; a queued job parks at once, a paused one
    stays. Resume carries on from there; 409 once the job has ended."""
    return JobPublic.of(control.request_stop(db, job_id))


@router.post("/{job_id}/resume", response_model=JobPublic, responses=error_responses(409))
def resume(job_id: str, db: DbDep) -> JobPublic:
    """Queue a paused job again; 409 while a prompt waits for its answer."""
    return JobPublic.of(control.resume_job(db, job_id))


@router.get("/{job_id}/prompts", response_model=list[PromptPublic])
def list_prompts(job_id: str, db: DbDep) -> list[PromptPublic]:
    """The questions the job asked, open and answered."""
    return [PromptPublic.of(p) for p in questions.list_prompts(db, job_id)]


@router.post("/{job_id}/prompts/{prompt_id}", response_model=PromptPublic,
             responses=error_responses(409))
def answer(job_id: str, prompt_id: RowId, body: PromptAnswer, db: DbDep) -> PromptPublic:
    """Answer a prompt: placed, skip or abort. The first valid answer wins; later ones get 409."""
    return PromptPublic.of(questions.answer_prompt(db, job_id, prompt_id, body.choice,
                                                   body.simulate))
