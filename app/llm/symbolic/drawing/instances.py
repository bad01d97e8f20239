"""Split one colour region of a drawing into the boxes it shows, by outlines and face structure.

Identical parts drawn touching or overlapping join into one region of their colour. What still
tells them apart is how a box is drawn: each is up to three shaded faces inside one outline, the
top the brightest. Outline strokes cut the region into face pieces; every bright piece is the top
of its own box, and the darker pieces (side faces) belong to the top they share the longest
border with. Two bright pieces are one face after all when a side face runs along both of them
(a leader line cut the top in two) or when the stroke between them is much thinner than the
outlines of the part (a leader line, not an outline).

Repeated faces come first (drawing/copies.py): when congruent same-tone faces lie side by side,
they count the copies whatever their tone relative to the others (a row of cells whose fronts are
as bright as their tops, cylinders side by side, drawers stacked). The bright-top rule is the
fallback for regions that show no repeated face.
"""

from __future__ import annotations

import cv2
import numpy as np

from app.llm.symbolic.drawing.copies import copy_groups, filled_region
from app.llm.symbolic.drawing.period import split_by_repeat

TOP_RATIO = 0.87  # a piece this bright relative to the brightest is a top face
TOP_SPREAD = 8.0  # grey levels: and within this of the brightest (copies' tops are alike)
MIN_PIECE = 0.015  # of the region's pixels: smaller pieces are specks between strokes
THIN_STROKE = 0.55  # a separating stroke under this fraction of the outline width is a leader
MAX_GAP = 7.0  # px: pieces farther apart than this do not touch across a stroke


def split_instances(val: np.ndarray, region: np.ndarray, top_tone: float) -> list[np.ndarray]:
    """Masks (same shape as region) of the boxes in one region; [region] when it is one box.

    `val` is the max-channel tone of the crop, `top_tone` the tone of the region's brightest face.
    """
    copies = copy_groups(val, region, top_tone)
    if copies is not None:
        return copies
    tops = _by_tops(val, region, top_tone)
    if len(tops) >= 2:
        return tops
    return split_by_repeat(val, region, filled_region(region), top_tone) or tops


def _by_tops(val: np.ndarray, region: np.ndarray, top_tone: float) -> list[np.ndarray]:
    """The bright-top rule: every bright piece the top of its own box, [region] if one."""
    stroke = (val < 0.5 * top_tone) if top_tone >= 90 else (val > top_tone + 45)
    free = (region & ~stroke).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(free, connectivity=4)
    total = int(region.sum())
    keep = [i for i in range(1, n) if stats[i, cv2.CC_STAT_AREA] >= max(12, MIN_PIECE * total)]
    if len(keep) < 2:
        return [region]
    where = {i: np.nonzero(labels == i) for i in keep}  # each piece's pixels, found once
    tones = {i: float(np.median(val[where[i]])) for i in keep}
    bright = max(tones.values())
    # Copies stand in the same light: their tops share one tone, where a box's own faces
    # (a top and a front lit almost alike) differ by more than a few grey levels.
    tops = [i for i in keep if tones[i] >= max(TOP_RATIO * bright, bright - TOP_SPREAD)]
    sides = [i for i in keep if i not in tops and tones[i] >= 0.35 * bright]
    if len(tops) < 2 or not sides:
        # Without a darker face the drawing is not shaded (flat fills): a bright piece is any
        # face of a box, not the top of one. Flat copies are told by their congruent faces.
        return [region]
    # Distance from every piece, to measure gaps (stroke widths) and shared borders.
    dist = {i: cv2.distanceTransform((labels != i).astype(np.uint8), cv2.DIST_L2, 3)
            for i in tops + sides}
    gap = {(a, b): float(dist[a][where[b]].min()) for a in tops for b in tops + sides
           if a != b}
    outline = [gap[(t, s)] for t in tops for s in sides if gap[(t, s)] <= MAX_GAP]
    ref = float(np.median(outline)) if outline else _outer_stroke(region, free)
    parent = {t: t for t in tops}

    def find(t: int) -> int:
        while parent[t] != t:
            t = parent[t]
        return t

    for i, a in enumerate(tops):
        for b in tops[i + 1:]:
            if gap[(a, b)] < THIN_STROKE * ref:
                parent[find(a)] = find(b)
    owner: dict[int, int] = {}
    for s in sides:
        border = {t: int((dist[t][where[s]] <= ref + 1.5).sum()) for t in tops}
        best = max(border, key=border.get)
        if border[best] == 0:
            continue
        owner[s] = best
        for t, b in border.items():  # a side face along two tops: they are one face
            if t != best and b >= 0.3 * border[best] and b >= 6:
                parent[find(t)] = find(best)
    groups: dict[int, list[int]] = {}
    for t in tops:
        groups.setdefault(find(t), []).append(t)
    for s, t in owner.items():
        groups[find(t)].append(s)
    if len(groups) < 2:
        return [region]
    return _voronoi(region, labels, list(groups.values()))


def _outer_stroke(region: np.ndarray, free: np.ndarray) -> float:
    """Width of the outline around the region: region pixels outside every face piece, per
    pixel of perimeter (used when no side face shows, as in a front view)."""
    contours, _ = cv2.findContours(region.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    perimeter = sum(cv2.arcLength(c, True) for c in contours)
    return max(1.0, float((region & (free == 0)).sum()) / max(perimeter, 1.0))


def _voronoi(region: np.ndarray, labels: np.ndarray, groups: list[list[int]]) -> list[np.ndarray]:
    """Give every region pixel (strokes and specks too) to the nearest group of pieces."""
    dists = []
    for pieces in groups:
        mine = np.isin(labels, pieces)
        dists.append(cv2.distanceTransform((~mine).astype(np.uint8), cv2.DIST_L2, 3))
    nearest = np.argmin(np.stack(dists), axis=0)
    return [region & (nearest == k) for k in range(len(groups))]
