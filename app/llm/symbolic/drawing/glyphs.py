"""Where a drawing's text is, without OCR: glyph-sized dark components outside the parts,
joined sideways into lines, and the mask of what OCR should see of them."""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

from app.llm.symbolic.drawing import ocr

SMALL_TEXT = 8  # px: a line this tall is text however large the rest (labels under a title)
FINE_TEXT = 10  # px: text lines shorter than this are read from the picture at full size
FINER = 1.25  # how much larger the full-size picture must be to be worth decoding
MAX_LINES = 160  # more text boxes than this is not a drawing's labels: read none
MAX_ROWS = 40  # nor more rows of text than this (a page of prose); a 4-column parts
# list of 8 rows is 32 boxes in 8 rows
STRONG = 110  # grey below which a pixel is surely ink
SURE_STEP = 90  # grey levels below the paper around it at which a pixel is surely ink
SOFT = 170  # grey below which a pixel touching ink is ink too (antialiased strokes)


def _ink(gray: np.ndarray, occupied: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """Components of ink outside the parts: pixels darker than the middle between the paper
    and the darkest ink around them, in components that hold a surely dark pixel. Small
    antialiased letters ('s' of a 9 px word) fall apart at the strong threshold alone and
    would cut their word in two; a dark area (an inverted viewport) has no paper near it, and
    a grey band (a selected row) is lighter than the middle between its letters and paper."""
    win = np.ones((11, 11), np.uint8)
    paper = cv2.dilate(gray, win).astype(np.int16)
    inkiest = cv2.erode(gray, win).astype(np.int16)
    middle = np.minimum(SOFT, (paper + inkiest) // 2)
    soft = ((gray < middle) & (paper - inkiest > 60) & ~occupied).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(soft, connectivity=8)
    # Surely ink: dark, or far darker than the paper next to it (a photographed page's small
    # letters, blurred to mid grey, are still a hundred levels below their paper).
    sure = (gray < STRONG) | (paper - gray.astype(np.int16) >= SURE_STEP)
    strong = np.bincount(labels[sure & (soft > 0)], minlength=n) > 0
    strong[0] = False
    return n, np.where(strong[labels], labels, 0), np.where(strong[:, None], stats, 0)


def _glyph_boxes(stats: np.ndarray, h_img: int) -> tuple[list[tuple], float]:
    """Letter boxes among ink components, and the median letter height."""
    glyphs = [(x, y, w, h) for x, y, w, h, area in stats[1:]
              if 5 <= h <= min(60, 0.08 * h_img) and w <= 1.6 * h + 4 and area >= 8]
    if not glyphs:
        return [], 0.0
    median_h = float(np.median([g[3] for g in glyphs]))
    glyphs = [g for g in glyphs if g[3] <= 2.2 * median_h]  # balloon rings hold the digits
    glyphs = _without_dashes(glyphs)
    # Letters that touch (serifs, tight kerning: 'RA', 'REEN') are one wide component; left
    # out, they would cut their word in two. A word is letter-high and inked like letters;
    # a leader or rule of that width is far sparser or far flatter.
    for x, y, w, h, area in stats[1:]:
        if w > 1.6 * h + 4 and 0.6 * median_h <= h <= 1.6 * median_h and \
                w <= 12 * median_h and area >= 0.18 * w * h:
            glyphs.append((x, y, w, h))
    return glyphs, median_h


def _without_dashes(glyphs: list[tuple]) -> list[tuple]:
    """Glyph boxes less the dashes of dashed lines: thin bars in a chain of three or more
    that follow each other along their length with gaps shorter than a dash. Read as text,
    a guide line's dashes become '|' and 'I' that join a parts list's rows."""
    bars = [g for g in glyphs if min(g[2], g[3]) <= 0.3 * max(g[2], g[3])]

    def next_to(a: tuple, b: tuple) -> bool:
        (ax, ay, aw, ah), (bx, by, bw, bh) = a, b
        if ah >= aw and bh >= bw:  # upright dashes, one under the other
            return abs((ax + aw / 2) - (bx + bw / 2)) <= max(aw, bw) + 1 and \
                0 < abs(ay - by) - max(ah, bh) < 1.2 * max(ah, bh) and 0.6 <= ah / bh <= 1.6
        if aw > ah and bw > bh:  # level dashes, one after the other
            return abs((ay + ah / 2) - (by + bh / 2)) <= max(ah, bh) + 1 and \
                0 < abs(ax - bx) - max(aw, bw) < 1.2 * max(aw, bw) and 0.6 <= aw / bw <= 1.6
        return False

    links = {g: [o for o in bars if o is not g and next_to(g, o)] for g in bars}
    dashes = {g for g in bars if len(links[g]) >= 2 or any(len(links[o]) >= 2
                                                           for o in links[g])}
    return [g for g in glyphs if g not in dashes]


def text_lines(gray: np.ndarray, occupied: np.ndarray) -> tuple[list[ocr.TextLine], np.ndarray]:
    """Boxes of text lines (glyph-sized dark components outside the parts, joined sideways) and
    the glyph boxes' mask, so that balloon rings and table rules stay out of the crops."""
    n, labels, stats = _ink(gray, occupied)
    glyphs, median_h = _glyph_boxes(stats, gray.shape[0])
    if not glyphs:
        return [], np.zeros(gray.shape, bool)
    mask = np.zeros(gray.shape, np.uint8)
    for x, y, w, h in glyphs:
        mask[y:y + h, x:x + w] = 1
    reach = max(3, int(0.9 * median_h))
    joined = cv2.dilate(mask, np.ones((1, reach), np.uint8))
    _, _, boxes, _ = cv2.connectedComponentsWithStats(joined, connectivity=8)
    lines = [ocr.TextLine((int(x), int(y), int(x + w), int(y + h)))
             for x, y, w, h, _ in boxes[1:] if h >= min(0.6 * median_h, SMALL_TEXT)]
    # The crops keep everything inside a line's box except rules and rings (dark components
    # much taller or much flatter than a letter): faint letter strokes stay whole.
    junk_ids = [i for i in range(1, n) if stats[i, 3] > 2.2 * median_h
                or (stats[i, 2] > 3 * median_h and stats[i, 3] < 0.5 * median_h)]
    keep = np.zeros(gray.shape, bool)
    for ln in lines:
        x0, y0, x1, y1 = ln.box
        keep[max(0, y0 - 2):y1 + 2, max(0, x0 - 2):x1 + 2] = True
    keep &= ~np.isin(labels, junk_ids) & ~_rules(labels > 0, median_h)
    readable = len(lines) <= MAX_LINES and _rows_of(lines, median_h) <= MAX_ROWS
    return (lines if readable else []), keep


def _rows_of(lines: list[ocr.TextLine], median_h: float) -> int:
    """How many rows the text lines stand in (lines whose middles lie within half a letter)."""
    mids = sorted((y0 + y1) / 2 for _, y0, _, y1 in (ln.box for ln in lines))
    return sum(1 for a, b in zip([-1e9] + mids, mids, strict=False) if b - a > 0.5 * median_h)


def _rules(ink: np.ndarray, median_h: float) -> np.ndarray:
    """Straight runs of ink longer than any letter (a table's rules), wherever they break into
    pieces the size of a glyph: beside a quantity, a cell's rule reads as a '1' ('14')."""
    dark = ink.astype(np.uint8)
    tall, wide = int(2.2 * median_h) + 1, int(4 * median_h) + 1
    runs = cv2.morphologyEx(dark, cv2.MORPH_OPEN, np.ones((tall, 1), np.uint8)) | \
        cv2.morphologyEx(dark, cv2.MORPH_OPEN, np.ones((1, wide), np.uint8))
    return cv2.dilate(runs, np.ones((3, 3), np.uint8)) > 0


def ink_dark(gray: np.ndarray) -> np.ndarray:
    """The grey image with text dark on light: a dark page (a blueprint, a dark CAD viewport)
    carries light text, which is inverted so that glyphs, rules and OCR see dark ink."""
    border = np.concatenate([gray[:4].ravel(), gray[-4:].ravel(), gray[:, :4].ravel(),
                             gray[:, -4:].ravel()])
    return 255 - gray if float(np.median(border)) < 110 else gray


def read_text(gray: np.ndarray, occupied: np.ndarray, lines: list[ocr.TextLine],
              keep: np.ndarray, finer: Callable[[], np.ndarray] | None = None
              ) -> list[ocr.TextLine]:
    """The text of `lines` (text_lines' boxes and mask `keep` on `gray`). Small letters in a
    large picture lose their shapes when it is shrunk to the working size (a CAD program's
    model tree at 7 px), so when the lines are small and `finer` gives the picture at full
    size, the lines are found and read there, and come back in working-size boxes."""
    heights = [ln.box[3] - ln.box[1] for ln in lines]
    if finer is not None and lines and float(np.median(heights)) < FINE_TEXT:
        big = finer()
        f = big.shape[1] / gray.shape[1]
        if f >= FINER:
            fine = ink_dark(cv2.cvtColor(big, cv2.COLOR_RGB2GRAY))
            taken = cv2.resize(occupied.astype(np.uint8), (fine.shape[1], fine.shape[0]),
                               interpolation=cv2.INTER_NEAREST) > 0
            found, fine_keep = text_lines(fine, taken)
            read = ocr.read_lines(np.where(fine_keep, fine, 255).astype(np.uint8), found)
            return [ocr.TextLine(tuple(int(round(v / f)) for v in ln.box), ln.text, ln.conf)
                    for ln in read]
    return ocr.read_lines(np.where(keep, gray, 255).astype(np.uint8), lines)
