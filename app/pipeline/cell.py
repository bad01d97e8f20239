"""The work-cell interface the pipeline drives; the simulator implements it, a robot driver could.

The pipeline owns this interface (it is the consumer), so `app.sim` imports it, never the reverse.
Nothing here gives access to ground truth: a frame is what a camera delivers, a description is
what an engineer would write on the cell's data sheet.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from app.errors import SafetyStop
from app.pipeline.schemas import Action


@dataclass
class Frame:
    """One RGB-D capture: colour, metric depth along the optical axis, and intrinsics."""

    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32, metres along the camera z axis; inf where nothing
    K: np.ndarray  # (3, 3) float64 pinhole intrinsics
    dist: np.ndarray = field(default_factory=lambda: np.zeros(5))  # OpenCV distortion coeffs


@dataclass
class JawInfo:
    """What a parallel-jaw gripper can hold, from its data sheet (metres): the widest part
    the open jaws take, and the fingers' length (how far they reach down past a part's top),
    width (along the jaws) and thickness (across them, beside the part)."""

    stroke: float
    finger_length: float
    finger_width: float
    finger_thickness: float

    def record(self) -> dict[str, float]:
        """The gripper as a prompt or the trace states it."""
        return {"stroke": self.stroke, "finger_length": self.finger_length,
                "finger_width": self.finger_width, "finger_thickness": self.finger_thickness}


@dataclass
class CellInfo:
    """Static facts about the cell that the pipeline may use."""

    robot: str
    robot_card: str  # plain-text morphology card, included in the action prompt
    primitives: list[str]
    marker_dictionary: str  # OpenCV ArUco dictionary name, e.g. "DICT_4X4_50"
    marker_id: int
    marker_length: float  # side of the black square, metres
    # Translation from the marker frame to the robot base frame (axes parallel):
    # p_base.xy = p_marker.xy + marker_to_base.xy. z is the tool height above the detected
    # surface at which the pick starts (paper Table 4); the descent then stops on contact.
    marker_to_base: tuple[float, float, float]
    deposit: tuple[float, float, float]  # robot base frame, metres
    reach: float  # metres from the base
    views: list[str] = field(default_factory=lambda: ["work"])  # "deposit" if it has that view
    # The table top in the base frame: its height and its corners (x, y), for the action rules
    # (nothing below the table, no drag off it). None/empty: not known, not checked.
    table_z: float | None = None
    table_xy: list[tuple[float, float]] = field(default_factory=list)
    # The tools the robot wears ("suction", "parallel_jaw"); the jaws' sizes when it has them.
    tools: list[str] = field(default_factory=lambda: ["suction"])
    jaw: JawInfo | None = None


@dataclass
class ActionResult:
    """What executing one action did; `reason` is a short code when `ok` is False."""

    ok: bool
    reason: str | None = None
    message: str = ""
    sim_time: float = 0.0  # simulated seconds the motion took
    segments: list[dict[str, Any]] = field(default_factory=list)  # per motion segment figures
    max_penetration_mm: float = 0.0  # deepest robot/cup contact with the scene while executing
    # A tool change made before the action (from, to, seconds), on a robot with a changer.
    tool_change: dict[str, Any] | None = None

    @property
    def stopped(self) -> bool:
        """Whether a safety stop halted the motion (the arm braked where it was)."""
        return self.reason == SafetyStop.reason

    def record(self, **extra: Any) -> dict[str, Any]:
        """The step's stored `outcome`: these fields and any `extra` ones."""
        changed = {} if self.tool_change is None else {"tool_change": self.tool_change}
        return {"ok": self.ok, "reason": self.reason, "message": self.message,
                "sim_time": self.sim_time, "segments": self.segments,
                "max_penetration_mm": self.max_penetration_mm, **changed, **extra}


@dataclass
class BelievedSolid:
    """A believed part as rehearsal builds it: a box over a base-frame footprint (a rectangle
    turned by `yaw` about z), from its bottom to its top (heights above the table, metres)."""

    name: str  # the part in words, for messages: "the blue lid"
    centre: tuple[float, float]
    half: tuple[float, float]
    yaw: float
    bottom_m: float
    top_m: float


@dataclass
class Prediction:
    """What a rehearsed action would do; `reason` is a short code when `ok` is False:
    unreachable, collision, lifts_another, off_deposit or wrong_part."""

    ok: bool
    reason: str | None = None
    message: str = ""
    segment: str | None = None  # the part of the motion the problem is in
    seconds: float = 0.0  # wall time the rehearsal took
    left_out: list[str] = field(default_factory=list)  # believed parts not taken as solid

    def record(self) -> dict[str, Any]:
        """The prediction as the trace keeps it."""
        return {"ok": self.ok, "reason": self.reason, "message": self.message,
                "segment": self.segment, "seconds": round(self.seconds, 4),
                "left_out": self.left_out}


class Rehearser(Protocol):
    """A private world of the cell's robot where an action is tried on believed parts."""

    def rehearse(self, action: Action, parts: list[BelievedSolid], held: int | None
                 ) -> Prediction:
        """Try `action` with `parts` as obstacles, part `held` (an index) on the cup."""


class Cell(Protocol):
    """A work cell: sense, act, describe, and save/restore its state for resumed jobs."""

    def describe(self) -> CellInfo: ...

    def sense(self, view: str = "work") -> Frame: ...

    def execute(self, action: Action) -> ActionResult: ...

    def snapshot(self) -> dict[str, Any]: ...

    def restore(self, state: dict[str, Any]) -> None: ...

    def close(self) -> None: ...
