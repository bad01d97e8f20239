"""Typed outputs of the pipeline's modules; field names follow the paper and are part of the API."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field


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


class Action(BaseModel):
    """Module 7 (action): one primitive, with positions in the robot base frame (metres)."""

    type: Literal["pick_and_place", "drag"]
    object_id: str
    move_from: tuple[float, float, float]
    move_to: tuple[float, float, float]
    description: str


class Matching(BaseModel):
    """Module 6 (matching): which of the plan's remaining parts the camera can see."""

    present: list[str]
    missing: list[str]
