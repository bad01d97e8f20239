"""The end effectors a robot template declares (`tools:`): a vacuum cup (`suction`) or a
parallel-jaw gripper (`parallel_jaw`) whose fingers are joints of the URDF.

A template without `tools` wears the cup alone, as every template did before. A robot wears one
tool: with no tool changer in the cell, a template declaring both is refused.
"""

from __future__ import annotations

from typing import Any, Literal

import pybullet as p
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from app.errors import BadInput
from app.sim.robot_fields import JointRef, joint_ref

ToolKind = Literal["suction", "parallel_jaw"]
CUP_RADIUS = 0.015  # m: the cup every robot wore before templates declared tools
SUCTION_FORCE = 200.0  # N: holds every part of the products with margin


class Suction(BaseModel):
    """A vacuum cup along the tool frame's z axis: its radius, length and holding force."""

    model_config = ConfigDict(extra="forbid")

    radius: float = Field(CUP_RADIUS, gt=0.0, le=0.1)
    length: float | None = Field(None, gt=0.0)  # default: tool_offset (or tool.length)
    force: float = Field(SUCTION_FORCE, gt=0.0)


class ParallelJaw(BaseModel):
    """Two fingers closing across the tool frame's y axis, each a prismatic joint of the URDF
    that runs from its lower limit (closed) to its upper limit (open); the tool point is
    between the fingertips. Sizes in metres, the grip force in newtons per finger."""

    model_config = ConfigDict(extra="forbid")

    fingers: list[JointRef] = Field(min_length=1, max_length=2)
    stroke: float = Field(gt=0.0, le=0.5)  # the widest part the open jaws take
    finger_length: float = Field(gt=0.0)  # how far the fingers reach down past a part's top
    finger_width: float = Field(gt=0.0)  # along the jaws (the tool frame's x axis)
    finger_thickness: float = Field(gt=0.0)  # across the jaws (y), beside the part
    grip_force: float = Field(gt=0.0)  # the finger motors' force limit while closing
    pad_friction: float = Field(1.0, gt=0.0, le=3.0)  # lateral friction of the finger pads
    speed: float = Field(0.1, gt=0.0)  # m/s each finger moves at most

    @field_validator("fingers", mode="before")
    @classmethod
    def _finger_refs(cls, value: object) -> object:
        return [joint_ref(v) for v in value] if isinstance(value, list) else value


class Tools(BaseModel):
    """What a robot wears: the cup or the jaws (one of them; there is no tool changer)."""

    model_config = ConfigDict(extra="forbid")

    suction: Suction | None = None
    parallel_jaw: ParallelJaw | None = None

    @model_validator(mode="after")
    def _one_tool(self) -> Tools:
        worn = [k for k in ("suction", "parallel_jaw") if getattr(self, k) is not None]
        if not worn:
            raise ValueError("tools declares no tool: give suction or parallel_jaw")
        if len(worn) > 1:
            raise ValueError("a robot wears one tool: declare suction or parallel_jaw, not "
                             "both (the cell has no tool changer)")
        return self

    def kind(self) -> ToolKind:
        """The tool the robot wears."""
        return "parallel_jaw" if self.parallel_jaw is not None else "suction"


G = 9.81  # m/s^2


def what_it_holds(tools: Tools | None) -> dict[str, object]:
    """The tool and what it can hold, from its data (a static load: no margin for the arm's
    accelerations), for the robot list and the robots page."""
    if tools is None or tools.parallel_jaw is None:
        cup = (tools.suction if tools is not None else None) or Suction()
        return {"kind": "suction", "holds": (
            f"parts with a flat top at least {2 * cup.radius * 100:g} cm across, up to "
            f"{cup.force / G:.1f} kg")}
    jaw = tools.parallel_jaw
    kg = 2 * jaw.grip_force * jaw.pad_friction / G  # two pads, each pressing grip_force
    return {"kind": "parallel_jaw", "holds": (
        f"parts up to {jaw.stroke * 100:g} cm across the jaws with room for "
        f"{jaw.finger_thickness * 100:g} cm fingers beside them, up to {kg:.1f} kg; not a "
        "flat part")}


def check_fingers(tools: Tools | None, arm: list[JointRef], fixed: list[JointRef],
                  primitives: list[str]) -> None:
    """ValueError when a finger joint is also an arm joint or a fixed joint, or the jaws are
    given a primitive other than pick_and_place."""
    if tools is None or tools.parallel_jaw is None:
        return
    if set(primitives) - {"pick_and_place"}:
        raise ValueError("a robot with parallel jaws has one primitive, pick_and_place: the "
                         "jaws do not drag")
    fingers = tools.parallel_jaw.fingers
    if len(set(fingers)) != len(fingers):
        raise ValueError("parallel_jaw.fingers names a joint twice")
    for finger in fingers:
        if finger in arm or finger in fixed:
            raise ValueError(f"finger joint {finger!r} is also an arm joint or a fixed joint; "
                             "the gripper drives its fingers itself")


def resolved_tools(tools: Tools | None, written: Any, loaded: Any) -> Tools | None:
    """The tools with finger joints as indices of the URDF pybullet loads: each finger looked
    up in the URDF as written (`written`, an app.sim.robot_urdf.UrdfInfo), by the name found
    there in the one loaded (`loaded`: the derived copy's, with a tool frame); BadInput when
    a finger is not a prismatic joint."""
    if tools is None or tools.parallel_jaw is None:
        return tools
    jaw = tools.parallel_jaw
    indices = [loaded.joint(written.joints[written.joint(f, "finger joint")].name,
                            "finger joint") for f in jaw.fingers]
    for ref, index in zip(jaw.fingers, indices, strict=True):
        if loaded.joints[index].kind != p.JOINT_PRISMATIC:
            raise BadInput(f"finger joint {ref!r} is not a prismatic joint")
    return tools.model_copy(update={"parallel_jaw": jaw.model_copy(update={
        "fingers": indices})})
