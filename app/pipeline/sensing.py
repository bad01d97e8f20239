"""A camera frame made ready for perception: the marker's pose, colour constancy, heights.

Every module of a step looks at the same prepared frame: the marker's black border and white
margin give this frame's black level and white point (`app.vision.constancy`), the bare table
gives its brightness field, and the depth gives the height of every pixel above the marker
plane. The model, symbolic or neural, the keypoint check and the stored step frame all get
the corrected colours; on a frame that already reads nominal nothing changes.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from app.pipeline import geometry
from app.pipeline.cell import CellInfo, Frame
from app.pipeline.keypoint_check import marker_quad
from app.vision.constancy import Balance, flat_field, marker_balance
from app.vision.depth import clean_heights

TABLE_M = 0.003  # a pixel this close to the marker plane is bare table (for the flat field)
MARKER_CLEAR = 1.6  # of the marker's half-size: the table's pixels keep this far from it


@dataclass
class Sensed:
    """One prepared frame: the corrected frame, the raw one, and what was read off it."""

    frame: Frame  # colours corrected; depth as the sensor gave it
    raw: Frame
    pose: geometry.Pose
    heights: np.ndarray  # (H, W) float32 height above the marker plane, NaN without depth
    marker: np.ndarray  # (4, 2) the marker's corners in the frame
    balance: Balance | None  # None: the marker's squares could not be read
    table_rgb: tuple[float, float, float] | None  # the bare table's median colour, corrected


def _table_pixels(heights: np.ndarray, marker: np.ndarray) -> np.ndarray:
    """Bare-table pixels: on the table plane (noise and holes dealt with), clear of the marker."""
    cleaned = clean_heights(heights)
    table = (np.abs(cleaned.h) < TABLE_M) & ~cleaned.missing
    centre = marker.mean(axis=0)
    reach = MARKER_CLEAR * float(np.abs(marker - centre).max())
    h, w = heights.shape
    u0, u1 = int(max(centre[0] - reach, 0)), int(min(centre[0] + reach + 1, w))
    v0, v1 = int(max(centre[1] - reach, 0)), int(min(centre[1] + reach + 1, h))
    table[v0:v1, u0:u1] = False
    return table


def prepare(frame: Frame, info: CellInfo, pose: geometry.Pose | None = None) -> Sensed:
    """The frame's pose, heights and colour-corrected pixels (read-only arrays). The same
    frame prepared twice (the verification frame the plan check reads is the next step's
    frame: a camera whose scene did not move returns it again) is prepared once."""
    global _last
    if pose is None and _last is not None and _last[0] is frame and _last[1] is info:
        return _last[2]
    sensed = _prepare(frame, info, pose)
    if pose is None:
        _last = (frame, info, sensed)
    return sensed


_last: tuple[Frame, CellInfo, Sensed] | None = None  # the last frame prepared, and its result


def _prepare(frame: Frame, info: CellInfo, pose: geometry.Pose | None) -> Sensed:
    pose = pose or geometry.frame_pose(frame, info)
    marker = marker_quad(pose, frame.K, frame.dist, info.marker_length)
    heights = geometry.surface_heights(frame, info, pose)
    heights.flags.writeable = False  # read-only: its cleaned map is computed once (vision.depth)
    balance = marker_balance(frame.rgb, marker)
    rgb = frame.rgb if balance is None else balance.apply(frame.rgb)
    table = _table_pixels(heights, marker)
    rgb = flat_field(rgb, table, anchor=tuple(marker.mean(axis=0)))
    sample = rgb[::4, ::4][table[::4, ::4]]  # every 16th pixel: plenty for a median
    table_rgb = tuple(float(c) for c in np.median(sample, axis=0)) if len(sample) else None
    if rgb is not frame.rgb:
        rgb = np.ascontiguousarray(rgb)
        rgb.flags.writeable = False  # shared by every module of the step, like the frame
    corrected = frame if rgb is frame.rgb else replace(frame, rgb=rgb)
    return Sensed(frame=corrected, raw=frame, pose=pose, heights=heights, marker=marker,
                  balance=balance, table_rgb=table_rgb)  # type: ignore[arg-type]


def encode_png(rgb: np.ndarray) -> bytes:
    """PNG bytes of an RGB image."""
    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:
        raise ValueError("could not encode frame")
    return buf.tobytes()
