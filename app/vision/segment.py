"""Colour segmentation: named-colour masks and connected blobs with simple shape measures."""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from app.vision.colors import HSV_RANGES, canonical

# A 3x3 opening removes speckle noise and a closing fills one-pixel holes (e.g. specular dots)
# without moving the outline of a part by more than a pixel.
_KERNEL = cv2.getStructuringElement(cv2.MORPH_RECT, (3, 3))


@dataclass
class Blob:
    """One connected region of a mask."""

    area: float  # contour area in px^2 (what the outline encloses)
    bbox: tuple[int, int, int, int]  # (u0, v0, u1, v1), u1/v1 exclusive
    centroid: tuple[float, float]  # (u, v) mean of the region's pixels
    solidity: float  # pixel count / convex hull area, 1.0 for convex shapes
    rectangularity: float  # pixel count / minimum-area rectangle area, 1.0 for a rectangle
    pixels: int  # number of pixels in the region
    mask: np.ndarray = field(repr=False)  # (H, W) bool, this region only


def hsv_image(rgb: np.ndarray) -> np.ndarray:
    """The OpenCV HSV image (H 0-179) of an RGB uint8 image."""
    return cv2.cvtColor(np.ascontiguousarray(rgb[..., :3], dtype=np.uint8), cv2.COLOR_RGB2HSV)


def raw_color_mask(rgb: np.ndarray, color: str) -> np.ndarray:
    """Pixels whose HSV lies in any range of the named colour, with no cleanup."""
    name = canonical(color)
    if name not in HSV_RANGES:
        raise KeyError(f"unknown colour {color!r}; known: {', '.join(HSV_RANGES)}")
    hsv = hsv_image(rgb)
    out = np.zeros(hsv.shape[:2], np.uint8)
    for h0, h1, s0, s1, v0, v1 in HSV_RANGES[name]:
        out |= cv2.inRange(hsv, (h0, s0, v0), (h1, s1, v1))
    return out > 0


def clean(mask: np.ndarray) -> np.ndarray:
    """Light morphological cleanup of a boolean mask (open then close, 3x3)."""
    m = mask.astype(np.uint8)
    m = cv2.morphologyEx(m, cv2.MORPH_OPEN, _KERNEL)
    m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, _KERNEL)
    return m > 0


def color_mask(rgb: np.ndarray, color: str) -> np.ndarray:
    """Boolean mask of the named colour (synonyms allowed) in an RGB image, lightly cleaned."""
    return clean(raw_color_mask(rgb, color))


def foreground_mask(rgb: np.ndarray, *, s_min: int = 80, v_min: int = 40) -> np.ndarray:
    """Saturated pixels: the fallback when a target has no colour (tables and walls are dull)."""
    hsv = hsv_image(rgb)
    return clean((hsv[..., 1] >= s_min) & (hsv[..., 2] >= v_min))


def target_mask(rgb: np.ndarray, color: str | None) -> tuple[np.ndarray, str]:
    """The mask for a target colour and a word for messages; no or unknown colour: saturation."""
    if color and canonical(color) in HSV_RANGES:
        name = canonical(color)
        return color_mask(rgb, name), name
    return foreground_mask(rgb), "saturated (no usable colour given)"


def shading_edges(rgb: np.ndarray, *, step: int = 20) -> np.ndarray:
    """Pixels next to a brightness step of at least `step` (V, 0-255): borders between faces.

    A box seen from above shows its top and one or two side faces in the same hue but a
    different shade; a smooth lighting gradient or sensor noise never steps that much between
    neighbouring pixels, a fold between two faces does. No blur: it would spread a step of 30
    over three pixels and hide it.
    """
    v = hsv_image(rgb)[..., 2]
    return cv2.morphologyEx(v, cv2.MORPH_GRADIENT, _KERNEL) >= step


def largest_face(rgb: np.ndarray, mask: np.ndarray, *, min_fraction: float = 0.3,
                 step: int = 20) -> np.ndarray:
    """The biggest evenly shaded piece of a part's mask (its top face); the mask if none is big.

    `step` is the brightness step that parts two faces (see `shading_edges`)."""
    pieces = (mask & ~shading_edges(rgb, step=step)).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(pieces, connectivity=4)
    if n < 2:
        return mask
    k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[k, cv2.CC_STAT_AREA] < min_fraction * int(mask.sum()):
        return mask  # textured or noisy: no face dominates, keep the whole part
    return labels == k


