"""The tables. Times are Unix seconds (float); JSON columns hold pydantic dumps."""

from __future__ import annotations

from typing import Any, Literal, get_args

from sqlalchemy import JSON, Column, Index, LargeBinary, UniqueConstraint
from sqlmodel import Field, SQLModel

# The statuses, defined once: the columns hold these strings, the API's schemas declare them
# (so the OpenAPI document lists them) and a test checks that the code writes no other.
JobStatus = Literal["queued", "running", "paused", "succeeded", "failed", "cancelled"]
# A step is not_run once its job ended without running it (cancelled, failed), and cancelled
# when its job was cancelled while the step was under way (running, stopped, waiting).
StepStatus = Literal["pending", "running", "waiting", "stopped", "succeeded", "failed",
                     "skipped", "cancelled", "not_run"]
PromptStatus = Literal["open", "answered", "expired"]
JOB_STATES: tuple[str, ...] = get_args(JobStatus)
STEP_STATES: tuple[str, ...] = get_args(StepStatus)
PROMPT_STATES: tuple[str, ...] = get_args(PromptStatus)
TERMINAL_STATES = ("succeeded", "failed", "cancelled")


def _json(**kw: Any) -> Any:
    return Field(default=None, sa_column=Column(JSON, **kw))


class JobBase(SQLModel):
    """A job's inputs, state and outcome: what the API shows of it (app/api/schemas.py)."""

    id: str = Field(primary_key=True)
    status: str = Field(default="queued", index=True)  # a JobStatus
    task: str
    robot: str
    scene: str
    placement: dict | None = _json()
    scene_options: dict | None = _json()  # e.g. {"disturb": {"after_step": 0, "dx": 0.05}}
    models: dict | None = _json()  # module -> model id actually used
    pipeline: dict | None = _json()  # PipelineOptions: fewer model calls per step, if chosen
    cad_sha256: str = Field(foreign_key="blob.sha256")
    plan: dict | None = _json()  # the goal module's output, once decoded
    result: dict | None = _json()  # metrics and per-part distances
    reason: str | None = None  # machine-readable failure or pause reason
    error: str | None = None  # human-readable message
    steps_planned: int = 0
    steps_done: int = 0
    created_at: float
    started_at: float | None = None
    finished_at: float | None = None
    attempts: int = 0  # how many times a worker has claimed it
    sim_time: float = 0.0
    submitted_by: str | None = Field(default=None, index=True)  # API key name; None when open
    # What the job was accepted despite, in words: a placement outside the envelope its robot
    # proved, submitted with outside_envelope=accept. None: nothing.
    warnings: list | None = _json()


class Job(JobBase, table=True):
    """One disassembly job, with what only the store and its workers read: the lease, the
    requests not acted on yet and the cell's snapshot."""

    updated_at: float
    lease_owner: str | None = None
    lease_expires_at: float | None = None
    cancel_requested: bool = False
    pause_requested: bool = False
    stop_requested: bool = False  # safety stop: halt motion at the next control tick
    stop_requested_at: float | None = None  # when the last safety stop was asked for
    cell_state: dict | None = _json()  # cell snapshot after the last finished step


class StepBase(SQLModel):
    """One step of a job's plan and what the loop did for it, as the API shows it."""

    index: int
    text: str
    status: str = "pending"  # a StepStatus
    entity: dict | None = _json()
    keypoint: dict | None = _json()  # Keypoint from perception, plus the refined point
    point_3d: list | None = _json()  # robot base frame, metres
    action: dict | None = _json()
    outcome: dict | None = _json()  # ActionResult: segments, sim time
    verification: list | None = _json()  # per attempt: left its place? arrived? the numbers
    reason: str | None = None
    error: str | None = None
    frame_sha256: str | None = None
    knowledge: list | None = _json()  # retrieved chunks: chunk_id, doc_id, title, score
    started_at: float | None = None
    finished_at: float | None = None


class Step(StepBase, table=True):
    """A step's row: the step and the job it belongs to."""

    __table_args__ = (UniqueConstraint("job_id", "index"),)

    id: int | None = Field(default=None, primary_key=True)
    job_id: str = Field(foreign_key="job.id", index=True)


class ModelCallBase(SQLModel):
    """One attempt of one module call, symbolic or neural: every field of a trace record is
    public (API keys never reach it)."""

    job_id: str | None = Field(default=None, foreign_key="job.id", index=True)
    step_index: int | None = None  # None for job-level calls (goal)
    module: str
    provider: str
    model: str
    template: str
    template_version: str
    prompt: str
    image_hashes: list | None = _json()
    # The model options in force (ACTFLEX_MODEL_OPTIONS, non-default entries only): coords,
    # image size, temperature, seed... what a reader needs to reproduce the call.
    options: dict | None = _json()
    raw_response: str | None = None
    parsed: dict | None = _json()
    validation_errors: list | None = _json()
    # What was mended in the answer before it was checked (prose, broken JSON, a list around
    # the object, quoted numbers), one sentence each; None when it was read as it came.
    repairs: list | None = _json()
    ok: bool = False
    latency_ms: float = 0.0
    tokens_in: int | None = None
    tokens_out: int | None = None
    # What the server said of its answer (revision 0004): why it stopped ("stop", "length":
    # cut at max_tokens), the model it ran (an alias resolved, a version pinned), the input
    # tokens it had cached, and the price of the tokens (ACTFLEX_MODEL_PRICES) at the time.
    finish_reason: str | None = None
    response_model: str | None = None
    tokens_cached: int | None = None
    cost: float | None = None
    attempt: int = 1
    # Fencing: the job's claim (Job.attempts) whose worker made the call, and whether a later
    # claim redid its step (a dead worker's rows stay readable; replay skips them).
    claim: int | None = None
    superseded: bool = False
    created_at: float


