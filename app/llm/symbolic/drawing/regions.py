"""Part regions: the pixels that differ from the paper, split into colour families (a hue band for
chromatic pixels, one family for grey/black/white). The shaded faces of one box share a hue
(shading scales RGB, which keeps hue and saturation), so they fall into one family; within a
family, regions closer than a few pixels (the faces, split only by a thin outline) are joined,
while parts separated by the explosion gap stay apart. Every closed region is a face, but paper
seen between filled parts (so line art without fills has parts). Outlines, guide lines and
text are thin and vanish under a morphological opening, so they neither count as parts nor glue
parts together. Touching parts of one hue band are cut apart by tint (drawing/tints.py);
identical parts drawn touching join into one region, which drawing/instances.py splits again.
What is not a part (balloons, tables, text, shadows, frames around parts) is told apart in
drawing/annotations.py."""

from __future__ import annotations

import cv2
import numpy as np

from app.llm.symbolic.drawing.annotations import (
    drop_frames,
    drop_tables,
    is_annotation,
    is_shadow,
    reads_as_words,
    ruled_tables,
)
from app.llm.symbolic.drawing.glyphs import ink_dark
from app.llm.symbolic.drawing.instances import split_instances
from app.llm.symbolic.drawing.page import estimate_background
from app.llm.symbolic.drawing.parts import Found, brightest_face, describe, max_channel
from app.llm.symbolic.drawing.tints import split_by_tint
from app.vision.colors import name_of_rgb

LINE_KERNEL = 5  # px: the opening that removes outlines, guide lines and text strokes
# Hue band edges in degrees, the same as name_of_rgb's: red wraps around 0.
HUE_EDGES = np.array([15, 40, 70, 170, 200, 258, 310, 340], np.float32)
ACHROMATIC = 10  # family id for grey, black, white and silver pixels
# OpenCV hue (0-179, 2 degrees a step) -> family 1-8; band 8 (340 degrees and up) is red again.
_HUE_FAMILY = (np.digitize(np.arange(180) * 2.0, HUE_EDGES) % 8 + 1).astype(np.uint8)
MIN_SOLIDITY = 0.5  # parts are convex-ish; outline rings and text clusters are not
MIN_HALF_THICKNESS = 4.0  # px: a part holds an 8-px disc somewhere; strokes of text do not
ROD_HALF_THICKNESS = 3.5  # px: a small rod is 7 px thick along its length; outlines, 4 at most
# Foreground: difference from the background above this (grey levels). High enough to ignore
# compression halos around text; faint faces (white on white) come back by hole filling.
FG_THRESHOLD = 24.0
CLEAN_PAPER = 1.5  # grey levels of paper noise under which a page is a render, not a photo
LINE_ART_SOLID = 0.25  # ink that keeps less than this under the opening is outlines only


def stroke_half_width(ink: np.ndarray) -> int:
    """The half-width of the drawing's usual stroke: the commonest distance from the middle of
    a run of ink to its edge. Outlines, leaders and text are long, so their width outnumbers
    the spread of widths along the middle lines of filled faces."""
    dist = cv2.distanceTransform(np.pad(ink.astype(np.uint8), 1), cv2.DIST_L2, 3)[1:-1, 1:-1]
    middle = (dist > 0) & (dist >= cv2.dilate(dist, np.ones((3, 3), np.uint8)))
    if not middle.any():
        return 1
    return int(np.bincount(np.round(dist[middle]).astype(np.int64)).argmax())


