"""What the API returns (public views of the store's rows)."""

from __future__ import annotations

from pydantic import BaseModel

from app.store.tables import HumanPrompt, Job, ModelCall, Step


class StepPublic(BaseModel):
    index: int
    text: str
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
    def of(cls, step: Step) -> StepPublic:
        data = step.model_dump(exclude={"id", "job_id"})
        return cls(**data, component=(step.entity or {}).get("name"))


class JobPublic(BaseModel):
    id: str
    status: str
    task: str
    robot: str
    scene: str
    placement: dict | None
    scene_options: dict | None = None
    models: dict | None
    cad_sha256: str
    plan: dict | None
    steps_planned: int
    steps_done: int
    progress: float
    reason: str | None
    error: str | None
    result: dict | None
    attempts: int
    sim_time: float
    created_at: float
    started_at: float | None
    finished_at: float | None
    steps: list[StepPublic] | None = None

    @classmethod
    def of(cls, job: Job, steps: list[Step] | None = None) -> JobPublic:
        data = job.model_dump(exclude={"lease_owner", "lease_expires_at", "cell_state",
                                       "pause_requested", "stop_requested",
                                       "cancel_requested", "updated_at"})
        progress = job.steps_done / job.steps_planned if job.steps_planned else 0.0
        return cls(**data, progress=round(progress, 3),
                   steps=[StepPublic.of(s) for s in steps] if steps is not None else None)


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
