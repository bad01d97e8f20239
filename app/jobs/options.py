"""The JSON objects a job submission carries in its form fields, as pydantic models.

A multipart form field is a string, so `placement`, `models`, `scene_options` and `pipeline`
(`app.pipeline.schemas.PipelineOptions`) each hold one JSON object. `parse_form_json` reads
one into its model and refuses anything else with a 422 naming the path of each problem
("scene_options.disturb.dx: Input should be less than or equal to 0.2"); `form_json_schema`
is what the OpenAPI document shows on the form field. A job row keeps the options as a plain
dict (`as_row`); `SceneOptions.of(job)` reads them back as the model.
"""

from __future__ import annotations

import json
from typing import Annotated, Any, TypeVar

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    WithJsonSchema,
    create_model,
    field_validator,
    model_validator,
)
from pydantic_core import ErrorDetails

from app.errors import BadInput
from app.pipeline.loop import MODULES
from app.sim.realism import KNOBS, LEVELS, MAX_SEED, parse_realism
from app.store.tables import Job

M = TypeVar("M", bound=BaseModel)
MAX_FIELD_CHARS = 100_000  # a JSON form field longer than this is not a real request
MAX_BUMP_M = 0.2  # how far `disturb` may move the product: it must stay on the table


class FormJson(BaseModel):
    """A form field's JSON object: unknown keys are refused, and values must have the JSON
    type declared (strict: "0.1" is not a number, true is not 1)."""

    model_config = ConfigDict(extra="forbid", strict=True)

    @model_validator(mode="before")
    @classmethod
    def _name_known_keys(cls, value: Any) -> Any:
        # pydantic's own message names only the stranger; a person wants the right names too.
        if isinstance(value, dict):
            unknown = sorted(set(value) - set(cls.model_fields))
            if unknown:
                raise ValueError(f"unknown keys {unknown}; known: {', '.join(cls.model_fields)}")
        return value


class Placement(FormJson):
    """Where the product stands: an offset from its default spot on the table (m) and a turn
    about the vertical (rad)."""

    x: float = Field(0.0, ge=-0.3, le=0.3, description="m")
    y: float = Field(0.0, ge=-0.3, le=0.3, description="m")
    z: float = Field(0.0, ge=0.0, le=0.3, description="m, above the table")
    yaw: float = Field(0.0, allow_inf_nan=False, description="rad")


def _names_a_part(text: str) -> str:
    if not text.strip():
        raise ValueError('is blank; name a part by its type, name or id, e.g. "cell"')
    return text


PartName = Annotated[str, AfterValidator(_names_a_part)]


class Disturb(FormJson):
    """A bump: once step `after_step` has succeeded the product moves by (dx, dy) m, as a
    person knocking it would (tests continuous sensing)."""

    after_step: int = Field(0, ge=0, description="step index")
    dx: float = Field(0.0, ge=-MAX_BUMP_M, le=MAX_BUMP_M, description="m")
    dy: float = Field(0.0, ge=-MAX_BUMP_M, le=MAX_BUMP_M, description="m")


class KnockOff(FormJson):
    """On step `step`'s first try the part comes off the cup `after_s` into the transit
    (tests step verification)."""

    step: int = Field(ge=0, description="step index")
    after_s: float = Field(0.3, ge=0.0, le=10.0, description="s into the transit")


class NoSeal(FormJson):
    """A part whose top centre cannot hold a suction cup (a hole or a raised label there):
    the simulated cup leaks when its centre lands within `radius` m of the part's top-face
    centre, and the pick fails grip_failed. Perception is not told."""

    part: PartName = Field(description='the part, by type, name or id, e.g. "lid"')
    radius: float = Field(0.03, gt=0.0, le=0.1, description="m around the top-face centre")


class Cover(FormJson):
    """A part that hides what lies under it: it gets side walls (a skirt, one rigid body with
    it, its colour) down to what its supports stand on, so the work camera sees nothing under
    it until it is lifted (tests acting on unseen parts). Perception is not told."""

    part: PartName = Field(description='the part, by type, name or id, e.g. "lid"')


def _realism_schema() -> dict[str, Any]:
    """scene_options.realism as JSON schema, from app.sim.realism's levels and knobs (which
    validate it; this only documents it)."""
    knobs = {name: {"type": "boolean", "description": k.what} if k.limit is None else
             {"type": "number", "minimum": 0, "maximum": k.limit, "description": k.what}
             for name, k in KNOBS.items()}
    return {"type": "object", "required": ["level"], "additionalProperties": False,
            "description": "a randomised, seeded cell; each knob given overrides its level's "
                           "value",
            "properties": {"level": {"enum": list(LEVELS)},
                           "seed": {"type": "integer", "minimum": 0, "maximum": MAX_SEED,
                                    "default": 0},
                           **knobs}}


