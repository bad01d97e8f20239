"""What in a drawing is not a part: callout balloons, parts-list cells, text blocks, bold words and
ruled tables (parts lists)."""

from __future__ import annotations

import cv2
import numpy as np

from app.llm.symbolic.drawing import ocr
from app.llm.symbolic.drawing.glyphs import ink_dark
from app.llm.symbolic.drawing.parts import Blob

MAX_TABLE = 0.3  # of the sheet: a larger ruled grid is grid paper, not a parts list
WORD_CONF = 30  # Tesseract confidence at which a line-high region reads as a word


def is_annotation(blob: Blob, gray: np.ndarray, paper: str = "white") -> bool:
    """Callout balloons (round, a number inside), parts-list cells (upright rectangles with text
    inside) and text blocks (many glyphs) are not parts."""
    m = blob.mask.astype(np.uint8)
    x0, y0, x1, y1 = blob.bbox
    # Bold lettering survives the opening as a row of letter-sized pieces.
    n, _, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    letters = [a for x, y, w, h, a in stats[1:] if h <= 48 and w <= 1.6 * h + 4 and a >= 30]
    if len(letters) >= 4 and sum(letters) >= 0.6 * blob.area:
        return True
    if y1 - y0 <= 48 and blob.color in ("black", "gray") and _a_word(gray[y0:y1, x0:x1], m):
        return True
    if _a_line_of_text(gray[y0:y1, x0:x1], m):
        return True
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    filled = cv2.drawContours(np.zeros_like(m), contours, -1, 1, cv2.FILLED)
    if _a_balloon(gray[y0:y1, x0:x1], filled, contours, blob.area / gray.size):
        return True  # a balloon of any fill (a coloured one, a blueprint's)
    if blob.color not in _paper_colours(paper):  # cells and text boxes are paper inside
        return False
    dark = (gray[y0:y1, x0:x1] < 110) & (filled > 0)
    n, _, stats, _ = cv2.connectedComponentsWithStats(dark.astype(np.uint8), connectivity=8)
    # A glyph inks a fair share of its box; a piece of a thin slanted outline does not.
    boxes = [w * h for x, y, w, h, a in stats[1:] if 5 <= h <= 40 and w <= 1.6 * h + 4
             and a >= max(8, 0.15 * w * h) and x > 0 and y > 0 and x + w < m.shape[1]
             and y + h < m.shape[0]]
    upright = blob.area >= 0.9 * (x1 - x0) * (y1 - y0)
    # Text fills its cell; a few dark bits on a large white part (a hole, a leader's dot, the
    # pieces of a line-art face's inner lines) are the part's own drawing. A ruled block of
    # many small glyphs is a table, however much paper its cells leave.
    glyphs = len(boxes) if sum(boxes) >= 0.04 * blob.area or (upright and len(boxes) >= 8) \
        else 0
    c = max(contours, key=cv2.contourArea)
    _, radius = cv2.minEnclosingCircle(c)
    round_ = cv2.contourArea(c) >= 0.8 * np.pi * radius ** 2  # a leader or digit nicks it
    if glyphs >= 3 or (round_ and blob.area < 0.01 * gray.size):  # a small white disc: a balloon
        return True
    if glyphs == 0:
        return False
    return round_ or blob.area >= 0.95 * (x1 - x0) * (y1 - y0)


def reads_as_words(blob: Blob, gray: np.ndarray) -> bool:
    """Whether a low, wide region is a word that blur thickened into one solid piece (a label
    on a photographed page): Tesseract reads a word of three letters or more in it, where a
    plate seen edge-on gives no letters. Only line-high regions are read (speed)."""
    x0, y0, x1, y1 = blob.bbox
    h, w = y1 - y0, x1 - x0
    if h > min(48, 0.06 * gray.shape[0]) or w < 2 * h or blob.area > 0.01 * gray.size:
        return False
    line = ocr.read_lines(gray, [ocr.TextLine((x0, y0, x1, y1))])[0]
    words = [t for t in line.text.split() if sum(c.isalpha() for c in t) >= 3]
    return bool(words) and line.conf >= WORD_CONF


