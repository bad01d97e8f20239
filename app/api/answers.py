"""Typed answers of the routes that describe the service rather than a job: health, models,
scenes and robots. Each is the shape the route already answered; the OpenAPI document now
says so. Reports whose shape belongs to another layer (a dry run's, a template's) stay
objects, described where they are made."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict


class WorkerPublic(BaseModel):
    """A live worker of this store, on any host, by its heartbeat."""

    id: str
    host: str
    pid: int
    job_id: str | None
    jobs_done: int
    beat_age_s: float  # by the store's clock
    started_at: float


class UploadLimits(BaseModel):
    """What a drawing upload may be, so a client checks it before sending."""

    max_upload_bytes: int
    max_image_pixels: int
    media_types: list[str]
    placement: dict[str, list[float]]  # axis -> [lowest, highest], metres


class Health(BaseModel):
    """`status` and `auth` for everyone; the rest with a key (or while the service is open)."""

    status: Literal["ok"]
    auth: Literal["keys", "open"]
    database: str | None = None  # the URL, a password masked
    backend: str | None = None
    workers: list[WorkerPublic] | None = None
    local_worker_pids: list[int] | None = None
    worker_restarts: int | None = None
    jobs: dict[str, int] | None = None  # status -> count
    limits: UploadLimits | None = None


class ModelEntry(BaseModel):
    """A model id this server knows: its provider, endpoint, options and reachability."""

    model_config = ConfigDict(extra="allow")

    id: str
    provider: str
    endpoint: str | None
    options: dict[str, Any]
    error: str | None = None  # why the id cannot be used
    reachable: bool
    served: bool | None = None  # whether the endpoint lists the model (None: not asked)


class EndpointProbe(BaseModel):
    """One model server's probe."""

    model_config = ConfigDict(extra="allow")

    provider: str
    url: str
    reachable: bool
    models: list[str]
    error: str | None
    latency_ms: float


class ModelsPublic(BaseModel):
    """Defaults per module, the configured model ids and each endpoint's probe."""

    default_model: str
    defaults: dict[str, str]  # module -> model id
    models: list[ModelEntry]
    endpoints: list[EndpointProbe]


class GroundTruth(BaseModel):
    """What a perfect decode of the product's drawing gives."""

    components: list[str]
    colors: list[str]
    order: list[str]


class ScenePublic(BaseModel):
    """A product: its parts, base and ground-truth removal order."""

    name: str
    title: str
    task: str
    builtin: bool
    parts: list[dict[str, Any]]  # app.sim.products.PartSpec, as stored
    base: str
    order: list[str]
    ground_truth: GroundTruth


class RobotSummary(BaseModel):
    """A robot template, summarised for the list."""

    name: str
    urdf: str
    primitives: list[str]
    reach: float | None  # None: left to the URDF, and the URDF cannot be read now
    card: str | None
    # The placements and products a job with this robot must keep to (an uploaded robot's
    # are those its dry run proved); None: not held to any.
    envelope: dict[str, Any] | None = None
    products: list[str] | None = None
    # The tool it wears and what that can hold (app/sim/robot_tools.py).
    tool: dict[str, Any] | None = None


class RobotReport(BaseModel):
    """A robot's dry run: the report (app/sim/validate.py), its template and what each
    template field means."""

    name: str
    validation: dict[str, Any]
    template: dict[str, Any]
    fields: dict[str, str]


class RobotUploaded(RobotReport):
    """An upload's answer: the dry run's report, and whether the robot was stored."""

    stored: bool
