"""Antipodal grasps for parallel jaws, from what the cell believes: the part's believed
footprint and height (app/pipeline/belief.py), its believed neighbours and the depth image.

For each of the footprint's two axes the jaws may close across (the other axis runs along
them), at the centre and at offsets along the jaws, a candidate is scored:

- `too_wide`: the part across the jaws, with a few millimetres either side, is wider than the
  stroke;
- `too_flat`: the part is too thin for the fingers to take hold beside it without touching
  what it rests on (a lid lying flat);
- `no_finger_clearance`: under a finger's footprint beside the part, where the open fingers
  come down, a believed neighbour or depth-image points stand so high that the fingertips,
  kept above them, would hold too little of the part's side (a neighbour packed wall to
  wall, a case wall); lower things only keep the fingertips higher;
- `out_of_reach`: the grasp lies beyond the robot's reach.

Feasible candidates are ordered centred first, then the narrower grip (more stroke to spare);
the cell's IK and the motion itself judge the rest. Heights are above the table, positions in
the robot base frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.pipeline.cell import BelievedSolid, CellInfo, JawInfo
from app.pipeline.schemas import Grasp

MIN_SIDE_M = 0.003  # the open jaws need at least this much room either side of the part
OPEN_SIDE_M = 0.004  # and open this much wider than the part on each side (within stroke)
FINGER_CLEARANCE_M = 0.005  # a finger keeps this far from anything else
TARGET_SKIN_M = 0.008  # depth points this close to the part's footprint are the part itself
GRIP_SHARE = 0.6  # of the part's height, how far the fingertips go below its top
# ... and at most this far: parts of one colour stacked wall on wall look like one tall part
# from above (SBDS's two cells: 10 cm believed), and fingers going 60% of that down squeeze
# the lower one too and lift both. 2.5 cm is twice the least the fingers must hold.
GRIP_DEPTH_M = 0.025
MIN_PAD_M = 0.012  # the fingers hold at least this much of the part's height
BELOW_TIP_M = 0.006  # the fingertips stay this far above what the part rests on
OFFSETS = (0.0, 0.3, -0.3)  # along the jaws, as shares of the part's half-length there
GRID_M = 0.005  # a believed neighbour's footprint is checked at points this far apart


@dataclass
class Obstacles:
    """Points (base-frame x, y) with the height above the table something stands to there,
    and what each is, in words."""

    xy: np.ndarray  # (N, 2)
    height: np.ndarray  # (N,)
    what: list[str]


@dataclass
class GraspCandidate:
    """One antipodal grasp: centre, closing line (yaw), width across the jaws, fingertip
    height above the table, offset along the jaws; feasible or refused with a reason."""

    centre: tuple[float, float]
    yaw: float
    width: float
    tips_m: float
    offset: float
    axis: str  # "narrow" or "long": the footprint's side the jaws close across
    ok: bool = True
    reason: str | None = None
    detail: str = ""

    def grasp(self, table_z: float) -> Grasp:
        """The grasp an action carries (fingertips in the base frame)."""
        return Grasp(yaw=round(self.yaw, 4), width=round(self.width, 4),
                     z=round(table_z + self.tips_m, 4))

    def record(self) -> dict[str, Any]:
        """The candidate as the step's outcome lists it."""
        return {"centre": [round(c, 4) for c in self.centre], "yaw": round(self.yaw, 4),
                "width_m": round(self.width, 4), "tips_m": round(self.tips_m, 4),
                "offset": self.offset, "axis": self.axis, "ok": self.ok,
                "reason": self.reason, "detail": self.detail}


def obstacles(others: list[BelievedSolid], cloud: np.ndarray | None,
              target: BelievedSolid) -> Obstacles:
    """What the fingers must keep clear of: every other believed part (its footprint on a
    grid, at its top) and the depth image's points (x, y, height) off the target."""
    xy, height, what = [], [], []
    for solid in others:
        grid = _footprint_grid(solid)
        xy.append(grid)
        height.append(np.full(len(grid), solid.top_m))
        what += [solid.name] * len(grid)
    if cloud is not None and len(cloud):
        off = ~_inside(cloud[:, :2], target, TARGET_SKIN_M)
        xy.append(cloud[off, :2])
        height.append(cloud[off, 2])
        what += ["something the depth image shows"] * int(off.sum())
    if not xy:
        return Obstacles(np.zeros((0, 2)), np.zeros(0), [])
    return Obstacles(np.concatenate(xy), np.concatenate(height), what)


def grip_depth(height: float, finger_length: float) -> float:
    """How far below a part's top the fingertips go: GRIP_SHARE of its height, at most
    GRIP_DEPTH_M and 5 mm short of the fingers' length."""
    return min(GRIP_SHARE * height, GRIP_DEPTH_M, finger_length - 0.005)


