"""What the API returns (public views of the store's rows)."""

from __future__ import annotations

from pydantic import BaseModel

from app.store.outcome import job_outcome, outcome_from_counts, shown_status, step_labels
from app.store.tables import TERMINAL_STATES, HumanPrompt, Job, ModelCall, Step


class StepPublic(BaseModel):
    index: int
    text: str
    label: str = ""  # the part, numbered when steps share a name: "green cell 2"
    status: str
    component: str | None = None
    entity: dict | None = None
    keypoint: dict | None = None
    point_3d: list | None = None
    action: dict | None = None
    outcome: dict | None = None
    reason: str | None = None
    error: str | None = None
    frame_sha256: str | None = None
    knowledge: list | None = None
    verification: list | None = None
    started_at: float | None = None
    finished_at: float | None = None

    @classmethod
    def of(cls, step: Step, label: str = "", job_status: str = "") -> StepPublic:
        data = step.model_dump(exclude={"id", "job_id"})
        data["status"] = shown_status(job_status, step.status)  # not_run once the job ended
        return cls(**data, label=label or step.text, component=(step.entity or {}).get("name"))


class JobPublic(BaseModel):
    id: str
    status: str
    task: str
    robot: str
    scene: str
    placement: dict | None
    scene_options: dict | None = None
    models: dict | None
    pipeline: dict | None = None  # fewer-calls options, None for the paper's layout
    cad_sha256: str
    plan: dict | None
    steps_planned: int
    steps_done: int
    progress: float
    reason: str | None
    error: str | None
    result: dict | None
    # What the job achieved beyond its status: partial (succeeded with steps skipped or
    # failed), and the skipped, failed and not_run steps with their reasons.
    outcome: dict
    # Requests made but not yet acted on: "pause", "stop", "cancel".
    requests: list[str]
    attempts: int
    sim_time: float
    created_at: float
    started_at: float | None
    finished_at: float | None
    steps: list[StepPublic] | None = None

    @classmethod
    def of(cls, job: Job, steps: list[Step] | None = None,
           counts: dict[str, int] | None = None) -> JobPublic:
        """The job; its outcome from `steps` (in full) or from step status `counts`."""
        data = job.model_dump(exclude={"lease_owner", "lease_expires_at", "cell_state",
                                       "pause_requested", "stop_requested",
                                       "cancel_requested", "updated_at"})
        progress = job.steps_done / job.steps_planned if job.steps_planned else 0.0
        if steps is not None:
            outcome = job_outcome(job.status, steps)
            labels = step_labels(steps)
            public = [StepPublic.of(s, label, job.status)
                      for s, label in zip(steps, labels, strict=True)]
        else:
            outcome, public = outcome_from_counts(job.status, counts or {}), None
        requests = [] if job.status in TERMINAL_STATES else [
            name for name, asked in (("pause", job.pause_requested), ("stop", job.stop_requested),
                                     ("cancel", job.cancel_requested)) if asked]
        return cls(**data, progress=round(progress, 3), outcome=outcome, requests=requests,
                   steps=public)


class JobCreated(BaseModel):
    id: str
    status: str


# Every field of a trace row is public (API keys never reach it), so the row is its own view.
TraceRow = ModelCall


class PromptPublic(BaseModel):
    id: int
    job_id: str
    step_index: int
    kind: str
    question: str
    part: dict | None
    frame_sha256: str | None
    choices: list[str]
    status: str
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
