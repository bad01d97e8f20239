"""The end effectors a robot template declares (`tools:`): a vacuum cup (`suction`) and/or a
parallel-jaw gripper (`parallel_jaw`) whose fingers are joints of the arm's URDF or of a
gripper URDF of its own (`parallel_jaw.urdf`).

A template without `tools` wears the cup alone, as every template did before. A template with
both tools needs a `changer`: a tool stand on the table where the flange leaves one tool and
takes the other (app.sim.tool_changer); the jaws then come from a gripper URDF of their own,
since fingers of the arm's URDF cannot be taken off.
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
    # A gripper URDF of its own (robot_templates/urdf/), mounted on the tool link with its base
    # frame on the link's frame; the fingers are then its joints. None: the arm's URDF has them.
    urdf: str | None = None

    @field_validator("urdf")
    @classmethod
    def _library_name(cls, value: str | None) -> str | None:
        if value is not None and (value.startswith("/") or ".." in value.split("/")):
            raise ValueError("parallel_jaw.urdf names a file of the robot library "
                             "(robot_templates/urdf/), not a path")
        return value

    @field_validator("fingers", mode="before")
    @classmethod
    def _finger_refs(cls, value: object) -> object:
        return [joint_ref(v) for v in value] if isinstance(value, list) else value


class ToolChanger(BaseModel):
    """A tool stand on the table (its centre in the base frame) with a slot per tool; the tool
    on the flange when the cell is built; the seconds the changer's lock takes each way."""

    model_config = ConfigDict(extra="forbid")

    stand: tuple[float, float]
    worn: ToolKind = "suction"
    lock_time: float = Field(0.5, ge=0.0, le=10.0)


class Tools(BaseModel):
    """What a robot wears: the cup, the jaws, or both on a tool changer."""

    model_config = ConfigDict(extra="forbid")

    suction: Suction | None = None
    parallel_jaw: ParallelJaw | None = None
    changer: ToolChanger | None = None

    @model_validator(mode="after")
    def _tools_and_changer(self) -> Tools:
        kinds = self.kinds()
        if not kinds:
            raise ValueError("tools declares no tool: give suction or parallel_jaw")
        if len(kinds) > 1 and self.changer is None:
            raise ValueError("a robot with both tools needs a tool changer: give "
                             "tools.changer (the stand's place on the table)")
        if self.changer is not None:
            if len(kinds) == 1:
                raise ValueError("a tool changer needs two tools: give suction and "
                                 "parallel_jaw")
            assert self.parallel_jaw is not None
            if self.parallel_jaw.urdf is None:
                raise ValueError("on a tool changer the jaws are a gripper of their own: give "
                                 "parallel_jaw.urdf (fingers of the arm's URDF cannot come off)")
        return self

    def kinds(self) -> list[ToolKind]:
        """Every tool the robot can wear."""
        return [k for k in ("suction", "parallel_jaw") if getattr(self, k) is not None]

    def kind(self) -> ToolKind:
        """The tool the robot wears when its cell is built."""
        if self.changer is not None:
            return self.changer.worn
        return "parallel_jaw" if self.parallel_jaw is not None else "suction"


G = 9.81  # m/s^2


def what_it_holds(tools: Tools | None) -> dict[str, object]:
    """The tools and what each can hold, from their data (a static load: no margin for the
    arm's accelerations), for the robot list and the robots page."""
    kinds = ["suction"] if tools is None else tools.kinds()
    words = {"suction": _cup_holds, "parallel_jaw": _jaws_holds}
    holds = "; ".join((f"{kind}: " if len(kinds) > 1 else "") + words[kind](tools)
                      for kind in kinds)
    if tools is not None and tools.changer is not None:
        holds += f" (a tool changer swaps them at a stand, {tools.changer.worn} on at start)"
    return {"kind": "+".join(kinds), "holds": holds}


def _cup_holds(tools: Tools | None) -> str:
    cup = (tools.suction if tools is not None else None) or Suction()
    return (f"parts with a flat top at least {2 * cup.radius * 100:g} cm across, up to "
            f"{cup.force / G:.1f} kg")


def _jaws_holds(tools: Tools | None) -> str:
    assert tools is not None and tools.parallel_jaw is not None
    jaw = tools.parallel_jaw
    kg = 2 * jaw.grip_force * jaw.pad_friction / G  # two pads, each pressing grip_force
    return (f"parts up to {jaw.stroke * 100:g} cm across the jaws with room for "
            f"{jaw.finger_thickness * 100:g} cm fingers beside them, up to {kg:.1f} kg; not a "
            "flat part")


def check_fingers(tools: Tools | None, arm: list[JointRef], fixed: list[JointRef],
                  primitives: list[str]) -> None:
    """ValueError when a finger joint is also an arm joint or a fixed joint, or the jaws are
    given a primitive other than pick_and_place (without a cup to drag with)."""
    if tools is None or tools.parallel_jaw is None:
        return
    if set(primitives) - {"pick_and_place"} and tools.suction is None:
        raise ValueError("a robot with parallel jaws has one primitive, pick_and_place: the "
                         "jaws do not drag")
    fingers = tools.parallel_jaw.fingers
    if len(set(fingers)) != len(fingers):
        raise ValueError("parallel_jaw.fingers names a joint twice")
    for finger in fingers if tools.parallel_jaw.urdf is None else []:
        if finger in arm or finger in fixed:
            raise ValueError(f"finger joint {finger!r} is also an arm joint or a fixed joint; "
                             "the gripper drives its fingers itself")


def resolved_tools(tools: Tools | None, written: Any, loaded: Any) -> Tools | None:
    """The tools with finger joints as indices of the URDF pybullet loads: each finger looked
    up in the URDF as written (`written`, an app.sim.robot_urdf.UrdfInfo), by the name found
    there in the one loaded (`loaded`: the derived copy's, with a tool frame); BadInput when
    a finger is not a prismatic joint."""
    if tools is None or tools.parallel_jaw is None or tools.parallel_jaw.urdf is not None:
        return tools  # a gripper of its own names its fingers in its own URDF
    jaw = tools.parallel_jaw
    indices = [loaded.joint(written.joints[written.joint(f, "finger joint")].name,
                            "finger joint") for f in jaw.fingers]
    for ref, index in zip(jaw.fingers, indices, strict=True):
        if loaded.joints[index].kind != p.JOINT_PRISMATIC:
            raise BadInput(f"finger joint {ref!r} is not a prismatic joint")
    return tools.model_copy(update={"parallel_jaw": jaw.model_copy(update={
        "fingers": indices})})
