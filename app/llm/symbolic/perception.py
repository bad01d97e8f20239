"""Symbolic perception (module 5): find the target's colour blob and a grip point deep inside it."""

from __future__ import annotations

import cv2
import numpy as np

from app.errors import PartNotFound
from app.llm.symbolic.entity import shape_type
from app.vision.scene import view
from app.vision.segment import Blob

# Flat box-like parts: the camera sees a (perspective) rectangle, so a ragged region of the same
# colour (a robot link, a shadowed side face, a cable) should lose against a clean rectangle.
RECTANGULAR_TYPES = {"lid", "case", "board", "cell", "block", "plate", "tray", "battery", "cover"}


def _score(blob: Blob, kind: str | None, shape: tuple[int, ...]) -> float:
    """How well a blob fits the target's shape class; larger is better."""
    fit = blob.rectangularity ** 2 if kind in RECTANGULAR_TYPES else blob.solidity
    # The product stands inside the view; a region cut by the image edge is something else
    # (the robot's silver links reach in from the top), or a part too far out to grip.
    u0, v0, u1, v1 = blob.bbox
    if u0 <= 0 or v0 <= 0 or u1 >= shape[1] or v1 >= shape[0]:
        fit *= 0.1
    return blob.pixels * fit


def grip_point(mask: np.ndarray) -> tuple[float, float]:
    """The centroid if it lies well inside the region, else the point farthest from its outline."""
    vs, us = np.nonzero(mask)
    u0, v0, u1, v1 = int(us.min()), int(vs.min()), int(us.max()) + 1, int(vs.max()) + 1
    crop = np.pad(mask[v0:v1, u0:u1].astype(np.uint8), 1)
    # Small holes (specular highlights, labels) are still the part's surface, so fill them; a
    # large hole is another part lying on this one (the lid inside the case's rim): keep it.
    contours, hier = cv2.findContours(crop, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if hier is not None:
        small = [c for c, hh in zip(contours, hier[0], strict=True)
                 if hh[3] >= 0 and cv2.contourArea(c) < 0.05 * us.size]
        cv2.drawContours(crop, small, -1, 1, thickness=cv2.FILLED)
    dist = cv2.distanceTransform(crop, cv2.DIST_L2, 5)
    cu, cv_ = float(us.mean()), float(vs.mean())
    iu, iv = int(round(cu)) - u0 + 1, int(round(cv_)) - v0 + 1
    inside = 0 <= iv < dist.shape[0] and 0 <= iu < dist.shape[1]
    # A centroid on a thin rim (e.g. of an L-shaped, partly covered part) is a poor suction point.
    if inside and dist[iv, iu] >= 0.5 * float(dist.max()):
        return (float(cu), float(cv_))
    jv, ju = np.unravel_index(int(np.argmax(dist)), dist.shape)
    return (float(ju + u0 - 1), float(jv + v0 - 1))


ON_TOP_M = 0.015  # blobs within this of the highest count as "on top"
STRONG = 0.5  # candidates scoring at least this fraction of the best fit are considered


def _on_top(found: list[Blob], scores: list[float], heights: np.ndarray) -> Blob:
    """Among well-fitting blobs, the best fit of those whose surface is highest: of a stack's
    layers, or a part and a same-coloured strip of one below it, grip the one on top."""
    strong = [(b, s) for b, s in zip(found, scores, strict=True) if s >= STRONG * max(scores)]
    tops = [float(np.median(heights[b.mask])) for b, _ in strong]
    highest = max(tops)
    on_top = [bs for bs, t in zip(strong, tops, strict=True) if t >= highest - ON_TOP_M]
    return max(on_top, key=lambda bs: bs[1])[0]


def locate(rgb: np.ndarray, target: dict, *, min_area: int = 150,
           heights: np.ndarray | None = None) -> dict:
    """Keypoint {point_2d, label, bbox_2d} of the best-fitting blob; PartNotFound if none.

    With `heights` (surface height per pixel) only what stands on the product counts, and the
    part on top wins among good fits."""
    scene = view(rgb, heights)
    color = target.get("color")
    found = scene.candidates(color, min_area)
    mask, what = scene.mask(color)
    label = str(target.get("name") or target.get("type") or "part")
    if not found:
        apart = scene.elsewhere(color)
        where = (f", {apart} of them standing apart from the product (not the part)"
                 if apart else "")
        raise PartNotFound(
            f"no {what} region of at least {min_area} px for {label!r} on the product: "
            f"saw {int(mask.sum())} {what} pixels in total{where}"
        )
    kind = target.get("type") or shape_type(str(target.get("name") or ""))
    scores = [_score(b, kind, rgb.shape) for b in found]
    if scene.heights is not None:
        best = _on_top(found, scores, scene.heights.h)
    else:
        best = found[int(np.argmax(scores))]
    u0, v0, u1, v1 = best.bbox
    # Grip the top face: the visible side faces would pull the centroid towards the camera.
    face = scene.top_face(best.mask)
    point = scene.face_centre(face) if kind in RECTANGULAR_TYPES else None
    return {
        "point_2d": list(point or grip_point(face)),
        "label": label,
        "bbox_2d": [float(u0), float(v0), float(u1), float(v1)],
    }
