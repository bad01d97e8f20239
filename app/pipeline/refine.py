"""HSV gradient search (the paper's Algorithm 2): move a keypoint uphill on a colour-match map.

The score map is the target colour's mask, limited to the whole connected region the keypoint
(or, failing that, its box) points at and, within it, to the largest evenly shaded face (the top
face, not the sides), blurred with a Gaussian about a quarter of the face's size. A blurred
indicator of a convex face has a single maximum at its centre and a gradient that points inward
even a little outside the outline, so a point on the contour or just off the part climbs into
the part's middle. The climb is a pattern search: try the 8 neighbours at step s (bilinear
samples), move to the best if it improves, else halve s; it stops below a tenth of a pixel or
after `steps` moves. A face with a quadrilateral outline then snaps to where its diagonals
cross: the perspective-correct centre.
"""

from __future__ import annotations

import cv2
import numpy as np

from app.vision.scene import SceneView
from app.vision.segment import largest_face, quad_centre, target_mask

_DIRS = np.array([(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)], float)
_DIRS /= np.linalg.norm(_DIRS, axis=1, keepdims=True)


def _sample(img: np.ndarray, u: float, v: float) -> float:
    """Bilinear sample with clamping at the border."""
    h, w = img.shape
    u = min(max(u, 0.0), w - 1.0)
    v = min(max(v, 0.0), h - 1.0)
    u0, v0 = int(u), int(v)
    u1, v1 = min(u0 + 1, w - 1), min(v0 + 1, h - 1)
    a, b = u - u0, v - v0
    top = img[v0, u0] * (1 - a) + img[v0, u1] * a
    bot = img[v1, u0] * (1 - a) + img[v1, u1] * a
    return float(top * (1 - b) + bot * b)


def _nearest_on(mask: np.ndarray, u: float, v: float) -> tuple[float, float]:
    """The mask pixel nearest to (u, v)."""
    vs, us = np.nonzero(mask)
    k = int(np.argmin((us - u) ** 2 + (vs - v) ** 2))
    return float(us[k]), float(vs[k])


def score_map(region: np.ndarray) -> tuple[np.ndarray, float]:
    """The blurred indicator of a region and the region's size (short side of its box, px)."""
    vs, us = np.nonzero(region)
    size = float(min(us.max() - us.min(), vs.max() - vs.min()) + 1)
    sigma = max(1.5, 0.25 * size)
    return cv2.GaussianBlur(region.astype(np.float32), (0, 0), sigma), size


def _region_for(mask: np.ndarray, u: float, v: float,
                bbox: tuple[float, float, float, float] | None) -> np.ndarray:
    """The whole connected region of the colour the answer points at.

    The box is a hint, not a fence: a model's box often cuts the part, and the part's centre is
    the centre of all of it. The region under the point wins; else the region with most pixels
    inside the box; else the region nearest the point.
    """
    _, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    lab = int(labels[int(round(v)), int(round(u))])
    if lab == 0 and bbox is not None:
        u0, v0, u1, v1 = (int(round(c)) for c in bbox)
        inside = labels[max(0, v0):v1 + 1, max(0, u0):u1 + 1]
        counts = np.bincount(inside.ravel(), minlength=2)
        counts[0] = 0
        if counts.max() > 0:
            lab = int(np.argmax(counts))
    if lab == 0:
        nu, nv = _nearest_on(mask, u, v)
        lab = int(labels[int(nv), int(nu)])
    return labels == lab


def refine_keypoint(
    rgb: np.ndarray,
    point: tuple[float, float],
    color: str | None,
    *,
    bbox: tuple[float, float, float, float] | None = None,
    steps: int = 50,
    mask: np.ndarray | None = None,
    scene: SceneView | None = None,
) -> tuple[float, float]:
    """Climb from `point` to the centre of the top face of the colour region it points at.

    No or an unknown colour uses saturated pixels. With no matching pixel at all the point is
    returned unchanged: there is nothing to refine on, and matching reports absent parts. With
    the frame's `scene` (depth at hand) the top face is found by height as well as shading.
    """
    if mask is None:  # the caller may have it already (the keypoint check does)
        mask, _ = target_mask(rgb, color)
    h, w = mask.shape
    u = min(max(float(point[0]), 0.0), w - 1.0)
    v = min(max(float(point[1]), 0.0), h - 1.0)
    if not mask.any():
        return (float(point[0]), float(point[1]))
    # Climb on the part's top face: its side faces share the hue but are not where to grip.
    region = _region_for(mask, u, v, bbox)
    face = scene.top_face(region) if scene is not None else largest_face(rgb, region)
    score, size = score_map(face)
    # Far outside the part the blurred map is flat (or belongs to nothing): start from the
    # nearest matching pixel instead, as the paper's search starts from the nearest hue match.
    if _sample(score, u, v) < 1e-3:
        u, v = _nearest_on(face, u, v)
    step = max(1.0, size / 8.0)
    best = _sample(score, u, v)
    for _ in range(steps):
        cands = [(min(max(u + du * step, 0.0), w - 1.0), min(max(v + dv * step, 0.0), h - 1.0))
                 for du, dv in _DIRS]
        vals = [_sample(score, cu, cv_) for cu, cv_ in cands]
        k = int(np.argmax(vals))
        if vals[k] > best + 1e-9:
            (u, v), best = cands[k], vals[k]
            continue
        step /= 2.0
        if step < 0.1:
            break
    # The blurred map peaks at the face's 2D middle, which perspective shifts off the part's
    # real centre; a face with a clean quadrilateral outline has its true centre where the
    # diagonals cross, so finish there (the climb has already chosen the face).
    centre = scene.face_centre(face) if scene is not None else quad_centre(face)
    return centre if centre is not None else (float(u), float(v))