def is_shadow(blob: Blob, gray: np.ndarray) -> bool:
    """Whether a grey region is a soft shadow on the floor (CAD renders): its rim fades over
    many pixels, where a part's rim is an outline or a sharp step of its fill."""
    if blob.color not in ("gray", "silver", "black", "white"):
        return False
    x0, y0, x1, y1 = blob.bbox
    pad = 6
    X0, Y0 = max(0, x0 - pad), max(0, y0 - pad)
    crop = gray[Y0:y1 + pad, X0:x1 + pad].astype(np.float32)
    mask = np.zeros(crop.shape, np.uint8)
    mask[y0 - Y0:y1 - Y0, x0 - X0:x1 - X0] = blob.mask
    rim = (cv2.dilate(mask, np.ones((3, 3), np.uint8)) > 0) & (cv2.erode(mask, np.ones(
        (3, 3), np.uint8)) == 0)
    if rim.sum() < 20:
        return False
    grad = np.hypot(cv2.Sobel(crop, cv2.CV_32F, 1, 0), cv2.Sobel(crop, cv2.CV_32F, 0, 1)) / 8
    inside = float(np.median(crop[cv2.erode(mask, np.ones((5, 5), np.uint8)) > 0])) \
        if cv2.erode(mask, np.ones((5, 5), np.uint8)).any() else float(np.median(crop[mask > 0]))
    outside = float(np.median(crop[cv2.dilate(mask, np.ones((9, 9), np.uint8)) == 0])) \
        if (cv2.dilate(mask, np.ones((9, 9), np.uint8)) == 0).any() else inside
    contrast = outside - inside  # a shadow is darker than the floor it falls on
    # A step over one pixel has a gradient of about the contrast; a shadow's fade spreads it
    # over five or more. A shadow darkens the floor; it is never near black on it.
    return 8 <= contrast <= 120 and float(np.percentile(grad[rim], 75)) < 0.2 * contrast


def _a_balloon(gray: np.ndarray, filled: np.ndarray, contours: list, share: float) -> bool:
    """Whether a small round region is a callout balloon: a disc (of any fill: a coloured or
    dark balloon on a blueprint) with a digit or letter of contrasting tone inside."""
    c = max(contours, key=cv2.contourArea)
    _, radius = cv2.minEnclosingCircle(c)
    if share >= 0.01 or cv2.contourArea(c) < 0.7 * np.pi * radius ** 2:
        return False  # (a leader running into the ring makes the enclosing circle larger)
    inside = cv2.erode(filled, np.ones((3, 3), np.uint8)) > 0
    tone = float(np.median(gray[inside])) if inside.any() else 128.0
    mark = (np.abs(gray.astype(np.int16) - tone) > 60) & inside
    n, _, stats, _ = cv2.connectedComponentsWithStats(mark.astype(np.uint8), connectivity=8)
    return any(0.2 * radius <= h <= 1.4 * radius and a >= 8 for _, _, _, h, a in stats[1:])


