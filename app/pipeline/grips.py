"""Where on a part's top face to put the cup: the face measured from the frame, and the grip
points the loop tries in turn.

The first grip is the perceived point (the face's centre). When the cup fails to seal there
(a hole or a raised label under it: the pick fails `grip_failed`), the search tries points
offset from the centre towards the corners, along the face's longer axis, both signs in turn.
A grip that worked before for this part (episodic memory, `app/pipeline/memory.py`) goes
first. Offsets are in the face's own frame, as fractions of its half-sizes ([along the longer
axis, across it]), so they carry over to another placement or turn of the same part.

Every candidate must land on a pixel of the face (the target's colour, at the face's height,
above the table and below the arm) before it is tried; the action module and the cell's rules
then judge it like any other point.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from app.errors import PartNotFound
from app.pipeline.cell import CellInfo, Frame
from app.pipeline.geometry import Pose, pixel_to_base
from app.pipeline.keypoint_check import ABOVE_PARTS_M, ON_TABLE_M
from app.pipeline.schemas import Grasp
from app.vision.scene import SceneView

SEARCH_FRACTION = 0.38  # of the half-length, from the centre towards a corner
ON_FACE_M = 0.01  # a candidate must lie this close to a pixel of the face
SAME_GRIP_M = 0.01  # two candidates closer than this are one grip
MIN_OFFSET = 0.05  # a remembered offset smaller than this is the centre itself
SAMPLE_PX = 800  # face pixels mapped to the base frame (enough for a few millimetres)


@dataclass
class Grip:
    """One grip point to try: where (pixel and base frame), its offset, and why it is tried."""

    pixel: tuple[float, float]
    point: tuple[float, float, float]
    offset: tuple[float, float]  # [along, across] the face, fractions of its half-sizes
    offset_m: tuple[float, float]
    source: str  # "memory", "perceived", "search" or "grasp" (the jaws')
    grasp: Grasp | None = None  # the jaws' grasp (app/pipeline/tool_choice.py); None: the cup
    candidate: dict[str, Any] | None = None  # the scored candidate it came from

    def record(self) -> dict[str, Any]:
        """The grip as the step's outcome lists it."""
        out = {"source": self.source, "point": [round(c, 4) for c in self.point],
               "pixel": [round(c, 1) for c in self.pixel],
               "offset": [round(c, 3) for c in self.offset],
               "offset_m": [round(c, 4) for c in self.offset_m]}
        if self.grasp is not None:
            out["grasp"] = {**self.grasp.model_dump(), "candidate": self.candidate}
        return out


@dataclass
class TopFace:
    """A top face in the base frame: its centre, longer axis and half-sizes, and the pixels it
    was measured from with their base-frame points."""

    centre: np.ndarray  # (2,) xy
    axis: np.ndarray  # (2,) unit, along the longer side, pointing to +x of the base
    half: tuple[float, float]  # along, across (m)
    pixels: np.ndarray  # (N, 2) u, v
    points: np.ndarray  # (N, 2) base xy

    def offset_of(self, xy: tuple[float, ...]) -> tuple[float, float]:
        """A base-frame point's offset from the centre in metres, [along, across]."""
        d = np.asarray(xy[:2], float) - self.centre
        return float(d @ self.axis), float(d @ _across(self.axis))

    def normalised(self, offset_m: tuple[float, float]) -> tuple[float, float]:
        """An offset in metres as fractions of the half-sizes."""
        return offset_m[0] / self.half[0], offset_m[1] / self.half[1]

    def at(self, offset: tuple[float, float]) -> np.ndarray:
        """The base xy at a normalised offset from the centre."""
        return (self.centre + offset[0] * self.half[0] * self.axis
                + offset[1] * self.half[1] * _across(self.axis))


def _across(axis: np.ndarray) -> np.ndarray:
    return np.array([-axis[1], axis[0]])


