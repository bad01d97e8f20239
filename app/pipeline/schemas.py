"""Typed outputs of the pipeline's modules; field names follow the paper and are part of the API."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field


class Plan(BaseModel):
    """Module 2 (goal): what the drawing shows and the ordered disassembly steps."""

    title: str
    components: list[str]
    colors: list[str]
    pre_disassembly_checklist: list[str] = Field(default_factory=list)
    disassembly_steps: list[str]
    safety_notes: list[str] = Field(default_factory=list)


class Entity(BaseModel):
    """Module 4 (entity): the one physical object a step acts on."""

    name: str
    color: str | None = None
    type: str | None = None
    action: str | None = None


class Keypoint(BaseModel):
    """Module 5 (perception): where to grip the object in the camera image, in pixels."""

    point_2d: tuple[float, float]
    label: str
    bbox_2d: tuple[float, float, float, float] | None = None
    # False when the model says the object is not in the image (presence judged by perception).
    visible: bool | None = None


class Grasp(BaseModel):
    """Where parallel jaws take a part: the line they close along (its angle about the base
    frame's z axis, radians), the part's width across them and the fingertips' height (base
    frame, metres); the centre is the action's move_from (x, y)."""

    yaw: float
    width: float = Field(gt=0.0)
    z: float


class Action(BaseModel):
    """Module 7 (action): one primitive, with positions in the robot base frame (metres), and
    the tool it uses: the cup (the default, as before tools existed) or the jaws at `grasp`."""

    type: Literal["pick_and_place", "drag"]
    object_id: str
    move_from: tuple[float, float, float]
    move_to: tuple[float, float, float]
    description: str
    tool: Literal["suction", "parallel_jaw"] = "suction"
    grasp: Grasp | None = None


class PipelineOptions(BaseModel):
    """How many model calls a step makes (job option `pipeline`): two by default (perception
    and action); the paper's four with {"entities": "per_step", "presence": "matching"}.

    entities: "plan" (the default) reads the step's part off the decoded plan (its components
    carry name and colour) and asks the entity module only when a step names none; "per_step"
    asks it every step. presence: "perception" (the default) lets the perception answer (and
    the image) say whether the part is in view; "matching" asks the matching module first.
    memory: true (the default) recalls past steps of the robot on the same part (a grip that
    worked is tried first) and keeps each finished step as an experience; false reads and
    writes nothing, for comparisons.
    rehearse: true checks each pick against a belief of what rests on what, built from the
    camera (app/pipeline/belief.py), before the arm moves; a part with another resting on it
    waits until the step that removes that one has run. False (the default): as before.
    reconcile: "amend" (the default) compares the plan with the camera before the first step
    and after each one (app/pipeline/reconcile.py) and adds a step for each extra part of a
    planned colour it sees, and after the last step looks once more: what is left makes
    more steps or a partial success; "off" runs the plan as decoded (the paper's loop).
    lookahead: "auto" (the default) asks the action module for the point the offline locator
    predicts while a remote perception model is asked, and uses that answer when perception's
    checked point is the same (app/pipeline/lookahead.py); "on" also with symbolic models,
    "off" never.
    """

    model_config = ConfigDict(extra="forbid")

    entities: Literal["per_step", "plan"] = "plan"
    presence: Literal["matching", "perception"] = "perception"
    memory: bool = True
    rehearse: bool = False
    reconcile: Literal["amend", "off"] = "amend"
    lookahead: Literal["auto", "on", "off"] = "auto"


class Matching(BaseModel):
    """Module 6 (matching): which of the plan's remaining parts the camera can see."""

    present: list[str]
    missing: list[str]