class SceneOptions(FormJson):
    """The simulated world of a job: a bump (`disturb`), parts left out (`missing`), a part
    lost in transit (`knock_off`), a part whose top centre will not hold the cup (`no_seal`),
    a part that hides what lies under it (`cover`) and a randomised camera and cell
    (`realism`, see app.sim.realism.KNOBS)."""

    disturb: Disturb | None = None
    missing: list[PartName] | None = Field(
        None, max_length=20, description='parts the product starts without (by part type, '
                                         'name or id, e.g. ["cell"]), so the robot has to ask '
                                         'a person (tests the human in the loop)')
    knock_off: KnockOff | None = None
    no_seal: NoSeal | None = None
    cover: Cover | None = None
    realism: Annotated[dict[str, Any], WithJsonSchema(_realism_schema())] | None = None

    @field_validator("realism", mode="before")
    @classmethod
    def _realism(cls, value: Any) -> Any:
        """Checked and normalised by app.sim.realism, the one validator of the knobs."""
        return None if value is None else parse_realism(value)

    @classmethod
    def of(cls, job: Job) -> SceneOptions:
        """The options a stored job was submitted with (none: every field empty)."""
        return cls.model_validate(job.scene_options or {})


def _model_id(text: str) -> str:
    if not text.strip():
        raise ValueError('is blank; give a model id such as "ollama:qwen2.5vl:7b"')
    return text


# One model id per module, each optional; "default" sets every module the request leaves out.
ModelChoice = create_model(
    "ModelChoice", __base__=FormJson,
    __doc__='The model id per module ("provider:model"); "default" for the modules not named.',
    **{name: (Annotated[str, AfterValidator(_model_id)] | None, None)
       for name in (*MODULES, "default")})  # type: ignore[call-overload]


def json_object(raw: str, field: str) -> dict[str, Any]:
    """A form field's JSON object; BadInput (422) for anything else, however malformed."""
    if len(raw) > MAX_FIELD_CHARS:
        raise BadInput(f"{field} is longer than {MAX_FIELD_CHARS} characters")
    try:
        value = json.loads(raw)
    except json.JSONDecodeError as exc:
        raise BadInput(f"{field} is not valid JSON: {exc.msg}") from exc
    except RecursionError:  # e.g. 100 000 nested brackets
        raise BadInput(f"{field} is nested too deeply") from None
    if not isinstance(value, dict):
        raise BadInput(f"{field} must be a JSON object")
    return value


def parse_form_json(raw: str | dict | None, field: str, model: type[M]) -> M | None:
    """The form field's JSON object (or an already decoded dict) as `model`; None when the
    field is empty. BadInput (422) names the path of every problem."""
    if not raw:
        return None
    value = json_object(raw, field) if isinstance(raw, str) else raw
    try:
        return model.model_validate(value)
    except ValidationError as exc:
        raise BadInput("; ".join(_problem(field, e) for e in exc.errors())) from None


def _problem(field: str, error: ErrorDetails) -> str:
    """One pydantic error as '<field>.<path>: <what is wrong>'."""
    path = ".".join([field, *map(str, error["loc"])])
    if error["type"] != "value_error":
        return f"{path}: {error['msg']}"
    message = str(error.get("ctx", {}).get("error", error["msg"]))
    # app.sim.realism's sentences name their path already ("scene_options.realism.seed ...").
    return message if message.startswith(path) else f"{path}: {message}"


def as_row(options: BaseModel | None) -> dict[str, Any] | None:
    """The options as a job row stores them: plain JSON, without the fields not given."""
    return None if options is None else options.model_dump(exclude_none=True)


def _inline_refs(schema: Any, defs: dict[str, Any]) -> Any:
    """`schema` with each `$ref` replaced by its definition: a form field's schema sits inside
    the OpenAPI document, where pydantic's '#/$defs/...' would point nowhere."""
    if isinstance(schema, list):
        return [_inline_refs(item, defs) for item in schema]
    if not isinstance(schema, dict):
        return schema
    if "$ref" in schema:
        return _inline_refs(defs[schema["$ref"].rsplit("/", 1)[-1]], defs)
    return {k: _inline_refs(v, defs) for k, v in schema.items() if k != "$defs"}


def form_json_schema(model: type[BaseModel]) -> dict[str, Any]:
    """What the OpenAPI document says of a form field holding `model` as JSON: a string whose
    content is JSON (`contentMediaType`) of the model's schema (`contentSchema`)."""
    schema = model.model_json_schema()
    return {"contentMediaType": "application/json",
            "contentSchema": _inline_refs(schema, schema.get("$defs", {}))}
