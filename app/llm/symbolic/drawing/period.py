"""Touching copies told apart by translation: a row of identical parts drawn touching (cells,
gears stacked, antennas side by side, drawers) is one shape repeated at a fixed step, outlines
included, so the region's outline strokes match themselves when shifted by that step. The step
is the strongest peak of the strokes' autocorrelation away from zero; how far the region
overlaps itself at that shift says how many copies there are (N copies overlap by (N-1)/N). A
single part's strokes (its face edges) do not repeat like that, and details on one face (vent
slots, keys) repeat at a step far shorter than the part.

This is the last resort of drawing/instances.py, after the face rules found nothing to split."""

from __future__ import annotations

import cv2
import numpy as np

MIN_MATCH = 0.5  # of the strokes that lie on strokes again after the shift
MIN_PEAK = 0.25  # of the strokes: how much better the step matches than half of it
MIN_STEP = 0.15  # of the region's extent that way: shorter repeats are details on one face
MIN_STEP_PX = 8  # px: and never shorter than this
MAX_COPIES = 8
SNAP = 0.12  # how far (in copies) the overlap may sit from a whole number of copies
MIN_SIDE = 24  # px: smaller regions are not searched
MIN_OUTLINE = 0.15  # of the outline that must land on lines again after the shift


def _autocorrelation(a: np.ndarray) -> np.ndarray:
    """Circular autocorrelation of a 2-D array padded to twice its size (no wrap-around)."""
    h, w = a.shape
    size = (cv2.getOptimalDFTSize(2 * h), cv2.getOptimalDFTSize(2 * w))
    padded = np.zeros(size, np.float32)
    padded[:h, :w] = a
    spectrum = cv2.dft(padded, flags=cv2.DFT_COMPLEX_OUTPUT)
    power = cv2.mulSpectrums(spectrum, spectrum, 0, conjB=True)
    return cv2.idft(power, flags=cv2.DFT_REAL_OUTPUT | cv2.DFT_SCALE)


def _shifted(a: np.ndarray, dy: int, dx: int) -> np.ndarray:
    """The array moved by (dy, dx), zeros shifted in."""
    out = np.zeros_like(a)
    h, w = a.shape
    ys, yd = (slice(0, h - dy), slice(dy, h)) if dy >= 0 else (slice(-dy, h), slice(0, h + dy))
    xs, xd = (slice(0, w - dx), slice(dx, w)) if dx >= 0 else (slice(-dx, w), slice(0, w + dx))
    out[yd, xd] = a[ys, xs]
    return out


def repeat_step(strokes: np.ndarray, region: np.ndarray) -> tuple[int, int] | None:
    """The shift (dy, dx) at which the region's strokes best repeat, or None."""
    h, w = region.shape
    if min(h, w) < MIN_SIDE // 2 or max(h, w) < MIN_SIDE or not strokes.any():
        return None
    corr = _autocorrelation(strokes.astype(np.float32))
    zero = float(corr[0, 0])
    dy = np.fft.fftfreq(corr.shape[0], 1.0 / corr.shape[0]).astype(int)[:, None]
    dx = np.fft.fftfreq(corr.shape[1], 1.0 / corr.shape[1]).astype(int)[None, :]
    length = np.maximum(np.hypot(dy, dx), 1e-6)
    # The region's extent along each shift's direction (its box's, projected).
    extent = (np.abs(dx) * w + np.abs(dy) * h) / length
    near = (length < MIN_STEP * extent) | (length < MIN_STEP_PX)
    # A straight edge matches itself shifted along its length, at any step: a repeat is a
    # peak, matching far better than at half its step (where seams fall mid-copy).
    half = corr[(dy // 2) % corr.shape[0], (dx // 2) % corr.shape[1]]
    peak = corr - half
    # One half-plane: a shift and its opposite match alike.
    peak = np.where(near | (dy < 0) | ((dy == 0) & (dx < 0)), 0.0, peak)
    best = np.unravel_index(int(np.argmax(peak)), corr.shape)
    if zero <= 0 or corr[best] < MIN_MATCH * zero or peak[best] < MIN_PEAK * zero:
        return None
    return int(dy[best[0], 0]), int(dx[0, best[1]])


def _outline_repeats(filled: np.ndarray, strokes: np.ndarray, step: tuple[int, int]) -> float:
    """How much of the region's outline lands on its strokes or outline when shifted by the
    step, the better way round: copies' outlines land on the next copy's (about (N-1)/N of
    it), while a lid's vent slots repeat inside an outline that does not."""
    border = cv2.morphologyEx(filled.astype(np.uint8), cv2.MORPH_GRADIENT,
                              np.ones((3, 3), np.uint8)) > 0
    lines = strokes | border
    total = max(1, int(border.sum()))
    return max(float((border & _shifted(lines, -step[0], -step[1])).sum()),
               float((border & _shifted(lines, step[0], step[1])).sum())) / total


def split_by_repeat(val: np.ndarray, region: np.ndarray, filled: np.ndarray,
                    top_tone: float) -> list[np.ndarray] | None:
    """The region cut into its translated copies, or None when it is not a row of copies."""
    # Strokes: what the region's closed outline holds that is not the part's fill, and on a
    # light part its darkest lines.
    strokes = filled & (~region | (val < 0.5 * top_tone)) if top_tone >= 90 else filled & ~region
    strokes = cv2.dilate(strokes.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    step = repeat_step(strokes & filled, filled)
    if step is None or _outline_repeats(filled, strokes, step) < MIN_OUTLINE:
        return None
    area = float(filled.sum())
    overlap = float((filled & _shifted(filled, *step)).sum()) / area
    count = 1.0 / max(1e-6, 1.0 - overlap)
    copies = int(round(count))
    if copies < 2 or copies > MAX_COPIES or abs(count - copies) > SNAP * copies:
        return None
    # Each pixel goes to the nearest of the copies' centres, one step apart along the row.
    ys, xs = np.nonzero(region)
    centre = np.array([ys.mean(), xs.mean()])
    offsets = (np.arange(copies) - (copies - 1) / 2.0)[:, None] * np.array(step)[None, :]
    seeds = centre[None, :] + offsets
    d = (ys[:, None] - seeds[None, :, 0]) ** 2 + (xs[:, None] - seeds[None, :, 1]) ** 2
    owner = np.argmin(d, axis=1)
    out = []
    for k in range(copies):
        m = np.zeros(region.shape, bool)
        m[ys[owner == k], xs[owner == k]] = True
        out.append(m)
    return out
