"""Checking a perception answer against the camera frame before anything acts on it.

A vision model's point can be off by tens of pixels, or on the wrong object altogether: the
ArUco marker, the robot's own arm, a part of another colour, the table. `KeypointCheck` is the
perception call's world check: it refines the answer (the box as a hint, see `refine`) and
accepts it only where the refined point lies on a region of the target's colour, above the
table, off the marker and below the height any product part reaches. A refusal names the
problem in the model's own coordinates and marks the refused point for the re-ask.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from app.llm.images import Prepared
from app.llm.recorder import Rejection
from app.pipeline.geometry import marker_object_points
from app.pipeline.refine import refine_keypoint
from app.pipeline.schemas import Keypoint
from app.vision.scene import SceneView
from app.vision.scene import view as scene_view

NEAR_FRACTION = 0.05  # a point this fraction of the image's longer side from the colour is near
MIN_NEAR_PX = 12
MIN_REGION_PX = 60  # smaller specks of the colour are noise, not a part
ON_TABLE_M = 0.004  # a surface lower than this above the marker plane is the table
ABOVE_PARTS_M = 0.40  # no part of a product on the table stands this high: that is the arm
MARKER_MARGIN = 0.15  # of the marker's side, around it


@dataclass
class KeypointCheck:
    """The world check of one perception call; `refined` holds the accepted answer's refinement."""

    rgb: np.ndarray
    heights: np.ndarray | None  # surface height above the marker plane per pixel (m)
    color: str | None
    name: str
    marker: np.ndarray | None = None  # (4, 2) marker corners in the frame, if it was found
    refined: tuple[float, float] | None = field(default=None, init=False)
    clipped_bbox: tuple[float, float, float, float] | None = field(default=None, init=False)

    def __call__(self, kp: Keypoint, view: Prepared) -> str | Rejection | None:
        """None if the answer is on the target; else why not, reminding a model that does not
        answer in pixels of its convention (answering in the wrong one is a common slip)."""
        problem = self._judge(kp, view)
        if isinstance(problem, Rejection) and view.coords != "pixels":
            problem.message += f" (coordinates run {view.extent()})"
        return problem

    def _judge(self, kp: Keypoint, view: Prepared) -> str | Rejection | None:
        h, w = self.rgb.shape[:2]
        u, v = kp.point_2d
        here = _fmt(view.model_point(u, v))
        what = " ".join(x for x in (self.color, self.name) if x)
        if not (np.isfinite(u) and np.isfinite(v) and 0 <= u < w and 0 <= v < h):
            return f"point_2d {here} is outside the image: coordinates run {view.extent()}"
        problem = self._check_box(kp, view)
        if problem:
            return Rejection(problem, mark=(u, v))
        if self.marker is not None and _inside_marker(self.marker, u, v):
            return Rejection(f"point_2d {here} is on the black-and-white ArUco marker, not on "
                             f"the {what}", mark=(u, v))
        scene = scene_view(self.rgb, self.heights)
        _, word = scene.mask(self.color)
        mask = scene.part_mask(self.color)
        near = max(MIN_NEAR_PX, NEAR_FRACTION * max(h, w))
        if mask.any() and _distance_to_regions(mask, u, v) <= near:
            self.refined = refine_keypoint(self.rgb, (u, v), self.color,
                                           bbox=self.clipped_bbox, mask=mask, scene=scene)
        elif _distance_to_regions(scene.apart(self.color), u, v) <= near:
            return Rejection(f"point_2d {here} is on a {word} thing standing apart from the "
                             f"product, not on the {what}", mark=(u, v))
        elif _distance_to_regions(scene.flat(self.color), u, v) <= near:
            return Rejection(f"point_2d {here} is on the bare table, not on the {what}",
                             mark=(u, v))
        elif scene.colour(self.color)[0].any():
            return Rejection(f"there is no {word} surface at or near point_2d {here}; "
                             f"that is not the {what}", mark=(u, v))
        else:
            # Nothing of the colour at all: colour cannot judge this answer (matching said the
            # part is there); the depth tests below still can.
            self.refined = (float(u), float(v))
        return self._check_height(scene, here, what, (u, v))

    def _check_box(self, kp: Keypoint, view: Prepared) -> str | None:
        """A box must be a real box that overlaps the image; it is clipped to the image."""
        self.clipped_bbox = None
        if kp.bbox_2d is None:
            return None
        h, w = self.rgb.shape[:2]
        u0, v0, u1, v1 = kp.bbox_2d
        if not all(np.isfinite(c) for c in kp.bbox_2d) or u1 <= u0 or v1 <= v0:
            return (f"bbox_2d {_fmt(view.model_point(u0, v0))}-{_fmt(view.model_point(u1, v1))}"
                    " is not a box: give [x_min, y_min, x_max, y_max] with min < max")
        if u1 < 0 or v1 < 0 or u0 >= w or v0 >= h:
            return (f"bbox_2d lies wholly outside the image: coordinates run {view.extent()}")
        self.clipped_bbox = (max(0.0, u0), max(0.0, v0), min(w - 1.0, u1), min(h - 1.0, v1))
        return None

    def _check_height(self, scene: SceneView, here: str, what: str,
                      point: tuple[float, float]) -> str | Rejection | None:
        """The refined point must be on something standing on the table, below the arm."""
        if self.heights is None or self.refined is None:
            return None
        ru, rv = self.refined
        height = scene.height_at(ru, rv)
        if height is None:
            return None
        if height < ON_TABLE_M:
            return Rejection(f"point_2d {here} is on the bare table, not on the {what}",
                             mark=point)
        if height > ABOVE_PARTS_M:
            return Rejection(f"point_2d {here} is {height:.2f} m above the table, higher than "
                             f"any part of the product: that is the robot, not the {what}",
                             mark=point)
        return None


def marker_quad(pose: tuple[np.ndarray, np.ndarray], K: np.ndarray, dist: np.ndarray,
                length: float) -> np.ndarray:
    """The marker's corners in the frame, projected from the pose found for that frame (no
    second detection)."""
    R, t = pose
    rvec, _ = cv2.Rodrigues(np.asarray(R, np.float64))
    points, _ = cv2.projectPoints(marker_object_points(length), rvec,
                                  np.asarray(t, np.float64), np.asarray(K, np.float64),
                                  np.asarray(dist, np.float64))
    return points.reshape(4, 2)


def _inside_marker(corners: np.ndarray, u: float, v: float) -> bool:
    """Whether (u, v) lies on the marker or within a margin around it."""
    centre = corners.mean(axis=0)
    grown = centre + (corners - centre) * (1.0 + 2 * MARKER_MARGIN)
    return cv2.pointPolygonTest(grown.astype(np.float32), (float(u), float(v)), False) >= 0


def _distance_to_regions(mask: np.ndarray, u: float, v: float) -> float:
    """Pixels from (u, v) to the nearest region of the mask big enough to be a part."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    keep = np.zeros(n, bool)
    keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= MIN_REGION_PX
    big = keep[labels]
    if not big.any():
        return float("inf")
    vs, us = np.nonzero(big)
    return float(np.sqrt(((us - u) ** 2 + (vs - v) ** 2).min()))


def _fmt(point: tuple[float, float]) -> str:
    """A point as the model would write it: whole units, or three decimals below 2 (0-1)."""
    if max(abs(point[0]), abs(point[1])) < 2:
        return f"({point[0]:.3f}, {point[1]:.3f})"
    return f"({point[0]:.0f}, {point[1]:.0f})"