def quad_centre(mask: np.ndarray, *, fill: float = 0.92) -> tuple[float, float] | None:
    """Where the diagonals of the region's quadrilateral outline cross; None if not a quad.

    That crossing is the image of a rectangle's true centre under any perspective, while the
    centroid of the region leans towards its nearer, larger half by a few pixels.
    """
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    hull = cv2.convexHull(max(contours, key=cv2.contourArea))
    quad = _quad_around(hull)
    if quad is None:
        return None
    quad = _fit_sides(quad, hull.reshape(-1, 2).astype(np.float64))
    area = cv2.contourArea(quad.astype(np.float32))
    # The region must fill its quad (no L-shape, no bite taken by an occluder) and vice versa.
    if area <= 0 or not (fill <= cv2.contourArea(hull) / area <= 1.0 / fill):
        return None
    if int(mask.sum()) < fill * area:
        return None
    a, b, c, d = (np.append(q, 1.0) for q in quad)
    x = np.cross(np.cross(a, c), np.cross(b, d))
    if abs(x[2]) < 1e-9:
        return None
    u, v = x[0] / x[2], x[1] / x[2]
    iu, iv = int(round(u)), int(round(v))
    if not (0 <= iv < mask.shape[0] and 0 <= iu < mask.shape[1] and mask[iv, iu]):
        return None
    return (float(u), float(v))


def _quad_around(hull: np.ndarray) -> np.ndarray | None:
    """Four corners for a convex outline: the smallest quadrilateral that holds it, or, where
    OpenCV cannot give one, the first polygon approximation that has four corners."""
    if len(hull) >= 4 and hasattr(cv2, "approxPolyN"):
        try:
            quad = cv2.approxPolyN(hull, 4).reshape(-1, 2).astype(np.float64)
            if len(quad) == 4:
                return quad
        except cv2.error:
            pass
    perimeter = cv2.arcLength(hull, True)
    for eps in np.linspace(0.005, 0.08, 16):
        approx = cv2.approxPolyDP(hull, eps * perimeter, True)
        if len(approx) == 4:
            return approx.reshape(4, 2).astype(np.float64)
        if len(approx) < 4:
            return None
    return None


def _fit_sides(quad: np.ndarray, outline: np.ndarray) -> np.ndarray:
    """The quad's corners as intersections of lines fitted to the middle of each side.

    The polygon approximation puts its corners on the outline, so a corner that noise, blur or
    a median filter has rounded off pulls the quad inwards; the straight middles of the sides
    still meet where the corner really is."""
    dense = []
    for a, b in zip(outline, np.roll(outline, -1, axis=0), strict=True):  # hull: sparse points
        n = max(2, int(np.ceil(np.linalg.norm(b - a))))
        dense.append(a + np.linspace(0.0, 1.0, n, endpoint=False)[:, None] * (b - a))
    pts = np.vstack(dense)
    lines = []
    for i in range(4):
        a, b = quad[i], quad[(i + 1) % 4]
        length = float(np.linalg.norm(b - a))
        if length < 8:
            return quad
        d = (b - a) / length
        rel = pts - a
        along = rel @ d / length
        off = np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0])
        near = (along > 0.15) & (along < 0.85) & (off <= max(1.5, 0.03 * length))
        if near.sum() < 5:
            return quad
        vx, vy, x0, y0 = cv2.fitLine(pts[near].astype(np.float32), cv2.DIST_HUBER, 0, 0.01,
                                     0.01).ravel()
        lines.append(np.cross([x0, y0, 1.0], [x0 + vx, y0 + vy, 1.0]))
    corners = []
    for i in range(4):  # corner i joins side i-1 and side i
        x = np.cross(lines[i - 1], lines[i])
        if abs(x[2]) < 1e-9:
            return quad
        corners.append(x[:2] / x[2])
    out = np.asarray(corners)
    side = float(np.mean(np.linalg.norm(quad - np.roll(quad, -1, axis=0), axis=1)))
    return out if np.abs(out - quad).max() <= 0.1 * side else quad


def blobs(mask: np.ndarray, min_area: int = 150) -> list[Blob]:
    """Connected regions (8-connected) with at least `min_area` pixels, largest first."""
    n, labels, stats, cents = cv2.connectedComponentsWithStats(
        mask.astype(np.uint8), connectivity=8)
    out: list[Blob] = []
    for i in range(1, n):
        x, y, w, h, count = (int(s) for s in stats[i])
        if count < min_area:
            continue
        region = labels == i
        crop = region[y:y + h, x:x + w].astype(np.uint8)
        contours, _ = cv2.findContours(crop, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        pts = np.vstack(contours)
        hull_area = max(cv2.contourArea(cv2.convexHull(pts)), 1.0)
        (_, _), (rw, rh), _ = cv2.minAreaRect(pts)
        # Pixel counts include the outline's pixels while contour areas run through their
        # centres, so both ratios use the pixel count against areas grown by half a pixel.
        rect_area = max((rw + 1.0) * (rh + 1.0), 1.0)
        hull_px = hull_area + 0.5 * cv2.arcLength(cv2.convexHull(pts), True) + 1.0
        out.append(Blob(
            area=float(sum(cv2.contourArea(c) for c in contours)),
            bbox=(x, y, x + w, y + h),
            centroid=(float(cents[i][0]), float(cents[i][1])),
            solidity=min(count / hull_px, 1.0),
            rectangularity=min(count / rect_area, 1.0),
            pixels=count,
            mask=region,
        ))
    out.sort(key=lambda b: -b.pixels)
    return out
