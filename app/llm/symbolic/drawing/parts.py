"""One part of a drawing as the decoder sees it (Blob), the parts found in a drawing (Found), and
the figures read from a part's pixels: its colour from its brightest large face, its thickness
from its darker side faces (a plate shows almost none)."""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from app.vision.colors import name_of_rgb


@dataclass
class Blob:
    """One part found in the drawing, in pixel coordinates of the (possibly downscaled) image."""

    bbox: tuple[int, int, int, int]  # x0, y0, x1, y1 (exclusive)
    area: int
    cy: float  # centroid row
    color: str
    thickness: float  # side-face thickness / width; ~0 for plates
    mask: np.ndarray | None = field(default=None, repr=False)  # bbox crop of the part's pixels

    def full_mask(self, shape: tuple[int, int]) -> np.ndarray:
        """The part's pixels in an image of the given shape."""
        out = np.zeros(shape, bool)
        x0, y0, x1, y1 = self.bbox
        out[y0:y1, x0:x1] = self.mask
        return out


@dataclass
class Found:
    """The parts in a drawing and the figures that say whether it was a drawing at all."""

    blobs: list[Blob]
    noise: float  # spread of the paper around its fitted background, grey levels
    ink: float  # fraction of the image that differs from the paper
    solid: float  # fraction of that ink left after the opening that removes lines


def describe(crop: np.ndarray, mask: np.ndarray, offset: tuple[int, int]) -> Blob:
    """Colour and shape figures of one part from its pixels."""
    ys, xs = np.nonzero(mask)
    x0, y0 = offset[0] + int(xs.min()), offset[1] + int(ys.min())
    bbox = (x0, y0, offset[0] + int(xs.max()) + 1, offset[1] + int(ys.max()) + 1)
    m8 = mask.astype(np.uint8)
    # A median filter first, so sensor-like noise does not read as a darker side face.
    smooth = cv2.medianBlur(np.ascontiguousarray(crop), 5)
    val = max_channel(smooth).astype(np.int32)
    # The colour is read away from the rim (antialiasing, outline).
    inner = cv2.erode(m8, np.ones((7, 7), np.uint8)) > 0
    if inner.sum() < 20:
        inner = mask
    top, tol = brightest_face(val, inner)
    bright = inner & (np.abs(val - top) <= tol)
    if not bright.any():  # a face of one tone the median filter moved off its own histogram
        bright = inner
    colour = _colour_name(np.median(smooth[bright], axis=0))
    # Side faces are darker regions; one-pixel rims left by antialiasing are opened away.
    side = _side_faces(val, mask)
    if side is None:  # no outlines between the faces: tell them by tone alone
        side_px = (mask & (val < top - tol) & (val >= 0.45 * top)).astype(np.uint8)
        side = cv2.morphologyEx(side_px, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)) > 0
    bw, bh = bbox[2] - bbox[0], bbox[3] - bbox[1]
    area = int(mask.sum())
    if area / float(bw * bh) > 0.93:
        # A rectangle is a front view, where height is thickness (or a tall box: boxy anyway).
        # Not lower: a wide thin plate drawn in cabinet oblique fills ~86 % of its box.
        thickness = bh / bw
    elif side.sum() < 0.04 * area:
        # A top face alone: its side faces are too thin to survive the opening, i.e. a plate.
        thickness = 0.0
    else:
        thickness = float(side.sum()) / float(bw * bw)  # (side area / width) / width
    crop_mask = mask[ys.min():ys.max() + 1, xs.min():xs.max() + 1]
    return Blob(bbox, area, float(ys.mean() + offset[1]), colour, float(thickness), crop_mask)


def describe_mask(rgb: np.ndarray, mask: np.ndarray) -> Blob | None:
    """describe() of the part under a mask of the whole image; None for an empty mask."""
    if not mask.any():
        return None
    x, y, w, h = cv2.boundingRect(mask.astype(np.uint8))
    return describe(rgb[y:y + h, x:x + w], mask[y:y + h, x:x + w], (x, y))


def max_channel(rgb: np.ndarray) -> np.ndarray:
    """The brightest channel per pixel (a face's tone); numpy's max over the last axis of an
    interleaved image is ten times slower than two elementwise maxima."""
    return np.maximum(np.maximum(rgb[..., 0], rgb[..., 1]), rgb[..., 2])


def _side_faces(val: np.ndarray, mask: np.ndarray) -> np.ndarray | None:
    """The side faces as whole pieces between outline strokes: the pieces darker than the
    brightest one. By pieces rather than by tone, so that a top face filled with a gradient
    does not count its darker end as a side. None when the outlines do not cut out faces."""
    tone = float(np.percentile(val[mask], 90))
    stroke = (val < 0.5 * tone) if tone >= 90 else (val > tone + 45)
    n, labels, stats, _ = cv2.connectedComponentsWithStats((mask & ~stroke).astype(np.uint8), 4)
    area = int(mask.sum())
    big = [i for i in range(1, n) if stats[i, cv2.CC_STAT_AREA] >= max(12, 0.015 * area)]
    if len(big) < 2:
        return None
    medians = {i: float(np.median(val[labels == i])) for i in big}
    top = max(medians.values())
    sides = [i for i in big if 0.35 * top <= medians[i] < 0.9 * top]
    return np.isin(labels, sides) if sides else np.zeros_like(mask)


def _colour_name(rgb: np.ndarray) -> str:
    """name_of_rgb, with charcoal (a grey darker than any drawing's mid grey) called black:
    drawings lift black faces off pure black so that their shading still shows."""
    name = name_of_rgb(tuple(int(c) for c in rgb))
    return "black" if name == "gray" and float(np.max(rgb)) < 80 else name


def brightest_face(val: np.ndarray, region: np.ndarray) -> tuple[float, float]:
    """Tone (max channel) and tolerance of the brightest face: the brightest tone whose pixels
    form a solid region of at least 12% of the part (light outlines are lines, not regions)."""
    values = val[region]
    hist = np.bincount(np.clip(values, 0, 255), minlength=256)
    cum = np.concatenate([[0], np.cumsum(hist)])
    need = 0.12 * len(values)
    kernel = np.ones((5, 5), np.uint8)
    t = 255
    while t >= 0:
        tol = max(4, int(0.06 * t))
        lo, hi = max(0, t - tol), min(255, t + tol)
        if cum[hi + 1] - cum[lo] >= need:
            window = np.arange(lo, hi + 1)
            centre = float((hist[lo:hi + 1] * window).sum() / max(1, hist[lo:hi + 1].sum()))
            tol_c = max(4.0, 0.06 * centre)
            face = (region & (np.abs(val - centre) <= tol_c)).astype(np.uint8)
            if cv2.morphologyEx(face, cv2.MORPH_OPEN, kernel).sum() >= need:
                return centre, tol_c
            t -= tol  # a line-like tone: skip past it
        else:
            t -= 1
    return float(np.median(values)), 8.0