def _fill_large_holes(fg: np.ndarray, diff: np.ndarray, min_area: int,
                      kernel: int, stroke: int = 1) -> np.ndarray:
    """Foreground plus the large regions it encloses: a face is found by its closed outline
    even when it barely differs from the paper (letter counters are too small to count).

    Every closed region is a face except paper seen through a gap between filled parts: it
    has the paper's own colour and solid part faces all around it, where a line-art face or
    a light face is closed by thin lines, and a white face next to shaded ones differs from
    the paper by a few grey levels. Frames, balloons and table cells closed this way are
    told apart later (annotations.py: the text inside them, the parts they hold). `stroke` is
    the drawing's stroke half-width: what a line closing a face is thinner than, however
    blurred (a photographed page's lines are wider than the opening that removes them)."""
    holes = (~fg).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(holes, connectivity=4)
    h, w = fg.shape
    x, y, bw, bh, area = (stats[:, i] for i in range(5))
    touches = (x == 0) | (y == 0) | (x + bw == w) | (y + bh == h)
    fill = ~touches & (area >= min_area) & (area <= 0.25 * h * w)
    fill[0] = False  # label 0 is the foreground itself
    if not fill.any():
        return fg
    wide = max(kernel, 2 * stroke + 3)
    solid = cv2.morphologyEx(fg.astype(np.uint8), cv2.MORPH_OPEN,
                             np.ones((wide, wide), np.uint8)) > 0
    ring_k = np.ones((2 * kernel + 1, 2 * kernel + 1), np.uint8)
    for i in np.nonzero(fill)[0]:
        x0, y0 = max(0, x[i] - 2 * kernel), max(0, y[i] - 2 * kernel)
        x1, y1 = min(w, x[i] + bw[i] + 2 * kernel), min(h, y[i] + bh[i] + 2 * kernel)
        hole = (labels[y0:y1, x0:x1] == i).astype(np.uint8)
        if np.median(diff[y0:y1, x0:x1][hole > 0]) < 3.0:
            ring = (cv2.dilate(hole, ring_k) > 0) & (hole == 0)
            fill[i] = solid[y0:y1, x0:x1][ring].mean() < 0.2  # not a gap between parts
    return fg | fill[labels]


def colour_families(rgb: np.ndarray) -> np.ndarray:
    """Per-pixel colour family: 1-8 for hue bands, ACHROMATIC for low saturation or value."""
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)  # uint8: H in 2-degree steps, S and V 0-255
    hue, sat, val = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    family = _HUE_FAMILY[hue]
    # Chroma (max - min) rather than saturation alone: saturation is unstable for dark pixels.
    chroma = sat.astype(np.uint16) * val // 255
    family[(sat < 46) | (chroma < 18) | (val < 51)] = ACHROMATIC
    return family


def find_parts(rgb: np.ndarray) -> Found:
    """Every part-sized region of uniform colour family, separated by background gaps, with
    touching copies of one part split apart."""
    h, w = rgb.shape[:2]
    source = rgb
    rgb = cv2.medianBlur(np.ascontiguousarray(rgb), 3)  # pixel noise would fragment the masks
    bg, noise = estimate_background(rgb)
    d = cv2.absdiff(rgb.astype(np.float32), bg)
    diff = np.maximum(np.maximum(d[..., 0], d[..., 1]), d[..., 2])  # 10x faster than max(axis)
    min_area = max(80, int(0.0008 * h * w))
    # Faint parts (white on white) need a low threshold; noisy images a higher one.
    k = LINE_KERNEL if min(h, w) >= 500 else 3  # small drawings: thinner faces, same lines
    ink = diff > max(FG_THRESHOLD, 4.0 * noise)
    open_k = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
    filled_ink = cv2.morphologyEx(ink.astype(np.uint8), cv2.MORPH_OPEN, open_k)
    line_art = filled_ink.sum() < LINE_ART_SOLID * max(1, int(ink.sum()))
    fg = _fill_large_holes(ink, diff, min_area, k, stroke_half_width(ink))
    # A parts list drawn against a part. A clean page is searched as drawn (the median filter
    # wipes out one-pixel rules), a noisy one (a photo) filtered, which keeps its rules whole.
    for x0, y0, x1, y1 in ruled_tables(source if noise < CLEAN_PAPER else rgb):
        fg[y0:y1, x0:x1] = False
    family = colour_families(rgb)
    val_all = max_channel(rgb)
    join_k = cv2.getStructuringElement(cv2.MORPH_RECT, (k + 2, k + 2))
    present = np.bincount(family[fg].ravel(), minlength=ACHROMATIC + 1)
    found: list[tuple[int, int, int, np.ndarray]] = []  # (family, x, y, mask crop)
    solid_px = 0
    for fam in np.nonzero(present >= min_area)[0]:
        full = ((family == fam) & fg).astype(np.uint8)
        fx, fy, fw, fh = cv2.boundingRect(full)  # work on the family's extent only (speed)
        fx0, fy0 = max(0, fx - k), max(0, fy - k)
        raw = full[fy0:fy + fh + k, fx0:fx + fw + k]
        mask = cv2.morphologyEx(raw, cv2.MORPH_OPEN, open_k)
        solid_px += int(mask.sum())
        # Join faces split by an outline: dilate for connectivity, keep the undilated pixels.
        n, labels, stats, _ = cv2.connectedComponentsWithStats(cv2.dilate(mask, join_k), 8)
        for i in range(1, n):
            x, y, bw, bh, _ = stats[i]
            region = labels[y:y + bh, x:x + bw] == i
            sub = region & (mask[y:y + bh, x:x + bw] > 0)
            if sub.sum() < min_area and not (3 * sub.sum() >= min_area and is_rod(sub)):
                continue
            ox, oy = int(x) + fx0, int(y) + fy0
            crop = (slice(oy, oy + bh), slice(ox, ox + bw))
            for kept in _solid_pieces(sub, region, min(min_area, int(sub.sum()))):
                # Describe the unopened pixels of the part: thin side faces count too.
                part = kept & (raw[y:y + bh, x:x + bw] > 0)
                tinted = split_by_tint(rgb[crop], part, min_area) or [part]
                for one in tinted:
                    # Line art draws every face paper-white: no bright top tells copies apart.
                    pieces = [one] if line_art else _instances(val_all[crop], one, min_area)
                    found.extend((int(fam), ox, oy, piece) for piece in pieces)
    found = _drop_outline_remnants(found, (h, w), k + 2)
    blobs = [describe(rgb[y:y + m.shape[0], x:x + m.shape[1]], m, (x, y)) for _, x, y, m in found]
    paper = name_of_rgb(tuple(int(c) for c in np.median(bg.reshape(-1, 3), axis=0)))
    blobs = _parts_only(blobs, source, rgb if not line_art else source, paper)
    inked = int(ink.sum())
    return Found(blobs, noise, inked / float(h * w), solid_px / max(1.0, float(inked)))


