"""Leader lines: which part a callout or a label names.

A leader is a thin stroke, darker than whatever it crosses (the paper, or the fill of a part it
passes over), that starts beside its text and runs straight to the part it names. The part is
where the stroke ends (a dot, an arrowhead or just the line's end), which may lie past other
parts the stroke crosses on the way. A part's own outline is a thin stroke too, but it runs
along the border between the part and what lies beside it, where a leader only crosses it.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

CONTRAST = 40  # grey levels a stroke lies below what surrounds it
ALONG_EDGE = 0.6  # a segment with more of its length on parts' borders is an outline
GAP = 3  # pixels a traced stroke may be broken (antialiasing, JPEG) and go on


@dataclass
class Strokes:
    """What leader tracing reads of one drawing: the thin-stroke mask, its straight segments,
    the band along the parts' borders, the parts' label image (0 = no part) and the widest
    stroke it holds."""

    thin: np.ndarray
    segments: np.ndarray
    border: np.ndarray
    owner: np.ndarray
    stroke: int


def thin_strokes(gray: np.ndarray, stroke: int) -> np.ndarray:
    """Pixels of strokes narrower than about `stroke` pixels and darker than their
    surroundings: a black-hat (closing minus image), so a wide dark fill is no stroke while a
    line drawn over it is."""
    k = 2 * max(3, stroke) + 1
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    return cv2.morphologyEx(gray, cv2.MORPH_BLACKHAT, kernel) >= CONTRAST


def strokes(gray: np.ndarray, parts: list[np.ndarray], text_h: int) -> Strokes:
    """The leader-tracing view of a drawing whose text lines are `text_h` pixels high."""
    stroke = max(3, text_h // 3)
    thin = thin_strokes(gray, stroke)
    segs = cv2.HoughLinesP(thin.astype(np.uint8), 1, np.pi / 180, threshold=max(20, 2 * text_h),
                           minLineLength=max(20, 3 * text_h), maxLineGap=GAP)
    segs = np.zeros((0, 4), np.int32) if segs is None else segs.reshape(-1, 4)
    owner = np.zeros(gray.shape, np.int32)
    for i, m in enumerate(parts):
        owner[m.astype(bool) & (owner == 0)] = i + 1
    # Where a 7 px window holds two owners (a part and the paper, or two parts) is a border.
    win = np.ones((7, 7), np.uint8)
    as_float = owner.astype(np.float32)
    border = cv2.dilate(as_float, win) != cv2.erode(as_float, win)
    return Strokes(thin, segs, border, owner, stroke)


def leader_target(seen: Strokes, box: tuple[int, int, int, int]) -> int | None:
    """Index of the part the leader from a text box ends on, or None when no leader starts
    beside the box."""
    x0, y0, x1, y1 = box
    reach = int(3.5 * max(4, y1 - y0))  # a balloon's ring, or the gap to a label's leader
    h, w = seen.thin.shape
    X0, Y0, X1, Y1 = max(0, x0 - reach), max(0, y0 - reach), min(w, x1 + reach), min(h, y1 + reach)
    found = []  # (how far from the box it starts, -length, start, end)
    t = np.linspace(0.0, 1.0, 32)
    for sx, sy, ex, ey in seen.segments:
        for (ax, ay), (bx, by) in (((sx, sy), (ex, ey)), ((ex, ey), (sx, sy))):
            gap, length = _off_box(box, ax, ay), float(np.hypot(bx - ax, by - ay))
            # It starts beside the text and leads away from it (the first stretch of a leader
            # that crosses a thick outline may end inside the window).
            if not (X0 <= ax <= X1 and Y0 <= ay <= Y1) or \
                    _off_box(box, bx, by) < gap + 0.5 * length:
                continue
            along = seen.border[np.round(ay + t * (by - ay)).astype(int),
                                np.round(ax + t * (bx - ax)).astype(int)]
            if along.mean() <= ALONG_EDGE:
                found.append((gap, -length, (ax, ay), (bx, by)))
    if not found:
        return None
    # A leader starts at its own text; the window may also hold the start of a neighbouring
    # callout's leader, which starts farther off. Of the nearest starts, the longest line.
    nearest = min(f[0] for f in found)
    best = min((f for f in found if f[0] <= nearest + 0.5 * (y1 - y0)), key=lambda f: f[1])
    start, end = np.array(best[2], float), np.array(best[3], float)
    direction = (end - start) / max(float(np.linalg.norm(end - start)), 1e-6)
    tip = stroke_end(seen.thin, end, direction, max(GAP, 2 * seen.stroke))
    return part_at(seen.owner, tip, direction, max(6, reach // 3))


def _off_box(box: tuple[int, int, int, int], x: float, y: float) -> float:
    """How far a point lies outside a box (0 inside it)."""
    return float(np.hypot(max(box[0] - x, 0, x - box[2]), max(box[1] - y, 0, y - box[3])))


def stroke_end(thin: np.ndarray, end: np.ndarray, direction: np.ndarray,
               gap: int) -> np.ndarray:
    """Where a straight stroke stops: walk on from a segment's far end along its direction
    while the stroke goes on, across breaks of up to `gap` pixels (a thick outline it
    crosses, antialiasing). The walk steps sideways onto the stroke when it drifts off by a
    pixel: a short segment's angle is a little off the line's."""
    h, w = thin.shape
    side = np.array([-direction[1], direction[0]])
    p, last = end.copy(), end.copy()
    miss, walked = 0, 0
    while miss <= gap:
        p, walked = p + direction, walked + 1
        # Drift within a couple of degrees of the segment: more is another line (an edge).
        for q in (p, p + side, p - side):
            x, y = int(round(q[0])), int(round(q[1]))
            off = abs(float(np.dot(q - end, side)))
            if 0 <= x < w and 0 <= y < h and thin[y, x] and off <= 1.5 + 0.04 * walked:
                p, last, miss = q, q.copy(), 0
                break
        else:
            if not (0 <= p[0] < w and 0 <= p[1] < h):
                break
            miss += 1
    return last


def part_at(owner: np.ndarray, tip: np.ndarray, direction: np.ndarray,
            ahead: int) -> int | None:
    """The part under a leader's tip (the one most of a small window around it shows), else
    the first part straight ahead within `ahead` pixels: a stroke drawn as dark as the part
    it enters vanishes on it, at its edge."""
    h, w = owner.shape
    x, y = int(round(tip[0])), int(round(tip[1]))
    window = owner[max(0, y - 4):y + 5, max(0, x - 4):x + 5]
    counts = np.bincount(window.ravel(), minlength=1)
    counts[0] = 0
    if counts.any():
        return int(counts.argmax()) - 1
    for step in range(1, ahead + 1):
        q = tip + step * direction
        qx, qy = int(round(q[0])), int(round(q[1]))
        if not (0 <= qx < w and 0 <= qy < h):
            break
        if owner[qy, qx]:
            return int(owner[qy, qx]) - 1
    return None
