"""What stands above the table, from a height map (metres above the table per pixel).

A real depth sensor is noisy (more so far away), loses pixels at edges and on dark or shiny
surfaces, and steps in quantised levels; the height map computed from it inherits all three.
`clean_heights` fills the holes from their nearest neighbours, takes a 5x5 median and refits
the table plane (a slightly wrong marker tilt leaves the table sloping by millimetres across
the frame). `standing` and `footprint` then give what stands on the table and the one large
structure that is the product.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

TABLE_BAND_M = 0.015  # pixels this close to the table plane take part in refitting it
STANDING_M = 0.005  # a surface this high above the table stands on it
ROBOT_M = 0.40  # nothing of a product on the table reaches this high: it is the robot
MIN_PRODUCT_PX = 400


@dataclass
class Heights:
    """A cleaned height map and what cleaning measured."""

    h: np.ndarray  # (H, W) float32, metres above the refitted table plane, 5x5 median, no NaN
    raw: np.ndarray  # the same before the median: sharp outlines, the sensor's noise
    missing: np.ndarray  # (H, W) bool, pixels that had no depth
    noise_m: float  # sigma of the raw heights on the bare table, after the refit


def _fill(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Missing pixels take the value of their nearest valid neighbour."""
    missing = ~np.isfinite(h)
    if not missing.any():
        return h.astype(np.float32), missing
    if missing.all():
        return np.zeros(h.shape, np.float32), missing
    _, labels = cv2.distanceTransformWithLabels(missing.astype(np.uint8), cv2.DIST_L2, 3,
                                                labelType=cv2.DIST_LABEL_PIXEL)
    # Labels number the zero (valid) pixels in scan order; map each label to its value.
    values = np.zeros(int(labels.max()) + 1, np.float32)
    valid_labels = labels[~missing]
    values[valid_labels] = h[~missing]
    return values[labels].astype(np.float32), missing


def _table_plane(h: np.ndarray, missing: np.ndarray, step: int = 6) -> np.ndarray | None:
    """(a, b, c) of the plane a*u + b*v + c that the table's pixels lie on, robustly."""
    sub = h[::step, ::step]
    ok = (~missing[::step, ::step]) & (np.abs(sub) < TABLE_BAND_M)
    vs, us = np.nonzero(ok)
    if len(vs) < 500:
        return None
    a = np.column_stack([us * step, vs * step, np.ones(len(us))]).astype(np.float64)
    y = sub[vs, us].astype(np.float64)
    keep = np.ones(len(y), bool)
    for _ in range(3):
        coef, *_ = np.linalg.lstsq(a[keep], y[keep], rcond=None)
        res = np.abs(y - a @ coef)
        keep = res <= max(3.0 * 1.4826 * float(np.median(res[keep])), 5e-4)
    return coef


def smoothed(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A map with its holes (NaN, inf) filled from their nearest neighbours and a 5x5 median
    taken, and where it had holes."""
    filled, missing = _fill(values)
    return cv2.medianBlur(filled, 5), missing


_LAST: list = []  # (heights, Heights): one frame's map is cleaned once however often asked


def clean_heights(heights: np.ndarray) -> Heights:
    """Holes filled, a 5x5 median, the table refitted to height 0; the raw noise measured.

    The result for a read-only map is kept for the next call with the same array."""
    if _LAST and _LAST[0] is heights:
        return _LAST[1]
    filled, missing = _fill(heights)
    coef = _table_plane(filled, missing)
    if coef is not None:
        hh, ww = filled.shape
        plane = (coef[0] * np.arange(ww, dtype=np.float32)[None, :]
                 + coef[1] * np.arange(hh, dtype=np.float32)[:, None] + coef[2])
        filled = filled - plane.astype(np.float32)
    smooth = cv2.medianBlur(filled, 5)
    sub = (slice(None, None, 2), slice(None, None, 2))  # every 4th pixel: enough for a median
    table = (~missing[sub]) & (np.abs(smooth[sub]) < 0.5 * TABLE_BAND_M)
    res = (filled[sub] - smooth[sub])[table]
    noise = 1.4826 * float(np.median(np.abs(res))) if res.size > 100 else 0.0
    out = Heights(h=smooth, raw=filled, missing=missing, noise_m=noise)
    if not heights.flags.writeable:
        _LAST[:] = [heights, out]
    return out


def standing(h: np.ndarray, *, low: float = STANDING_M, high: float = ROBOT_M) -> np.ndarray:
    """Pixels whose surface stands on the table, below the robot's height."""
    return (h > low) & (h < high)


PART_OF_PRODUCT = 0.5  # a structure at least half as large as the largest is the product too


def footprint(stand: np.ndarray, *, min_px: int = MIN_PRODUCT_PX) -> np.ndarray | None:
    """The product's silhouette: the largest standing structure, with any other clear of the
    image border of at least `PART_OF_PRODUCT` its size (a product may show apart in two).

    The robot's links reach in from the border: a structure cut by the border is the product
    only if nothing clear of it is half as large (an arm hanging over the product joins it in
    the image). What stands apart from the product (a tool, a cup, a loose box) is a much
    smaller structure. None when nothing is big enough.
    """
    n, labels, stats, _ = cv2.connectedComponentsWithStats(stand.astype(np.uint8),
                                                           connectivity=8)
    if n < 2:
        return None
    h, w = stand.shape
    x, y, bw, bh, area = (stats[1:, k] for k in range(5))
    inside = (x > 0) & (y > 0) & (x + bw < w) & (y + bh < h)
    big = np.flatnonzero(area >= min_px)
    if not big.size:
        return None
    main = int(big[np.argmax(area[big])])
    clear = big[inside[big]]
    if not inside[main] and clear.size and area[clear].max() >= PART_OF_PRODUCT * area[main]:
        main = int(clear[np.argmax(area[clear])])
    keep = np.zeros(n, bool)
    keep[1 + main] = True
    keep[1 + clear[area[clear] >= PART_OF_PRODUCT * area[main]]] = True
    return keep[labels]