def candidates(target: BelievedSolid, around: Obstacles, jaw: JawInfo,
               info: CellInfo) -> list[GraspCandidate]:
    """Every candidate for the target, scored (see the module's docstring), feasible first
    in their order of preference."""
    height = target.top_m - target.bottom_m
    depth = min(grip_depth(height, jaw.finger_length), height - BELOW_TIP_M)
    out = []
    for k in (1, 0):
        across = _unit(target.yaw + (math.pi / 2 if k == 1 else 0.0))
        along = np.array([-across[1], across[0]])
        width, half_along = 2 * target.half[k], target.half[1 - k]
        axis = "narrow" if width <= 2 * half_along else "long"
        for offset in OFFSETS:
            if offset and abs(offset) * half_along + jaw.finger_width / 2 > half_along:
                continue  # a finger would hang off the part's end
            centre = np.asarray(target.centre) + offset * half_along * along
            found = GraspCandidate(centre=(float(centre[0]), float(centre[1])),
                                   yaw=math.atan2(across[1], across[0]), width=width,
                                   tips_m=target.top_m - depth, offset=offset, axis=axis)
            _score(found, height, depth, across, along, around, jaw, info)
            out.append(found)
    return sorted(out, key=lambda c: (not c.ok, abs(c.offset), c.width))


def _score(found: GraspCandidate, height: float, depth: float, across: np.ndarray,
           along: np.ndarray, around: Obstacles, jaw: JawInfo, info: CellInfo) -> None:
    """Refuse the candidate with the first reason that applies (module docstring)."""
    if found.width + 2 * MIN_SIDE_M > jaw.stroke:
        found.ok, found.reason = False, "too_wide"
        found.detail = (f"{found.width * 100:.1f} cm across the jaws; they open "
                        f"{jaw.stroke * 100:.1f} cm")
        return
    if height < BELOW_TIP_M + MIN_PAD_M or depth < MIN_PAD_M:
        found.ok, found.reason = False, "too_flat"
        found.detail = (f"{height * 100:.1f} cm thin: the fingers cannot hold "
                        f"{MIN_PAD_M * 100:.1f} cm of it above what it rests on")
        return
    if math.hypot(*found.centre) > info.reach:
        found.ok, found.reason = False, "out_of_reach"
        found.detail = f"the grasp lies beyond the robot's reach of {info.reach} m"
        return
    # The fingers go down as deep as the part allows, and no deeper than the highest thing
    # under their footprints (beside the part) and the table let them.
    inner = min(jaw.stroke, found.width + 2 * OPEN_SIDE_M) / 2
    centre, top = np.asarray(found.centre), found.tips_m + depth
    under = np.zeros(len(around.height), bool)
    for side in (1.0, -1.0):
        rel = around.xy - (centre + side * (inner + jaw.finger_thickness / 2) * across)
        under |= ((np.abs(rel @ across) <= jaw.finger_thickness / 2 + FINGER_CLEARANCE_M)
                  & (np.abs(rel @ along) <= jaw.finger_width / 2 + FINGER_CLEARANCE_M))
    highest = float(around.height[under].max()) if under.any() else 0.0
    found.tips_m = max(found.tips_m, highest + FINGER_CLEARANCE_M)
    if top - found.tips_m < MIN_PAD_M:
        k = int(np.argmax(np.where(under, around.height, -np.inf)))
        found.ok, found.reason = False, "no_finger_clearance"
        found.detail = (f"a finger would come down on {around.what[k]}, "
                        f"{around.height[k] * 100:.1f} cm high, beside the part: less than "
                        f"{MIN_PAD_M * 100:.1f} cm of the part's side left to hold")


def best(found: list[GraspCandidate]) -> GraspCandidate | None:
    """The preferred feasible candidate, or None."""
    return next((c for c in found if c.ok), None)


def refusal(found: list[GraspCandidate]) -> str:
    """Why no candidate is feasible, in words: each reason once, with its first detail."""
    seen: dict[str, str] = {}
    for c in found:
        if c.reason and c.reason not in seen:
            seen[c.reason] = f"{c.reason} ({c.axis} side: {c.detail})"
    return "; ".join(seen.values()) or "no grasp candidate"


def _unit(angle: float) -> np.ndarray:
    return np.array([math.cos(angle), math.sin(angle)])


def _inside(xy: np.ndarray, solid: BelievedSolid, margin: float) -> np.ndarray:
    """Which points lie on the solid's turned footprint grown by `margin`."""
    u, v = _unit(solid.yaw), _unit(solid.yaw + math.pi / 2)
    rel = xy - np.asarray(solid.centre)
    return ((np.abs(rel @ u) <= solid.half[0] + margin)
            & (np.abs(rel @ v) <= solid.half[1] + margin))


def _footprint_grid(solid: BelievedSolid) -> np.ndarray:
    """Points over the solid's turned footprint, GRID_M apart (its edges included)."""
    u, v = _unit(solid.yaw), _unit(solid.yaw + math.pi / 2)
    a = np.linspace(-solid.half[0], solid.half[0], max(2, int(2 * solid.half[0] / GRID_M) + 1))
    b = np.linspace(-solid.half[1], solid.half[1], max(2, int(2 * solid.half[1] / GRID_M) + 1))
    aa, bb = np.meshgrid(a, b)
    return (np.asarray(solid.centre) + aa.reshape(-1, 1) * u + bb.reshape(-1, 1) * v)
