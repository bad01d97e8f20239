"""Telling apart touching parts of one hue band by their tint: an orange motor standing on a
brown housing, a pink lid on a red case. Shading scales a face's RGB, which keeps its
chromaticity (each channel's share of the sum), so the lit and shaded faces of one part share a
tint while two parts of neighbouring colours do not, whatever the light. A region whose bright
enough pixels form two well separated tint clusters is cut along them; a region of one tint
(however shaded) stays whole."""

from __future__ import annotations

import cv2
import numpy as np

MIN_SPLIT = 0.045  # chromaticity distance between cluster centres that makes two tints
SPREAD = 0.3  # each cluster's spread must stay under this share of the distance between them
MIN_SHARE = 0.03  # of the region's pixels: a smaller cluster is a highlight or a speck
OUTER = 0.2  # of a piece's rim on the region's outside: less is a decal or a hole inside a part
MIN_VALUE = 60  # darker pixels have no reliable tint (outlines, deep shadow)
SAMPLE = 3000  # pixels clustered at most (speed)


def chromaticity(rgb: np.ndarray) -> np.ndarray:
    """Per pixel (r, g) shares of r + g + b: unchanged when shading scales the colour."""
    px = rgb.astype(np.float32)
    total = px.sum(axis=-1, keepdims=True) + 1.0
    return (px / total)[..., :2]


def split_by_tint(rgb: np.ndarray, part: np.ndarray, min_area: int) -> list[np.ndarray] | None:
    """The part's region cut into its tints (masks of the region's shape), or None when it
    shows one tint. `rgb` is the region's crop."""
    lit = part & (rgb.max(axis=2) >= MIN_VALUE)
    if lit.sum() < 2 * min_area:
        return None
    chroma = chromaticity(rgb)
    samples = chroma[lit]
    step = max(1, len(samples) // SAMPLE)
    data = np.ascontiguousarray(samples[::step])
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 20, 1e-4)
    cv2.setRNGSeed(0)  # the same drawing decodes the same way every time
    _, labels, centres = cv2.kmeans(data, 2, None, criteria, 2, cv2.KMEANS_PP_CENTERS)
    labels = labels.ravel()
    apart = float(np.linalg.norm(centres[0] - centres[1]))
    shares = np.bincount(labels, minlength=2) / len(labels)
    if apart < MIN_SPLIT or shares.min() < MIN_SHARE:
        return None
    spread = [float(np.median(np.linalg.norm(data[labels == k] - centres[k], axis=1)))
              for k in (0, 1)]
    if max(spread) > SPREAD * apart:
        return None  # one tint drifting (a gradient, a highlight), not two parts
    nearest = np.linalg.norm(chroma[..., None, :] - centres[None, None], axis=-1).argmin(-1)
    return _pieces(part, lit, nearest, min_area)


def _pieces(part: np.ndarray, lit: np.ndarray, nearest: np.ndarray,
            min_area: int) -> list[np.ndarray] | None:
    """Each tint's solid pieces, grown back over the region's dark pixels (its outlines)."""
    open_k = np.ones((5, 5), np.uint8)
    seeds = np.zeros(part.shape, np.int32)
    tint_of = [0]  # seed label -> its tint
    count = 0
    outside = _outside(part)
    for k in (0, 1):
        tint = cv2.morphologyEx((lit & (nearest == k)).astype(np.uint8), cv2.MORPH_OPEN, open_k)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(tint, connectivity=8)
        for i in range(1, n):
            if stats[i, cv2.CC_STAT_AREA] >= min_area and _reaches_out(labels == i, outside):
                count += 1
                seeds[labels == i] = count
                tint_of.append(k)
    if count < 2:
        return None
    # Every pixel of the region goes to the nearest piece (outlines, specks, dark faces).
    _, index = cv2.distanceTransformWithLabels((seeds == 0).astype(np.uint8), cv2.DIST_L2, 3,
                                               labelType=cv2.DIST_LABEL_PIXEL)
    ys, xs = np.nonzero(seeds)
    owner = np.zeros(index.max() + 1, np.int32)
    owner[index[ys, xs]] = seeds[ys, xs]
    tint = np.array(tint_of)[owner[index]]
    pieces = []
    for k in set(tint_of[1:]):
        # A part's faces are one tint joined through the outlines between them.
        mine = part & (tint == k)
        joined = cv2.dilate(mine.astype(np.uint8), np.ones((7, 7), np.uint8))
        n, labels = cv2.connectedComponents(joined, connectivity=8)
        pieces += [p for p in (mine & (labels == i) for i in range(1, n)) if p.sum() >= min_area]
    return pieces if len(pieces) >= 2 else None


def _outside(part: np.ndarray) -> np.ndarray:
    """What lies outside the region once its holes are filled."""
    contours, _ = cv2.findContours(part.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_SIMPLE)
    filled = cv2.drawContours(np.zeros(part.shape, np.uint8), contours, -1, 1, cv2.FILLED)
    return filled == 0


def _reaches_out(piece: np.ndarray, outside: np.ndarray) -> bool:
    """Whether a piece forms a fair share of the region's outer edge (a part beside another)
    rather than lying inside it (a decal, a recess, a window of another tint)."""
    near = cv2.dilate(piece.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
    rim = near & ~piece
    return bool(rim.any()) and float((rim & outside).sum()) >= OUTER * float(rim.sum())
