"""The parts box of a toy's instruction page: a panel of part thumbnails, each with its count
below ("4x", "1x", "x2"). The counts and the thumbnails' colours are list entries without
names (the figure's parts lend theirs); the box's bounds let the figure drop the thumbnails.

The box is found either as a count row in the page's text (the panel drawn on paper) or as a
rectangular 'part' (a tinted panel the figure took for one) whose own text is such a row.
"""

from __future__ import annotations

import re

import cv2
import numpy as np

from app.llm.symbolic.drawing import ocr
from app.llm.symbolic.drawing.glyphs import text_lines
from app.llm.symbolic.drawing.listing import Entry
from app.llm.symbolic.drawing.parts import describe

_COUNT = re.compile(r"^(?:[x×](\d{1,2})|(\d{1,2})[x×])$", re.I)
Box = tuple[int, int, int, int]


def _counts(lines: list[ocr.TextLine]) -> list[tuple[Box, int]]:
    """Count words ('4x', 'x2') among text lines, each with its own box (a line of several
    counts is split evenly by its words)."""
    out = []
    for ln in lines:
        words = ln.text.replace("×", "x").split()
        qty = [_COUNT.match(w) for w in words]
        if not words or not all(qty) or len(words) > 12:
            continue
        x0, y0, x1, y1 = ln.box
        step = (x1 - x0) / len(words)
        for k, m in enumerate(qty):
            n = int(next(g for g in m.groups() if g))
            out.append(((int(x0 + k * step), y0, int(x0 + (k + 1) * step), y1), n))
    return out


def _row(counts: list[tuple[Box, int]]) -> list[tuple[Box, int]]:
    """The longest run of counts on one baseline, left to right ([] when under two)."""
    best: list[tuple[Box, int]] = []
    for box, _ in counts:
        mid, h = (box[1] + box[3]) / 2, box[3] - box[1]
        row = [c for c in counts if abs((c[0][1] + c[0][3]) / 2 - mid) < 0.5 * h]
        if len(row) > len(best):
            best = row
    return sorted(best, key=lambda c: c[0][0]) if len(best) >= 2 else []


