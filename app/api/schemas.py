"""What the API returns (public views of the store's rows)."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from app.store.outcome import job_outcome, outcome_from_counts, shown_status, step_labels
from app.store.tables import (
    TERMINAL_STATES,
    HumanPrompt,
    Job,
    JobBase,
    JobStatus,
    ModelCallBase,
    PromptStatus,
    Step,
    StepBase,
    StepStatus,
)


class StepPublic(StepBase):
    """A step as the API shows it: the row's public fields, its label and its part."""

    status: StepStatus
    label: str = ""  # the part, numbered when steps share a name: "green cell 2"
    component: str | None = None

    @classmethod
    def of(cls, step: Step, label: str = "", job_status: str = "") -> StepPublic:
        data = step.model_dump(include=set(StepBase.model_fields))
        data["status"] = shown_status(job_status, step.status)  # not_run once the job ended
        return cls(**data, label=label or step.text, component=(step.entity or {}).get("name"))


class CallUsage(BaseModel):
    """Model calls in sums (attempts, tokens, cost, latency); None where no call knew it."""

    calls: int
    tokens_in: int | None = None
    tokens_out: int | None = None
    tokens_cached: int | None = None
    cost: float | None = Field(None, description="from ACTFLEX_MODEL_PRICES")
    latency_ms: float | None = None


class CallTotals(CallUsage):
    """A job's model calls (checks that ask no model left out), overall and per module."""

    by_module: dict[str, CallUsage] = {}


class JobResult(BaseModel):
    """What a finished job achieved (metrics, per-part distances, what was left out or in
    place: see the API docs) and what its model calls cost."""

    model_config = ConfigDict(extra="allow")

    model_calls: CallTotals | None = None
    # Per part id, the step during which the scene frames first show it moved (cell_1 -> 2).
    moved_by: dict[str, int] | None = None


class JobPublic(JobBase):
    """A job as the API shows it: the row's public fields (JobBase) and what follows from
    them. `submitted_by` is the API key that submitted it: it, or an admin, resumes or cancels
    the job once a safety stop parked it (None on an open service)."""

    status: JobStatus
    result: JobResult | None = None
    progress: float
    # What the job achieved beyond its status: partial (succeeded with steps skipped or
    # failed), and the skipped, failed and not_run steps with their reasons.
    outcome: dict
    # Requests made but not yet acted on: "pause", "stop", "cancel".
    requests: list[str]
    steps: list[StepPublic] | None = None

    @classmethod
    def of(cls, job: Job, steps: list[Step] | None = None,
           counts: dict[str, int] | None = None) -> JobPublic:
        """The job; its outcome from `steps` (in full) or from step status `counts`."""
        data = job.model_dump(include=set(JobBase.model_fields))
        done = job.steps_done + (under_way(steps) if steps is not None else 0.0)
        progress = min(1.0, done / job.steps_planned) if job.steps_planned else 0.0
        left = (job.result or {}).get("left_in_place")
        if steps is not None:
            outcome = job_outcome(job.status, steps, left)
            labels = step_labels(steps)
            public = [StepPublic.of(s, label, job.status)
                      for s, label in zip(steps, labels, strict=True)]
        else:
            outcome, public = outcome_from_counts(job.status, counts or {}, left), None
        requests = [] if job.status in TERMINAL_STATES else [
            name for name, asked in (("pause", job.pause_requested), ("stop", job.stop_requested),
                                     ("cancel", job.cancel_requested)) if asked]
        return cls(**data, progress=round(progress, 3), outcome=outcome, requests=requests,
                   steps=public)


# What a running step has recorded so far, in the order the loop records it: its share of
# these is how far the step has come (the last share waits for the step to end).
STEP_STAGES = ("entity", "keypoint", "action", "outcome", "verification")


def under_way(steps: list[Step]) -> float:
    """How far the running step has come, 0..1 (0 when no step runs)."""
    running = next((s for s in steps if s.status == "running"), None)
    if running is None:
        return 0.0
    return sum(bool(getattr(running, f)) for f in STEP_STAGES) / (len(STEP_STAGES) + 1)


class JobCreated(BaseModel):
    id: str
    status: JobStatus


class TraceRecord(ModelCallBase):
    """One recorded module call attempt (the trace row, every field public)."""

    id: int


class PromptPublic(BaseModel):
    id: int
    job_id: str
    step_index: int
    kind: str
    question: str
    part: dict | None
    frame_sha256: str | None
    choices: list[str]
    status: PromptStatus
    answer: dict | None
    created_at: float
    expires_at: float
    answered_at: float | None

    @classmethod
    def of(cls, prompt: HumanPrompt) -> PromptPublic:
        return cls(**prompt.model_dump(exclude={"applied"}))


class PromptAnswer(BaseModel):
    choice: str
    simulate: bool = False  # in the simulated cell, 'placed' first puts the part back


class FieldError(BaseModel):
    """One invalid request field, as FastAPI's validation found it (without the input)."""

    loc: list[str | int]  # e.g. ["query", "limit"] or ["body", "title"]
    msg: str
    type: str


class ErrorBody(BaseModel):
    """The body of every 4xx and 5xx answer the app itself sends."""

    detail: str = Field(description="what is wrong, in words")
    reason: str = Field(description="a short code: invalid_request, bad_input, not_found, "
                                    "conflict, too_large, unsupported_media_type, ...")
    errors: list[FieldError] | None = Field(
        None, description="request validation only (reason invalid_request): one entry per "
                          "invalid field")


# What each error status means on this API; routes list the ones they can answer.
ERROR_DESCRIPTIONS = {
    400: "the body could not be parsed (malformed multipart form or JSON encoding)",
    404: "no such job, trace, prompt, document, blob, scene or robot",
    403: "the key's role may not do this, or the job was safety-stopped by someone else's "
         "hand: its owner or an admin resumes or cancels it",
    409: "the resource is in the wrong state for this request, or the name is taken",
    413: "the body, an upload or the image's pixel count is over the server's limit",
    415: "the upload is not a PNG or JPEG by its content, or it is truncated or corrupt",
    422: "a field is missing or invalid (reason invalid_request, with errors), or the "
         "request cannot be carried out as given (reason says why)",
    429: "the queue, or this key's share of it, is full; see Retry-After",
    502: "the model server did not deliver an answer",
    503: "busy: the store locked by another process past every retry (nothing was saved), "
         "or every place for this kind of request taken; see Retry-After",
    507: "the store's disk is full: nothing was saved",
}


def error_responses(*codes: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI `responses=` entries for these error statuses, all with ErrorBody."""
    return {code: {"model": ErrorBody, "description": ERROR_DESCRIPTIONS[code]}
            for code in codes}