def vetted(blobs: list, rgb: np.ndarray) -> list:
    """Of parts found another way (the segmenter's), those these rules do not take for
    balloons, text, tables, shadows or frames."""
    smooth = cv2.medianBlur(np.ascontiguousarray(rgb), 3)
    bg, noise = estimate_background(smooth)
    paper = name_of_rgb(tuple(int(c) for c in np.median(bg.reshape(-1, 3), axis=0)))
    tables = ruled_tables(rgb if noise < CLEAN_PAPER else smooth)
    blobs = [b for b in blobs if not any(_half_inside(b.bbox, t) for t in tables)]
    return _parts_only(blobs, rgb, smooth, paper)


def _half_inside(box: tuple[int, int, int, int], outer: tuple[int, int, int, int]) -> bool:
    """Whether at least half of a box lies inside another."""
    w = min(box[2], outer[2]) - max(box[0], outer[0])
    h = min(box[3], outer[3]) - max(box[1], outer[1])
    return w > 0 and h > 0 and 2 * w * h >= (box[2] - box[0]) * (box[3] - box[1])


def _parts_only(blobs: list, source: np.ndarray, seen: np.ndarray, paper: str) -> list:
    """The blobs that are parts: not balloons, text, tables, shadows or frames. `seen` is the
    image annotations are judged on (line art's own pixels: the median filter would break its
    thin outlines into dashes), `source` the unfiltered one OCR reads (the filter rounds small
    letters away)."""
    gray = cv2.cvtColor(np.ascontiguousarray(seen), cv2.COLOR_RGB2GRAY)
    lettering = ink_dark(gray)  # annotations are found as dark ink on light paper
    kept = [b for b in blobs if not is_annotation(b, lettering, paper)
            and not is_shadow(b, gray)]
    unfiltered = ink_dark(cv2.cvtColor(np.ascontiguousarray(source), cv2.COLOR_RGB2GRAY))
    kept = [b for b in kept if not reads_as_words(b, unfiltered)]
    return drop_frames(drop_tables(kept, paper), paper)