class ModelCall(ModelCallBase, table=True):
    """The trace row."""

    id: int | None = Field(default=None, primary_key=True)


class Event(SQLModel, table=True):
    """An append-only log entry of a job; `seq` counts from 1 per job."""

    __table_args__ = (UniqueConstraint("job_id", "seq"), Index("ix_event_job_seq", "job_id", "seq"))

    id: int | None = Field(default=None, primary_key=True)
    job_id: str = Field(foreign_key="job.id")
    seq: int
    type: str
    data: dict | None = _json()
    created_at: float


class Product(SQLModel, table=True):
    """A product spec uploaded through POST /api/scenes (the built-in ones live in code)."""

    name: str = Field(primary_key=True)
    spec: dict = Field(sa_column=Column(JSON, nullable=False))
    created_at: float


class Blob(SQLModel, table=True):
    """A content-addressed image: uploads and camera frames."""

    sha256: str = Field(primary_key=True)
    media_type: str
    size: int
    data: bytes = Field(sa_column=Column(LargeBinary, nullable=False))
    created_at: float


class SceneFrame(SQLModel, table=True):
    """One recorded cell state for the 3D view: arm joints and part poses at a sim time.

    `seq` counts from 1 per job; `step_index` is None for the frames before the first step.
    """

    __table_args__ = (UniqueConstraint("job_id", "seq"),
                      Index("ix_sceneframe_job_seq", "job_id", "seq"))

    id: int | None = Field(default=None, primary_key=True)
    job_id: str = Field(foreign_key="job.id")
    step_index: int | None = None
    seq: int
    sim_time: float
    data: dict | None = _json()  # {"joints": [...], "parts": {id: {"pos", "quat"}}}


class KnowledgeDoc(SQLModel, table=True):
    """A document in the knowledge library: a wiki-how, a regulation, a shop-floor rule."""

    id: int | None = Field(default=None, primary_key=True)
    title: str
    tags: list | None = _json()
    format: str = "markdown"  # markdown or text
    text: str
    created_at: float


class KnowledgeChunk(SQLModel, table=True):
    """A retrievable piece of a document; its text is indexed in the FTS5 table `chunk_fts`."""

    id: int | None = Field(default=None, primary_key=True)
    doc_id: int = Field(foreign_key="knowledgedoc.id", index=True)
    seq: int
    text: str


class HumanPrompt(SQLModel, table=True):
    """A question the robot asks a person; the job waits paused, holding no worker."""

    id: int | None = Field(default=None, primary_key=True)
    job_id: str = Field(foreign_key="job.id", index=True)
    step_index: int
    kind: str  # missing_part
    question: str
    part: dict | None = _json()  # the entity the step needs
    frame_sha256: str | None = None
    choices: list | None = _json()
    status: str = "open"  # a PromptStatus
    answer: dict | None = _json()  # {"choice": ..., "simulate": ...}
    applied: bool = False  # the worker has acted on the answer
    created_at: float
    expires_at: float
    answered_at: float | None = None


class ApiKey(SQLModel, table=True):
    """A credential for the API: only the SHA-256 of the key is kept, never the key."""

    name: str = Field(primary_key=True)
    role: str  # operator or admin
    key_hash: str = Field(index=True, unique=True)
    prefix: str  # the key's first characters, so a person can tell keys apart in a list
    created_at: float
    revoked_at: float | None = None


class WorkerBeat(SQLModel, table=True):
    """A worker process on any host that polls this store: its last heartbeat and job."""

    id: str = Field(primary_key=True)  # host:pid:random, also the lease owner of its jobs
    host: str
    pid: int
    started_at: float
    beat_at: float = Field(index=True)
    job_id: str | None = None  # the job it runs now
    jobs_done: int = 0


class RobotTemplate(SQLModel, table=True):
    """A robot template uploaded through POST /api/robots (the built-in ones are files in
    robot_templates/). Its URDF and the files the URDF refers to are blobs, so a worker on
    another host loads the robot from the store alone."""

    name: str = Field(primary_key=True)
    template: str  # the template's YAML, its `urdf` naming the uploaded file when there is one
    urdf_sha256: str | None = Field(default=None, foreign_key="blob.sha256")
    files: dict | None = _json()  # path relative to the URDF -> blob sha256 (meshes)
    created_at: float


class Experience(SQLModel, table=True):
    """One experience of episodic memory: what happened at one finished step of a job, kept
    for later jobs of the same robot on the same part (app/store/memory.py)."""

    id: int | None = Field(default=None, primary_key=True)
    job_id: str = Field(index=True)  # the job it came from (kept when that job is gone)
    step_index: int
    robot: str = Field(index=True)
    # The product's signature: the decoded plan's distinct "colour name" components, sorted
    # (app/pipeline/memory.py), and the same words joined, for text search.
    signature: list = Field(sa_column=Column(JSON, nullable=False))
    product: str
    part_name: str = Field(index=True)
    part_color: str | None = None
    part_type: str | None = None
    step_text: str
    status: str  # how the step ended: succeeded, failed, skipped
    reason: str | None = None
    # The grip that sealed, relative to the top face's centre: [along its longer axis,
    # across it] as fractions of its half-sizes, and the same in metres. None: none sealed.
    grip_offset: list | None = _json()
    grip_offset_m: list | None = _json()
    failed_grips: list | None = _json()  # each grip that did not seal: point, offset, reason
    answer: str | None = None  # what a person answered about the step (skip, placed, ...)
    created_at: float = Field(index=True)
