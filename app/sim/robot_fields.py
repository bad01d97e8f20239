"""The fields of a robot template that are models of their own: a pose, a joint or link
reference, the tool frame and the placement envelope."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator


class Pose(BaseModel):
    """A pose as translation (metres) and roll-pitch-yaw (radians, fixed axes x, y, z)."""

    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def rotation(self) -> np.ndarray:
        """The 3x3 rotation matrix R = Rz(yaw) Ry(pitch) Rx(roll), as pybullet uses."""
        r, p, y = self.rpy
        cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                                  math.cos(y), math.sin(y))
        return np.array([
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ])


# A joint or link of the URDF: its name (what the URDF says) or, in older templates, its
# pybullet index. A string of digits (a JSON object's key) is an index.
JointRef = int | str


def joint_ref(value: object) -> object:
    """A reference as given, a string of digits read as an index."""
    if isinstance(value, str) and value.strip().lstrip("-").isdigit():
        return int(value)
    return value


class ToolFrame(BaseModel):
    """The vacuum cup on the arm, without editing the URDF: the link it is mounted on, where
    its frame stands in that link's frame (its z axis is the cup's axis, pointing out), its
    length, and the links of the arm's own end effector whose geometry goes (a gripper the cup
    replaces) or stays."""

    model_config = ConfigDict(extra="forbid")

    mount: JointRef | None = None  # default: tool_link
    # "suggested": derived from the URDF (app/sim/tool_suggest.py): the rpy that turns the cup
    # out of the arm, the xyz that mounts it just past the hand.
    xyz: tuple[float, float, float] | Literal["suggested"] = (0.0, 0.0, 0.0)  # m, mount frame
    rpy: tuple[float, float, float] | Literal["suggested"] = (0.0, 0.0, 0.0)  # rad, fixed axes
    length: float | None = Field(None, gt=0.0)  # the cup's length; default tool_offset or 0.05
    # Links whose visual and collision geometry is removed (their joints become fixed):
    # names or indices, or "below_mount" for every link under the mount link.
    drop: list[JointRef] | Literal["below_mount"] = Field(default_factory=list)
    keep: list[JointRef] = Field(default_factory=list)  # exceptions to drop

    @field_validator("mount", mode="before")
    @classmethod
    def _mount_ref(cls, value: object) -> object:
        return joint_ref(value)

    @field_validator("drop", "keep", mode="before")
    @classmethod
    def _link_refs(cls, value: object) -> object:
        return [joint_ref(v) for v in value] if isinstance(value, list) else value

    def moves_the_frame(self) -> bool:
        """Whether the tool frame differs from the mount link's (or may, once derived), or
        geometry is dropped."""
        return self.derives() or any(self.xyz) or any(self.rpy) or bool(self.drop)

    def derives(self) -> bool:
        """Whether part of the frame is to be derived from the URDF."""
        return "suggested" in (self.xyz, self.rpy)


class Envelope(BaseModel):
    """The placements a robot is proved for: ranges of the job's placement (x, y, z in metres,
    yaw in radians) whose corners the dry run picks at; a job outside them is refused."""

    model_config = ConfigDict(extra="forbid")

    x: tuple[float, float] = (-0.1, 0.1)
    y: tuple[float, float] = (-0.1, 0.0)
    z: tuple[float, float] = (0.0, 0.2)
    yaw: tuple[float, float] = (0.0, 0.0)

    @model_validator(mode="after")
    def _ordered(self) -> Envelope:
        for axis in ("x", "y", "z", "yaw"):
            lo, hi = getattr(self, axis)
            if lo > hi:
                raise ValueError(f"envelope {axis}: {lo} is above {hi}")
        return self

    def corners(self) -> list[dict[str, float]]:
        """Every corner (a range of zero width counts once); yaw only when it varies."""
        out = []
        yaws = sorted(set(self.yaw))
        for x in sorted(set(self.x)):
            for y in sorted(set(self.y)):
                for z in sorted(set(self.z)):
                    for yaw in yaws:
                        corner = {"x": x, "y": y, "z": z}
                        if yaw != 0.0 or len(yaws) > 1:
                            corner["yaw"] = yaw
                        out.append(corner)
        return out

    def outside(self, placement: dict[str, float]) -> list[str]:
        """What of `placement` lies outside, in words; empty when it is inside."""
        out = []
        for axis in ("x", "y", "z", "yaw"):
            value, (lo, hi) = float(placement.get(axis, 0.0)), getattr(self, axis)
            if not lo - 1e-9 <= value <= hi + 1e-9:
                out.append(f"{axis} = {value:g} is outside {lo:g}..{hi:g}")
        return out


# The envelopes a template that declares none is proved for: the corners of the paper's
# placement grid, or for a robot with a small cell of its own a 10 x 3 x 3 cm box.
STANDARD_ENVELOPE = Envelope()
SMALL_ENVELOPE = Envelope(x=(-0.05, 0.05), y=(-0.03, 0.0), z=(0.0, 0.03))