def _instances(val: np.ndarray, part: np.ndarray, min_area: int) -> list[np.ndarray]:
    """The part's region split into its boxes (each cropped to itself is not needed: same crop)."""
    inner = cv2.erode(part.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    if inner.sum() < 2 * min_area:
        return [part]
    top, _ = brightest_face(val.astype(np.int32), inner)
    pieces = split_instances(val, part, top)
    sizes = [int(p.sum()) for p in pieces]
    # Copies of one part are alike in size; a tiny "copy" is a face of the part itself.
    if len(pieces) < 2 or min(sizes) < max(0.5 * min_area, 0.25 * max(sizes)):
        return [part]
    return pieces


def _drop_outline_remnants(found: list[tuple[int, int, int, np.ndarray]], shape: tuple[int, int],
                           reach: int) -> list[tuple[int, int, int, np.ndarray]]:
    """Drop grey strips touching a larger part: where a plate is thinner than its outlines, the
    outlines merge into a dark (or, round a black part, light) strip that belongs to the part,
    not a part of its own. Real parts in an exploded view are separated from their neighbours
    by a gap; touching copies are alike in size."""
    owner = np.zeros(shape, np.int32)
    for idx, (_, x, y, m) in enumerate(found):
        owner[y:y + m.shape[0], x:x + m.shape[1]][m] = idx + 1
    kept = []
    for fam, x, y, m in found:
        # Merged outlines are strips a few line widths thick; a grey leg or block is thicker.
        strip = cv2.distanceTransform(np.pad(m.astype(np.uint8), 1), cv2.DIST_L2, 3).max()
        if fam == ACHROMATIC and strip <= 2.0 * reach:
            y0, x0 = max(0, y - reach), max(0, x - reach)
            y1, x1 = min(shape[0], y + m.shape[0] + reach), min(shape[1], x + m.shape[1] + reach)
            grown = np.zeros((y1 - y0, x1 - x0), np.uint8)
            grown[y - y0:y - y0 + m.shape[0], x - x0:x - x0 + m.shape[1]] = m
            grown = cv2.dilate(grown, np.ones((2 * reach + 1, 2 * reach + 1), np.uint8)) > 0
            neighbours = np.unique(owner[y0:y1, x0:x1][grown])
            # A larger neighbour of another family (a black plate's light outline is grey).
            if any(found[j - 1][3].sum() > m.sum() and found[j - 1][0] != fam
                   or found[j - 1][3].sum() > 4 * m.sum() for j in neighbours if j):
                continue
        kept.append((fam, x, y, m))
    return kept


def _solid_pieces(sub: np.ndarray, region: np.ndarray, min_area: int) -> list[np.ndarray]:
    """The part-shaped pieces of one joined region: the region itself when it is solid, else
    what is thick in it. A part half hidden behind a nearer one shows an L or a sliver (not
    convex, but thick along its arms), and a thick part may touch outlines that merged into
    a strip (a black antenna against a black-outlined cover): opening the region with a
    part-thick disc peels those off and leaves the parts."""
    if _is_solid(sub):
        return [region]
    size = 2 * int(MIN_HALF_THICKNESS) + 1
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    thick = cv2.morphologyEx(sub.astype(np.uint8), cv2.MORPH_OPEN, disc)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(thick, connectivity=8)
    kept = np.zeros(sub.shape, bool)
    for i in np.nonzero(stats[1:, cv2.CC_STAT_AREA] >= min_area)[0] + 1:
        piece = labels == i
        if _is_solid(piece) or _thick_throughout(piece):
            kept |= piece
    if not kept.any():
        return []
    # The disc cuts an occluded part's L at its corner: its arms are still one part.
    return [(cv2.dilate(kept.astype(np.uint8), disc) > 0) & region]


def is_rod(mask: np.ndarray) -> bool:
    """Whether a region is a rod (a shaft, an antenna, a pin): at least three times as long
    as wide and 7 px thick all along. Letters, leaders and arrowheads are thinner or stubbier;
    a rod a third of a part's area is a part (a smaller region is not)."""
    (_, _), (w, h), _ = cv2.minAreaRect(cv2.findNonZero(mask.astype(np.uint8)))
    return max(w, h) >= 3 * max(1.0, min(w, h)) and \
        _thick_throughout(mask, ROD_HALF_THICKNESS)


def _thick_throughout(mask: np.ndarray, half: float = MIN_HALF_THICKNESS + 1) -> bool:
    """Whether a region is part-thick (`half` px from its middle line to its edge) all along
    its middle line (an occluded part's arms), where strokes, rings of outline and text are
    thin somewhere along most of theirs."""
    dist = cv2.distanceTransform(np.pad(mask.astype(np.uint8), 1), cv2.DIST_L2, 3)
    ridge = (dist > 0) & (dist >= cv2.dilate(dist, np.ones((3, 3), np.uint8)))
    return bool(ridge.any()) and float(np.median(dist[ridge])) >= half


def _is_solid(mask: np.ndarray) -> bool:
    """Parts are convex-ish and somewhere thick; outline rings, guide lines and text are not."""
    pts = cv2.findNonZero(mask.astype(np.uint8))
    solidity = float(mask.sum()) / max(cv2.contourArea(cv2.convexHull(pts)), 1.0)
    padded = np.pad(mask.astype(np.uint8), 1)
    thickest = float(cv2.distanceTransform(padded, cv2.DIST_L2, 3).max())
    return solidity >= MIN_SOLIDITY and thickest >= MIN_HALF_THICKNESS