def measure_face(scene: SceneView, color: str | None, refined: tuple[float, float],
                 frame: Frame, info: CellInfo, pose: Pose) -> TopFace | None:
    """The top face the refined point lies on, in the base frame; None if it cannot be told."""
    mask = scene.part_mask(color)
    _, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    u, v = (int(round(c)) for c in refined)
    if not (0 <= v < labels.shape[0] and 0 <= u < labels.shape[1]) or labels[v, u] == 0:
        return None
    face = scene.top_face(labels == labels[v, u])
    vs, us = np.nonzero(face)
    if len(us) < 20:
        return None
    pick = np.linspace(0, len(us) - 1, min(SAMPLE_PX, len(us))).astype(int)
    pixels = np.stack([us[pick], vs[pick]], axis=1).astype(float)
    points = base_xy(pixels, frame, info, pose)
    good = np.isfinite(points).all(axis=1)
    pixels, points = pixels[good], points[good]
    if len(points) < 20:
        return None
    return _fit(pixels, points)


def base_xy(pixels: np.ndarray, frame: Frame, info: CellInfo, pose: Pose) -> np.ndarray:
    """Base-frame xy of many pixels at once (geometry.pixel_to_base without its median)."""
    R, t = pose
    K = frame.K
    u, v = pixels[:, 0], pixels[:, 1]
    z = frame.depth[v.astype(int), u.astype(int)].astype(float)
    z = np.where(np.isfinite(z) & (z > 0), z, np.nan)
    cam = np.stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z], axis=1)
    marker = (cam - np.asarray(t, float).reshape(3)) @ np.asarray(R, float)  # R^T (p - t)
    return marker[:, :2] + np.asarray(info.marker_to_base[:2], float)


def _fit(pixels: np.ndarray, points: np.ndarray) -> TopFace:
    """The face's axes by principal components, its extent by robust percentiles."""
    mean = points.mean(axis=0)
    _, vecs = np.linalg.eigh(np.cov((points - mean).T))
    axis = vecs[:, 1]  # the larger eigenvalue's: the longer side
    if axis[0] < 0 or (abs(axis[0]) < 1e-9 and axis[1] < 0):
        axis = -axis  # a fixed sign, so a remembered offset means the same end again
    along, across = (points - mean) @ axis, (points - mean) @ _across(axis)
    lo_a, hi_a = np.percentile(along, [2, 98])
    lo_c, hi_c = np.percentile(across, [2, 98])
    centre = mean + (lo_a + hi_a) / 2 * axis + (lo_c + hi_c) / 2 * _across(axis)
    half = (max(float(hi_a - lo_a) / 2, 1e-3), max(float(hi_c - lo_c) / 2, 1e-3))
    return TopFace(centre=centre, axis=axis, half=half, pixels=pixels, points=points)


def grip_at(face: TopFace, offset: tuple[float, float], source: str, scene: SceneView,
            frame: Frame, info: CellInfo, pose: Pose) -> Grip | None:
    """The grip at a normalised offset, or None when no pixel of the face is there (off the
    part, hidden) or the surface there is the table or the arm."""
    target = face.at(offset)
    dist = np.linalg.norm(face.points - target, axis=1)
    k = int(np.argmin(dist))
    if dist[k] > ON_FACE_M:
        return None
    u, v = (float(c) for c in face.pixels[k])
    height = scene.height_at(u, v)
    if height is not None and not ON_TABLE_M <= height <= ABOVE_PARTS_M:
        return None
    try:
        point = pixel_to_base(u, v, frame, info, pose)
    except PartNotFound:  # no depth there
        return None
    offset_m = face.offset_of(point)
    return Grip(pixel=(u, v), point=point, offset=face.normalised(offset_m), offset_m=offset_m,
                source=source)


def candidates(perceived: Grip, remembered: tuple[float, float] | None,
               locate: Callable[[tuple[float, float], str], Grip | None]) -> Iterator[Grip]:
    """The grips to try in order: a remembered offset, the perceived point, then the search
    (towards both ends of the longer axis), each once. Lazy: the loop asks for the next only
    after a seal failed, so `locate(offset, source)` (a Grip or None) runs only then."""
    tried: list[Grip] = []
    wanted: list[tuple[tuple[float, float] | None, str]] = []
    if remembered is not None and math.hypot(*remembered) >= MIN_OFFSET:
        wanted.append((remembered, "memory"))
    wanted += [(None, "perceived"), ((SEARCH_FRACTION, 0.0), "search"),
               ((-SEARCH_FRACTION, 0.0), "search")]
    for offset, source in wanted:
        grip = perceived if offset is None else locate(offset, source)
        if grip is not None and all(math.dist(grip.point[:2], g.point[:2]) >= SAME_GRIP_M
                                    for g in tried):
            tried.append(grip)
            yield grip