def _thumb_colour(rgb: np.ndarray, area: Box) -> str | None:
    """The colour of the thumbnail drawn in an area of the box: the largest shape that
    differs from the box's fill, outline and faces within it, named as the figure names a
    part's colour (its brightest face: a white lid drawn on cream is white, not its outline)."""
    x0, y0, x1, y1 = area
    crop = np.ascontiguousarray(rgb[max(0, y0):y1, max(0, x0):x1])
    if crop.size == 0:
        return None
    fill = np.median(crop.reshape(-1, 3), axis=0)
    differs = (np.abs(crop.astype(np.int16) - fill).max(axis=2) > 24).astype(np.uint8)
    closed = cv2.morphologyEx(differs, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    contours, _ = cv2.findContours(closed, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return None
    # A thumbnail lies inside its area; what runs into the area's edge is the box's frame or
    # the page beyond it (the area's top is a guess from the counts' spacing).
    inner = [c for c in contours if _clear_of_edges(cv2.boundingRect(c), differs.shape)]
    shape = np.zeros(differs.shape, np.uint8)
    cv2.drawContours(shape, [max(inner or contours, key=cv2.contourArea)], -1, 1, cv2.FILLED)
    shape &= differs  # the box's fill seen through a frame or between blades is not the part
    if shape.sum() < 30:
        return None
    return describe(crop, shape > 0, (0, 0)).color


def _clear_of_edges(rect: tuple[int, int, int, int], shape: tuple[int, ...]) -> bool:
    """Whether a bounding rectangle (x, y, w, h) touches no edge of an image of `shape`."""
    x, y, w, h = rect
    return x > 0 and y > 0 and x + w < shape[1] and y + h < shape[0]


def _read(rgb: np.ndarray, row: list[tuple[Box, int]], top: int | None
          ) -> tuple[Box, list[Entry]]:
    """The box's bounds and its entries, one per count, the colour of the thumbnail above."""
    mids = [(b[0] + b[2]) / 2 for b, _ in row]
    step = float(np.median(np.diff(mids)))
    bottom = max(b[3] for b, _ in row)
    top = int(min(b[1] for b, _ in row) - 1.2 * step) if top is None else top
    found = []
    for (box, n), mid in zip(row, mids, strict=True):
        area = (int(mid - 0.45 * step), top, int(mid + 0.45 * step), box[1] - 1)
        found.append(Entry("", "", n, _thumb_colour(rgb, area), drawn=True))
    complete = all(e.colour for e in found)
    for k, e in enumerate(found, start=1):
        e.item = str(k) if complete else f"b{k}"
    bounds = (int(mids[0] - 0.5 * step), max(0, top), int(mids[-1] + 0.5 * step), bottom)
    return bounds, found


def _in_words(box: Box, lines: list[ocr.TextLine]) -> bool:
    """Whether a count ends or starts a line of words ('GEAR GREEN x2'): other text stands
    on its baseline within three letters of it."""
    h = box[3] - box[1]
    mid = (box[1] + box[3]) / 2
    return any(ln.box != box and abs((ln.box[1] + ln.box[3]) / 2 - mid) < 0.5 * h
               and max(ln.box[0] - box[2], box[0] - ln.box[2]) < 3 * h
               and not all(_COUNT.match(w) for w in ln.text.replace("×", "x").split())
               for ln in lines)


def _column(rgb: np.ndarray, counts: list[tuple[Box, int]]) -> tuple[Box | None, list[Entry]]:
    """A parts box drawn as a column: counts one under another, each thumbnail beside its
    count. Read as a row in the picture turned a quarter, the thumbnails' side up (right of
    the counts, else left), and its bounds turned back."""
    w = rgb.shape[1]
    turned = np.ascontiguousarray(rgb.transpose(1, 0, 2))  # row = the picture's column
    for right in (True, False):
        page = np.ascontiguousarray(turned[::-1]) if right else turned
        row = _row([((b[1], w - b[2], b[3], w - b[0]) if right else (b[1], b[0], b[3], b[2]), n)
                    for b, n in counts])
        if not row:
            return None, []
        (c0, r0, c1, r1), found = _read(page, row, None)
        if sum(e.colour is not None for e in found) >= len(found) / 2:
            box = (w - r1, c0, w - r0, c1) if right else (r0, c0, r1, c1)
            return tuple(int(v) for v in box), found
    return None, []


def parts_box(rgb: np.ndarray, gray: np.ndarray, lines: list[ocr.TextLine],
              parts: list[np.ndarray]) -> tuple[Box | None, list[Entry]]:
    """The parts box's bounds and entries: from a count row in the page's text, else from a
    rectangular part whose own text has one; (None, []) where there is none."""
    counts = _counts(lines)
    row = _row(counts)
    if row:
        return _read(rgb, row, None)
    box, found = _column(rgb, [c for c in counts if not _in_words(c[0], lines)])
    if box is not None:
        return box, found
    for m in parts:
        x, y, w, h = cv2.boundingRect(m.astype(np.uint8))
        if w < 0.2 * gray.shape[1] or h > 0.4 * gray.shape[0]:
            continue
        held = [o for o in parts if o is not m and o[y:y + h, x:x + w].sum() >= 0.9 * o.sum()]
        if len(held) < 2:
            continue  # a panel holds thumbnails; a plain rectangular part is not read again
        inside = np.ones(gray.shape, bool)
        inside[y:y + h, x:x + w] = False
        for o in parts:
            if o is not m:
                inside |= o
        if (m | ~inside)[y:y + h, x:x + w].sum() < 0.8 * w * h:
            continue  # a panel is a filled rectangle, its thumbnails (other parts) included
        boxes, keep = text_lines(gray, inside)
        clean = np.where(keep, gray, 255).astype(np.uint8)
        row = _row(_counts([ln for ln in ocr.read_lines(clean, boxes) if ln.text.strip()]))
        if row:
            bounds, found = _read(rgb, row, y + 2)
            return (x, y, x + w, y + h), found
    return None, []
