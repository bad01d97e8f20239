"""Steering a job: pause, resume, and the human prompts a job asks."""

from __future__ import annotations

from fastapi import APIRouter, Request, Response

from app.api.access import actor
from app.api.deps import DbDep, RowId, SettingsDep
from app.api.schemas import JobPublic, PromptAnswer, PromptPublic, error_responses
from app.jobs.intake import admission
from app.store import control, questions

router = APIRouter(prefix="/jobs", tags=["control"], responses=error_responses(404, 422))


@router.post("/{job_id}/pause", response_model=JobPublic, responses=error_responses(409))
def pause(job_id: str, db: DbDep) -> JobPublic:
    """Pause a queued job now, a running one at its next step; it keeps its progress."""
    return JobPublic.of(control.request_pause(db, job_id))


@router.post("/{job_id}/stop", response_model=JobPublic, responses={
    202: {"model": JobPublic, "description": "the worker has the stop (the arm halts); the "
                                             "store records it as soon as it can"},
    **error_responses(409)})
async def stop(job_id: str, request: Request, response: Response) -> JobPublic:
    """Safety stop: the arm halts wherever the job is (a motion at its next control tick, a
    model call, IK or planning given up; event job.halted), the cup keeps what it holds and
    the job parks paused with reason safety_stop; a queued job parks at once, a paused one
    stays. Resume carries on from there; 409 once the job has ended. The stop reaches the
    worker without the store (a locked or full database does not delay it): 200 once the
    store has recorded it too, 202 while that record still waits."""
    job, recorded = await request.app.state.stop_desk.stop(job_id)
    if not recorded:
        response.status_code = 202
    return JobPublic.of(job)


@router.post("/{job_id}/resume", response_model=JobPublic,
             responses=error_responses(403, 409, 429))
def resume(job_id: str, request: Request, db: DbDep, settings: SettingsDep) -> JobPublic:
    """Queue a paused job again; 409 while a prompt waits for its answer, 429 when the queue
    is full (resuming is admitted like a submission); a safety-stopped job is resumed by its
    owner or an admin (403 for others)."""
    job = control.resume_job(db, job_id, actor(request), admission(settings))
    request.app.state.stop_desk.line.clear(job_id)  # the flag of the stop it resumes from
    return JobPublic.of(job)


@router.get("/{job_id}/prompts", response_model=list[PromptPublic])
def list_prompts(job_id: str, db: DbDep) -> list[PromptPublic]:
    """The questions the job asked, open and answered."""
    return [PromptPublic.of(p) for p in questions.list_prompts(db, job_id)]


@router.post("/{job_id}/prompts/{prompt_id}", response_model=PromptPublic,
             responses=error_responses(409, 429))
def answer(job_id: str, prompt_id: RowId, body: PromptAnswer, db: DbDep,
           settings: SettingsDep) -> PromptPublic:
    """Answer a prompt: placed, skip or abort. The first valid answer wins; later ones get
    409; an answer that queues the job again gets 429 while the queue is full."""
    return PromptPublic.of(questions.answer_prompt(db, job_id, prompt_id, body.choice,
                                                   body.simulate, admission(settings)))