def _a_line_of_text(gray: np.ndarray, mask: np.ndarray) -> bool:
    """Whether a low, wide region is a line of lettering blurred into one piece (a title on a
    photographed page): across its middle rows the ink switches on and off letter by letter,
    where a part's fill runs from one edge to the other."""
    h, w = mask.shape
    if h > 48 or w < 2.5 * h:
        return False
    dark = gray < float(np.percentile(gray[mask > 0], 60)) + 25 if mask.any() else gray < 110
    rows = dark[h // 3:max(h // 3 + 1, 2 * h // 3)].astype(np.int8)
    switches = np.abs(np.diff(rows, axis=1)).sum(axis=1)
    return float(np.median(switches)) >= max(8.0, 0.12 * w)


def _a_word(gray: np.ndarray, mask: np.ndarray) -> bool:
    """Whether a short dark region is a bold word whose letters the opening merged (a title
    set tight, "TRAY" in a wide bold face): in the unopened ink it is still three or more
    letter-high pieces side by side, none of them most of the region; a part is one piece."""
    ink = ((gray < 110) & (cv2.dilate(mask, np.ones((3, 3), np.uint8)) > 0)).astype(np.uint8)
    n, _, stats, _ = cv2.connectedComponentsWithStats(ink, connectivity=8)
    h = mask.shape[0]
    pieces = [a for _, _, _, ph, a in stats[1:] if ph >= 0.6 * h and a >= 8]
    return len(pieces) >= 3 and max(pieces) <= 0.7 * sum(pieces)


def ruled_tables(rgb: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Boxes of ruled tables (parts lists): at least four horizontal rules with the same ends,
    crossed by at least two vertical rules from the first to the last. Part outlines never rule
    a grid like that."""
    # Rules thinner than a pixel after downscaling are grey, not black: a generous threshold,
    # and only thin strokes count (a dark face is not a stack of rules).
    gray = ink_dark(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))  # a blueprint's rules are light
    dark = (gray < 160).astype(np.uint8)
    long_ = max(40, dark.shape[1] // 25)
    horiz = cv2.morphologyEx(dark, cv2.MORPH_OPEN, np.ones((1, long_), np.uint8))
    horiz &= 1 - cv2.morphologyEx(horiz, cv2.MORPH_OPEN, np.ones((6, 1), np.uint8))
    vert = cv2.morphologyEx(dark, cv2.MORPH_OPEN, np.ones((max(12, long_ // 3), 1), np.uint8))
    vert &= 1 - cv2.morphologyEx(vert, cv2.MORPH_OPEN, np.ones((1, 6), np.uint8))
    n, _, stats, _ = cv2.connectedComponentsWithStats(horiz, connectivity=8)
    rules = sorted((int(x), int(y), int(x + w), int(y + h)) for x, y, w, h, _ in stats[1:])
    out, used = [], set()
    for i, (x0, _, x1, _) in enumerate(rules):
        if i in used:
            continue
        same = [j for j, r in enumerate(rules) if abs(r[0] - x0) <= 4 and abs(r[2] - x1) <= 4]
        if len(same) < 4:
            continue
        used.update(same)
        y0, y1 = min(rules[j][1] for j in same), max(rules[j][3] for j in same)
        cols = vert[y0:y1, x0:x1].sum(axis=0) >= 0.9 * (y1 - y0)
        if _runs(cols) >= 2 and _paper_inside(gray, (x0, y0, x1, y1)):
            out.append((x0, y0, x1, y1))
    # A table whose rules run into a part's outline: the whole joined grid, checked the same way.
    rules_mask = cv2.dilate(horiz | vert, np.ones((3, 3), np.uint8))
    n, _, stats, _ = cv2.connectedComponentsWithStats(rules_mask, connectivity=8)
    for x, y, w, h, _ in stats[1:]:
        if w < long_ or h < 12:
            continue
        rows = horiz[y:y + h, x:x + w].sum(axis=1) >= 0.95 * w
        cols = vert[y:y + h, x:x + w].sum(axis=0) >= 0.95 * h
        box = (int(x), int(y), int(x + w), int(y + h))
        if _runs(rows) >= 4 and _runs(cols) >= 2 and _paper_inside(gray, box):
            out.append(box)
    # Grid paper rules the whole sheet: a parts list is a block beside the figure.
    return [b for b in out if (b[2] - b[0]) * (b[3] - b[1]) <= MAX_TABLE * gray.size]


def _paper_inside(gray: np.ndarray, box: tuple[int, int, int, int]) -> bool:
    """Whether a box is mostly light: a table's cells are paper with a little text in them."""
    x0, y0, x1, y1 = box
    return float((gray[y0:y1, x0:x1] > 190).mean()) >= 0.6


def _runs(flags: np.ndarray) -> int:
    """How many separate runs of True a 1-D array holds (one rule may be several px thick)."""
    f = flags.astype(np.int8)
    return int(((f[1:] - f[:-1]) == 1).sum() + f[0])


def drop_tables(blobs: list[Blob], paper: str = "white") -> list[Blob]:
    """Drop the cells of a ruled table: light upright rectangles, three or more in a row or a
    column with the same edges (a parts list). Parts in an exploded view are not laid out so."""
    cells = [b for b in blobs if b.color in _paper_colours(paper)
             and b.area >= 0.93 * (b.bbox[2] - b.bbox[0]) * (b.bbox[3] - b.bbox[1])]

    def lined_up(a: Blob, b: Blob) -> bool:
        same_row = abs(a.bbox[1] - b.bbox[1]) <= 3 and abs(a.bbox[3] - b.bbox[3]) <= 3
        same_col = abs(a.bbox[0] - b.bbox[0]) <= 3 and abs(a.bbox[2] - b.bbox[2]) <= 3
        return same_row or same_col

    table = {id(a) for a in cells if sum(lined_up(a, b) for b in cells if b is not a) >= 2}
    return [b for b in blobs if id(b) not in table]


def drop_frames(blobs: list[Blob], paper: str = "white") -> list[Blob]:
    """Drop boxes drawn around other parts, and what they hold, when parts stand outside
    them too: a toy instruction's parts box (thumbnails with "2x" beside them), a detail
    view's frame. A part never holds two or more whole parts inside its own outline while
    the figure's other parts stand outside it."""
    dropped: set[int] = set()
    for frame in blobs:
        if frame.color not in _paper_colours(paper) or id(frame) in dropped:
            continue
        x0, y0, x1, y1 = frame.bbox
        m = frame.mask.astype(np.uint8)
        contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        outline = cv2.drawContours(np.zeros_like(m), contours, -1, 1, cv2.FILLED) > 0
        held = [b for b in blobs if b is not frame and _inside(b, frame.bbox, outline)]
        outside = [b for b in blobs if b is not frame and b not in held]
        if len(held) >= 2 and len(outside) >= 2:
            dropped |= {id(frame), *(id(b) for b in held)}
    return [b for b in blobs if id(b) not in dropped]


def _inside(b: Blob, box: tuple[int, int, int, int], outline: np.ndarray) -> bool:
    """Whether a part lies wholly within another's filled outline (bbox-cropped)."""
    x0, y0, x1, y1 = box
    bx0, by0, bx1, by1 = b.bbox
    if bx0 < x0 or by0 < y0 or bx1 > x1 or by1 > y1:
        return False
    ys, xs = np.nonzero(b.mask)
    return bool(outline[ys + by0 - y0, xs + bx0 - x0].mean() >= 0.95)


def _paper_colours(paper: str) -> tuple[str, ...]:
    """Colours of regions closed by lines on this page: white or silver, and the paper's own
    colour (a blueprint's table cells and balloons are blue inside)."""
    return ("white", "silver", paper)
