"""What a provider is asked and what it answers; the same for symbolic code and real models."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

Coords = Literal["pixels", "norm1000", "norm1"]
JsonMode = Literal["schema", "json_object", "text"]


class ModelOptions(BaseModel):
    """Per-model settings (ACTFLEX_MODEL_OPTIONS); unknown keys are refused to catch typos."""

    model_config = ConfigDict(extra="forbid")

    # How the model reports image coordinates: pixels of the image it was sent, or normalised
    # to 0-1000 or 0-1 of its width and height. Answers are mapped back to original pixels.
    coords: Coords = "pixels"
    # The order of a point's and a box's numbers in the model's answers: x first (most
    # models), or y first (some grounding models write [y, x] and [y1, x1, y2, x2]).
    point_order: Literal["xy", "yx"] = "xy"
    max_side: int | None = Field(default=None, ge=32)  # resize larger images before sending
    temperature: float | None = None
    seed: int | None = None
    max_tokens: int | None = Field(default=None, ge=1)
    # How the answer's JSON schema is sent: as a schema, as "some JSON", or only in the prompt.
    json_mode: JsonMode = "schema"
    base_url: str | None = None  # overrides the provider's endpoint for this model
    api_key_env: str | None = None  # name of the environment variable holding its API key
    deadline_s: float | None = Field(default=None, gt=0)  # overrides ACTFLEX_MODEL_DEADLINE_S
    read_timeout_s: float | None = Field(default=None, gt=0)
    extra_body: dict[str, Any] = Field(default_factory=dict)  # merged into the request body


class ModelPrice(BaseModel):
    """What a model's tokens cost, per million (ACTFLEX_MODEL_PRICES), in one currency of the
    operator's choice; cached input tokens cost `input` unless `cached_input` is given."""

    model_config = ConfigDict(extra="forbid")

    input: float = Field(ge=0)
    output: float = Field(ge=0)
    cached_input: float | None = Field(default=None, ge=0)

    def cost(self, tokens_in: int | None, tokens_out: int | None,
             tokens_cached: int | None = None) -> float | None:
        """The price of one call's tokens; None when the server counted none."""
        if tokens_in is None and tokens_out is None:
            return None
        cached = min(tokens_cached or 0, tokens_in or 0)
        cached_price = self.input if self.cached_input is None else self.cached_input
        total = ((tokens_in or 0) - cached) * self.input + cached * cached_price \
            + (tokens_out or 0) * self.output
        return round(total / 1e6, 9)


@dataclass
class ImageInput:
    """An image sent with a request: PNG bytes, their hash, and the pixels when at hand."""

    png: bytes  # the encoded image (PNG, or the JPEG a user uploaded)
    sha256: str
    rgb: np.ndarray | None = None  # (H, W, 3) uint8, spares symbolic code a decode
    # Per-pixel surface height above the table (m) for camera frames: symbolic perception uses
    # it to prefer the part on top; models see only the image.
    heights: np.ndarray | None = None


@dataclass
class ModuleRequest:
    """One module call: the rendered prompt, images, the answer's JSON schema and inputs."""

    module: str
    prompt: str
    images: list[ImageInput]
    schema: dict[str, Any]
    # The module's structured inputs. Symbolic implementations compute from these; neural
    # providers see them only through the rendered prompt.
    context: dict[str, Any] = field(default_factory=dict)
    options: ModelOptions = field(default_factory=ModelOptions)
    # Where the call sits in its job: replay looks answers up by (module, step, occurrence).
    step_index: int | None = None
    occurrence: int = 0


@dataclass
class ModuleResponse:
    """A provider's answer: raw text (JSON expected), token usage if known, and latency.

    `failed_attempts` holds HTTP attempts that failed before this answer came (e.g. a 500 that
    was retried), as {"error", "latency_ms", "body"}, so the trace shows them too.
    """

    text: str
    latency_ms: float
    tokens_in: int | None = None
    tokens_out: int | None = None
    # What the server says of its answer: why it stopped ("stop", "length" when max_tokens
    # cut it), the model it ran, and how many input tokens it served from its prompt cache.
    finish_reason: str | None = None
    response_model: str | None = None
    tokens_cached: int | None = None
    failed_attempts: list[dict[str, Any]] = field(default_factory=list)


ABILITIES = frozenset({"validate", "probe"})  # what a provider may declare beyond execute


class Provider(Protocol):
    """Something that answers module requests; `name` is the part before ':' in a model id.

    `abilities` declares which optional methods mean something: "validate" (validate_model
    refuses ids it cannot serve) and "probe" (base_url and probe describe a remote endpoint,
    for GET /api/models). BaseProvider gives the methods their do-nothing defaults."""

    name: str
    abilities: frozenset[str]

    def execute(self, request: ModuleRequest, model: str) -> ModuleResponse: ...

    def validate_model(self, model: str, options: ModelOptions) -> None: ...

    def base_url(self, options: ModelOptions) -> str | None: ...

    def probe(self, options: ModelOptions) -> list[str]: ...


class BaseProvider:
    """The optional part of a provider, doing nothing: subclass it and declare what you add."""

    name = ""
    abilities: frozenset[str] = frozenset()

    def validate_model(self, model: str, options: ModelOptions) -> None:
        """Every id is accepted."""

    def base_url(self, options: ModelOptions) -> str | None:
        """No endpoint: the provider answers in this process."""
        return None

    def probe(self, options: ModelOptions) -> list[str]:
        """No endpoint to ask what it serves."""
        return []


@dataclass(frozen=True)
class ProviderContext:
    """What a provider factory (an `actflex.providers` entry point) is given to build one.

    `settings` is the service's app.config.Settings; `transport` an httpx transport tests
    substitute; `recorded` the job id -> trace rows lookup the replay provider reads (None
    where no store is at hand). A factory returns None when it has nothing to offer here."""

    settings: Any
    transport: Any = None
    recorded: Any = None
