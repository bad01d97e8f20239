"""Symbolic goal module (2): decode an exploded-view drawing into a disassembly plan, from pixels.

The decoder never sees the product spec. It models the background from the image border (a
robust quadratic fit per channel, so white, tinted and gradient backgrounds all work), keeps the
pixels that differ from it, and splits them into colour families: a hue band for chromatic pixels
and one family for grey/black/white. The shaded faces of one box share a hue (shading scales RGB,
which keeps hue and saturation), so they fall into one family; within a family, regions closer
than a few pixels (the faces, split only by a thin outline) are joined, while parts separated by
the explosion gap stay apart. Outlines, guide lines and text are thin and vanish under a
morphological opening, so they neither count as parts nor glue parts together. Identical parts
drawn touching join into one region; drawing/instances.py splits it again by face structure
(one bright top face per box). Balloons and text tables are not parts.

Each part is then named (drawing/vocab.py and vocabulary.yaml): its colour from its brightest
large face; its role from its shape and place (a thin plate on top is the cover, one below
something a plate, boxy parts boxes, tall thin ones slender); the base is the part the others
rest on: the widest part at the bottom, unless the bottom holds several equal parts (legs), in
which case there is none. The task's product word picks the family vocabulary that names roles,
and text in the drawing (drawing/text.py: a parts list, callout balloons and labels, read with
Tesseract when it is installed) overrides it. Steps go top first. A drawing that cannot be read
(too small, blank, a photo, line art without fills) is a DecodeFailed that says why.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from io import BytesIO

import cv2
import numpy as np
from PIL import Image, UnidentifiedImageError

from app.errors import BadInput, DecodeFailed, TooLarge
from app.llm.symbolic.drawing.instances import split_instances
from app.llm.symbolic.drawing.text import PartsText, read_parts_text
from app.llm.symbolic.drawing.vocab import Family, family_for
from app.vision.colors import name_of_rgb

WORK_SIZE = (1024, 768)  # larger drawings are downscaled to cover this (speed)
LINE_KERNEL = 5  # px: the opening that removes outlines, guide lines and text strokes
MAX_WORK_PIXELS = 2_400_000  # keeps extreme aspect ratios fast
# Hue band edges in degrees, the same as name_of_rgb's: red wraps around 0.
HUE_EDGES = np.array([15, 40, 70, 170, 200, 258, 310, 340], np.float32)
ACHROMATIC = 10  # family id for grey, black, white and silver pixels
# OpenCV hue (0-179, 2 degrees a step) -> family 1-8; band 8 (340 degrees and up) is red again.
_HUE_FAMILY = (np.digitize(np.arange(180) * 2.0, HUE_EDGES) % 8 + 1).astype(np.uint8)
PLATE_RATIO = 0.09  # side-face thickness / width below which a part is a plate
MIN_SOLIDITY = 0.5  # parts are convex-ish; outline rings and text clusters are not
MIN_HALF_THICKNESS = 4.0  # px: a part holds an 8-px disc somewhere; strokes of text do not
# Foreground: difference from the background above this (grey levels). High enough to ignore
# compression halos around text; faint faces (white on white) come back by hole filling.
FG_THRESHOLD = 24.0

MIN_SIDE = 64  # px: a smaller image cannot show parts with faces and outlines
METAL = ("silver", "gray", "white", "black")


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


def load_rgb(image: bytes, at_least: tuple[int, int] | None = None) -> np.ndarray:
    """PNG/JPEG bytes as an RGB uint8 array; transparency is composited on white. With
    `at_least` (long, short side), a large JPEG is decoded at a reduced scale no smaller than
    that (its DCT decodes 1/2, 1/4 or 1/8 directly: several times faster than decode+resize),
    and a large PNG is halved (or quartered) as it is read."""
    try:
        img = Image.open(BytesIO(image))
        w, h = img.size
        f = max(at_least[0] / max(w, h), at_least[1] / min(w, h)) if at_least else 1.0
        if f < 0.5 and img.format == "JPEG":
            img.draft("RGB", (int(w * f) + 1, int(h * f) + 1))
        opaque = img.mode in ("RGB", "L") and "transparency" not in img.info
        if opaque and img.format == "PNG" and w * h > 4_000_000:
            # A large opaque PNG: OpenCV decodes straight into an array, without Pillow's
            # decode-convert-copy chain (a third of the time at 4000 px). Its reduced read
            # halves the image (2x2 means) when the working size allows, in place of the first
            # pyrDown, and the colour conversion then runs on a quarter of the pixels.
            flag = (cv2.IMREAD_REDUCED_COLOR_4 if f < 0.25 else
                    cv2.IMREAD_REDUCED_COLOR_2 if f < 0.5 else cv2.IMREAD_COLOR)
            bgr = cv2.imdecode(np.frombuffer(image, np.uint8), flag)
            if bgr is not None:
                return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        img.load()
    except Image.DecompressionBombError as exc:
        raise TooLarge(str(exc)) from exc
    except (UnidentifiedImageError, OSError) as exc:
        raise BadInput(f"not a readable image: {exc}") from exc
    if img.mode in ("RGBA", "LA", "PA") or "transparency" in img.info:
        rgba = img.convert("RGBA")
        white = Image.new("RGBA", rgba.size, (255, 255, 255, 255))
        img = Image.alpha_composite(white, rgba)
    return np.asarray(img.convert("RGB"))


def estimate_background(rgb: np.ndarray, border: int = 6) -> tuple[np.ndarray, float]:
    """Background per pixel (a quadratic surface per channel, fitted robustly to the border) and
    the noise level around it (robust spread of the border residuals, in grey levels)."""
    h, w = rgb.shape[:2]
    # Sample the border ring: all rows of the top and bottom strips, all columns of the sides.
    ys = np.concatenate([np.repeat(np.r_[0:border, h - border:h], w),
                         np.tile(np.arange(h), 2 * border)])
    xs = np.concatenate([np.tile(np.arange(w), 2 * border),
                         np.repeat(np.r_[0:border, w - border:w], h)])
    yn, xn = ys / h - 0.5, xs / w - 0.5
    design = np.stack([np.ones_like(xn), xn, yn, xn * xn, yn * yn, xn * yn], axis=1)
    values = rgb[ys, xs].astype(np.float64)
    keep = np.ones(len(values), bool)
    # Trim outliers (a part touching the border, a title running into it) and refit.
    for _ in range(3):
        a = design[keep]
        coef = np.linalg.solve(a.T @ a + 1e-9 * np.eye(6), a.T @ values[keep])
        resid = np.abs(values - design @ coef).max(axis=1)
        spread = 1.4826 * np.median(resid[keep]) + 1e-6
        keep = resid <= max(3.0 * spread, 6.0)
    # The surface is smooth: evaluate it on a coarse grid and let cv2 interpolate (fast).
    gh, gw = max(2, h // 8), max(2, w // 8)
    yy = ((np.arange(gh, dtype=np.float32) + 0.5) / gh - 0.5)[:, None, None]
    xx = ((np.arange(gw, dtype=np.float32) + 0.5) / gw - 0.5)[None, :, None]
    c = coef.astype(np.float32)
    grid = c[0] + xx * c[1] + yy * c[2] + xx * xx * c[3] + yy * yy * c[4] + xx * yy * c[5]
    return cv2.resize(grid, (w, h), interpolation=cv2.INTER_LINEAR), float(spread)


def _fill_large_holes(fg: np.ndarray, diff: np.ndarray, min_area: int,
                      kernel: int) -> np.ndarray:
    """Foreground plus the large regions it encloses: a white face is found by its closed outline
    even when it barely differs from a light background (letter counters are too small).

    Only holes next to solid foreground are faces: a white top face borders its own shaded side
    faces, while the inside of a drawing frame, a title-block cell or a callout balloon is
    bounded by thin lines alone (which an opening removes), or is most of the sheet. Paper seen
    through a gap that parts close all around has exactly the background's colour, a white face
    is a few grey levels off it."""
    holes = (~fg).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(holes, connectivity=4)
    h, w = fg.shape
    x, y, bw, bh, area = (stats[:, i] for i in range(5))
    touches = (x == 0) | (y == 0) | (x + bw == w) | (y + bh == h)
    fill = ~touches & (area >= min_area) & (area <= 0.25 * h * w)
    fill[0] = False  # label 0 is the foreground itself
    if not fill.any():
        return fg
    solid = cv2.morphologyEx(fg.astype(np.uint8), cv2.MORPH_OPEN,
                             np.ones((kernel, kernel), np.uint8)) > 0
    ring_k = np.ones((2 * kernel + 1, 2 * kernel + 1), np.uint8)
    accepted = np.zeros_like(fill)
    pending = list(np.nonzero(fill)[0])
    # A white face may border only other white faces (a grid of white keys): a face accepted in
    # one pass is solid for its neighbours in the next.
    for _ in range(4):
        later = []
        for i in pending:
            x0, y0 = max(0, x[i] - 2 * kernel), max(0, y[i] - 2 * kernel)
            x1, y1 = min(w, x[i] + bw[i] + 2 * kernel), min(h, y[i] + bh[i] + 2 * kernel)
            hole = (labels[y0:y1, x0:x1] == i).astype(np.uint8)
            if np.median(diff[y0:y1, x0:x1][hole > 0]) < 3.0:
                continue  # paper seen through a gap
            ring = (cv2.dilate(hole, ring_k) > 0) & (hole == 0)
            near = solid[y0:y1, x0:x1] | accepted[labels[y0:y1, x0:x1]]
            if near[ring].mean() >= 0.2:
                accepted[i] = True
            else:
                later.append(i)
        if len(later) == len(pending):
            break
        pending = later
    return fg | accepted[labels]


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
    rgb = cv2.medianBlur(np.ascontiguousarray(rgb), 3)  # pixel noise would fragment the masks
    bg, noise = estimate_background(rgb)
    d = cv2.absdiff(rgb.astype(np.float32), bg)
    diff = np.maximum(np.maximum(d[..., 0], d[..., 1]), d[..., 2])  # 10x faster than max(axis)
    min_area = max(80, int(0.0008 * h * w))
    # Faint parts (white on white) need a low threshold; noisy images a higher one.
    k = LINE_KERNEL if min(h, w) >= 500 else 3  # small drawings: thinner faces, same lines
    ink = diff > max(FG_THRESHOLD, 4.0 * noise)
    fg = _fill_large_holes(ink, diff, min_area, k)
    for x0, y0, x1, y1 in ruled_tables(rgb):  # a parts list drawn against a part
        fg[y0:y1, x0:x1] = False
    family = colour_families(rgb)
    val_all = _max_channel(rgb)
    open_k = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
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
            if sub.sum() >= min_area and _is_solid(sub):
                # Describe the unopened pixels of the part: thin side faces count too.
                part = region & (raw[y:y + bh, x:x + bw] > 0)
                ox, oy = int(x) + fx0, int(y) + fy0
                for piece in _instances(val_all[oy:oy + bh, ox:ox + bw], part, min_area):
                    found.append((int(fam), ox, oy, piece))
    found = _drop_outline_remnants(found, (h, w), k + 2)
    blobs = [_describe(rgb[y:y + m.shape[0], x:x + m.shape[1]], m, (x, y)) for _, x, y, m in found]
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    blobs = _drop_tables([b for b in blobs if not _is_annotation(b, gray)])
    inked = int(ink.sum())
    return Found(blobs, noise, inked / float(h * w), solid_px / max(1.0, float(inked)))


def _instances(val: np.ndarray, part: np.ndarray, min_area: int) -> list[np.ndarray]:
    """The part's region split into its boxes (each cropped to itself is not needed: same crop)."""
    inner = cv2.erode(part.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    if inner.sum() < 2 * min_area:
        return [part]
    top, _ = _brightest_face(val.astype(np.int32), inner)
    pieces = split_instances(val, part, top)
    sizes = [int(p.sum()) for p in pieces]
    # Copies of one part are alike in size; a tiny "copy" is a face of the part itself.
    if len(pieces) < 2 or min(sizes) < max(0.5 * min_area, 0.25 * max(sizes)):
        return [part]
    return pieces


def _is_annotation(blob: Blob, gray: np.ndarray) -> bool:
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
    if blob.color not in ("white", "silver"):  # balloons and list cells are white inside
        return False
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    filled = cv2.drawContours(np.zeros_like(m), contours, -1, 1, cv2.FILLED)
    dark = (gray[y0:y1, x0:x1] < 110) & (filled > 0)
    n, _, stats, _ = cv2.connectedComponentsWithStats(dark.astype(np.uint8), connectivity=8)
    glyphs = sum(1 for x, y, w, h, a in stats[1:] if 5 <= h <= 40 and w <= 1.6 * h + 4
                 and a >= 8 and x > 0 and y > 0 and x + w < m.shape[1] and y + h < m.shape[0])
    c = max(contours, key=cv2.contourArea)
    _, radius = cv2.minEnclosingCircle(c)
    round_ = cv2.contourArea(c) >= 0.86 * np.pi * radius ** 2
    if glyphs >= 3 or (round_ and blob.area < 0.01 * gray.size):  # a small white disc: a balloon
        return True
    if glyphs == 0:
        return False
    upright = blob.area >= 0.95 * (x1 - x0) * (y1 - y0)
    return round_ or upright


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
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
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
    return out


def _paper_inside(gray: np.ndarray, box: tuple[int, int, int, int]) -> bool:
    """Whether a box is mostly light: a table's cells are paper with a little text in them."""
    x0, y0, x1, y1 = box
    return float((gray[y0:y1, x0:x1] > 190).mean()) >= 0.6


def _runs(flags: np.ndarray) -> int:
    """How many separate runs of True a 1-D array holds (one rule may be several px thick)."""
    f = flags.astype(np.int8)
    return int(((f[1:] - f[:-1]) == 1).sum() + f[0])


def _drop_tables(blobs: list[Blob]) -> list[Blob]:
    """Drop the cells of a ruled table: light upright rectangles, three or more in a row or a
    column with the same edges (a parts list). Parts in an exploded view are not laid out so."""
    cells = [b for b in blobs if b.color in ("white", "silver")
             and b.area >= 0.93 * (b.bbox[2] - b.bbox[0]) * (b.bbox[3] - b.bbox[1])]

    def lined_up(a: Blob, b: Blob) -> bool:
        same_row = abs(a.bbox[1] - b.bbox[1]) <= 3 and abs(a.bbox[3] - b.bbox[3]) <= 3
        same_col = abs(a.bbox[0] - b.bbox[0]) <= 3 and abs(a.bbox[2] - b.bbox[2]) <= 3
        return same_row or same_col

    table = {id(a) for a in cells if sum(lined_up(a, b) for b in cells if b is not a) >= 2}
    return [b for b in blobs if id(b) not in table]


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


def _is_solid(mask: np.ndarray) -> bool:
    """Parts are convex-ish and somewhere thick; outline rings, guide lines and text are not."""
    pts = cv2.findNonZero(mask.astype(np.uint8))
    solidity = float(mask.sum()) / max(cv2.contourArea(cv2.convexHull(pts)), 1.0)
    padded = np.pad(mask.astype(np.uint8), 1)
    thickest = float(cv2.distanceTransform(padded, cv2.DIST_L2, 3).max())
    return solidity >= MIN_SOLIDITY and thickest >= MIN_HALF_THICKNESS


def _describe(crop: np.ndarray, mask: np.ndarray, offset: tuple[int, int]) -> Blob:
    """Colour and shape figures of one part from its pixels."""
    ys, xs = np.nonzero(mask)
    x0, y0 = offset[0] + int(xs.min()), offset[1] + int(ys.min())
    bbox = (x0, y0, offset[0] + int(xs.max()) + 1, offset[1] + int(ys.max()) + 1)
    m8 = mask.astype(np.uint8)
    # A median filter first, so sensor-like noise does not read as a darker side face.
    smooth = cv2.medianBlur(np.ascontiguousarray(crop), 5)
    val = _max_channel(smooth).astype(np.int32)
    # The colour is read away from the rim (antialiasing, outline).
    inner = cv2.erode(m8, np.ones((7, 7), np.uint8)) > 0
    if inner.sum() < 20:
        inner = mask
    top, tol = _brightest_face(val, inner)
    bright = inner & (np.abs(val - top) <= tol)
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


def _max_channel(rgb: np.ndarray) -> np.ndarray:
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


def _brightest_face(val: np.ndarray, region: np.ndarray) -> tuple[float, float]:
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


def choose_base(blobs: list[Blob]) -> Blob | None:
    """The part the others rest on: the widest part of the bottom level, unless that level holds
    several equal parts (a stool's legs) or something wider stands on it (then there is none)."""
    lowest = max(blobs, key=lambda b: b.bbox[3])
    bottom = [b for b in blobs if _same_level(b, lowest)]
    cand = max(bottom, key=lambda b: b.area)
    if any(o is not cand and _alike(o, cand) for o in bottom):
        return None
    others = [b for b in blobs if b is not cand]
    widest = max((b.bbox[2] - b.bbox[0] for b in others), default=0)
    return cand if cand.bbox[2] - cand.bbox[0] >= 0.6 * widest else None


def _same_level(a: Blob, b: Blob) -> bool:
    """Whether two parts share most of their rows (one layer of the explosion)."""
    overlap = min(a.bbox[3], b.bbox[3]) - max(a.bbox[1], b.bbox[1])
    return overlap >= 0.5 * min(a.bbox[3] - a.bbox[1], b.bbox[3] - b.bbox[1])


def _alike(a: Blob, b: Blob) -> bool:
    """Copies of one part: same colour, similar size, side by side (a back row of copies sits a
    little higher than the front row)."""
    rows = min(a.bbox[3], b.bbox[3]) - max(a.bbox[1], b.bbox[1])
    return (a.color == b.color and 0.4 <= a.area / max(b.area, 1) <= 2.5
            and rows >= 0.25 * min(a.bbox[3] - a.bbox[1], b.bbox[3] - b.bbox[1]))


def _copies(blobs: list[Blob]) -> list[list[Blob]]:
    """Groups of copies of one part: chains of alike neighbours (a staggered row of cells)."""
    groups: list[list[Blob]] = []
    left = list(blobs)
    while left:
        group = [left.pop(0)]
        frontier = list(group)
        while frontier:
            b = frontier.pop()
            near = [o for o in left if _alike(o, b)]
            for o in near:
                left.remove(o)
            group += near
            frontier += near
        groups.append(group)
    return groups


def role_of(b: Blob, others: list[Blob], family: Family) -> str:
    """A part's role from its shape and place (see vocabulary.yaml)."""
    bw, bh = b.bbox[2] - b.bbox[0], b.bbox[3] - b.bbox[1]
    if b.thickness < PLATE_RATIO:
        above = any(o.cy < b.cy and _overlap_x(o, b) for o in others if o is not b)
        widest = max(o.bbox[2] - o.bbox[0] for o in others)
        # A small metal slab inside a device is its battery or shield, not a board.
        if above and family.has("metal") and b.color in METAL and bw < 0.7 * widest:
            return "metal"
        return "plate" if above else "cover"
    if bh > 2.5 * bw:
        return "slender"  # a tall, slender part: a leg, post or column
    return "metal" if b.color in METAL else "box"


def name_parts(blobs: list[Blob], task: str, text: PartsText | None = None,
               ) -> tuple[list[tuple[str, str]], bool, Family]:
    """(name, colour) per part, top first with the base (if any) last; whether there is a base;
    the family whose vocabulary named them."""
    text = text or PartsText()
    family = family_for(task, text.words)
    base = choose_base(blobs)
    index = {id(b): i for i, b in enumerate(blobs)}
    others = sorted((b for b in blobs if b is not base), key=lambda b: b.cy)
    roles = {id(b): role_of(b, others, family) for b in others}
    for group in _copies(others):  # copies share a role: a back-row copy shows its top only
        kin = [roles[id(o)] for o in group]
        for boxy in ("box", "metal", "slender"):
            if boxy in kin:
                for o in group:
                    if roles[id(o)] in ("cover", "plate"):
                        roles[id(o)] = boxy
                break
    names = {id(b): family.word(roles[id(b)]) for b in others}
    if base is not None:
        names[id(base)] = family.word("base")
    # Text evidence: a leader from a callout or label names its part and that part's copies.
    told = {id(b): text.names[index[id(b)]] for b in blobs if index[id(b)] in text.names}
    for b in blobs:
        for o in blobs:
            if id(o) in told and id(b) not in told and _alike(b, o):
                told[id(b)] = told[id(o)]
    names.update(told)
    _names_from_list(blobs, names, told, text, base)
    order = others + ([base] if base is not None else [])
    return [(names[id(b)], b.color) for b in order], base is not None, family


def _names_from_list(blobs: list[Blob], names: dict[int, str], told: dict[int, str],
                     text: PartsText, base: Blob | None) -> None:
    """Parts no leader named and whose vocabulary word the parts list does not use take the
    list's unused words, top first, one word per group of copies."""
    listed = [n for n, _ in text.listed]
    if not listed:
        return
    used = {names[id(b)] for b in blobs if names[id(b)] in listed}
    spare = [n for n in dict.fromkeys(listed) if n not in used]
    groups: list[list[Blob]] = []
    for b in sorted(blobs, key=lambda b: (b is base, b.cy)):
        if id(b) in told or names[id(b)] in listed:
            continue
        for g in groups:
            if _alike(g[0], b):
                g.append(b)
                break
        else:
            groups.append([b])
    for g, word in zip(groups, spare, strict=False):
        for b in g:
            names[id(b)] = word


def _overlap_x(a: Blob, b: Blob) -> bool:
    """Whether two parts share some columns of the drawing."""
    return min(a.bbox[2], b.bbox[2]) > max(a.bbox[0], b.bbox[0])


def _safety_notes(family: Family, base_name: str | None) -> list[str]:
    """Short safety reminders that fit the product kind."""
    notes = ["Keep people clear of the robot's workspace while it moves."]
    if base_name:
        notes.insert(0, f"Leave the {base_name} in place; only the parts resting on it are lifted.")
    else:
        notes.insert(0, "Nothing holds the last parts down: lift them one at a time.")
    if family.name == "battery":
        notes.insert(0, "Treat every cell as charged: do not short, drop or puncture it.")
    return notes


def _working_size(rgb: np.ndarray) -> np.ndarray:
    """Downscale large drawings to cover WORK_SIZE (long x short side), for speed.

    Small drawings are kept as they are: their outlines and text are as thin as in large ones,
    and upscaling would thicken them into part-sized strokes."""
    h, w = rgb.shape[:2]
    f = min(1.0, max(WORK_SIZE[0] / max(h, w), WORK_SIZE[1] / min(h, w)))
    f = min(f, (MAX_WORK_PIXELS / (h * w)) ** 0.5)
    if f > 0.95:
        return rgb
    while f < 0.5:  # halve with pyrDown first: five times faster than area-averaging 12 MP
        rgb = cv2.pyrDown(rgb)
        f *= w / rgb.shape[1]
        h, w = rgb.shape[:2]
    size = (max(1, round(w * f)), max(1, round(h * f)))
    return cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)


def unreadable(rgb: np.ndarray, found: Found) -> str | None:
    """Why a picture is not a drawing the decoder can read, or None if it is one."""
    h, w = rgb.shape[:2]
    if found.noise > 14.0 or found.ink > 0.7:
        return ("the image has no plain paper around the drawing (a photo or a textured "
                "background?); upload a drawing on white or tinted paper")
    if found.ink < 0.002:
        return "the page is blank: nothing differs from the paper"
    if not found.blobs and found.solid < 0.25:
        return "line art without colour fills: no filled part faces to tell parts apart"
    if not found.blobs:
        return f"no part-sized filled shapes in the {w}x{h} image"
    return None


def decode_drawing(image_png: bytes, task: str) -> dict:
    """The plan (module 2 schema) read from a drawing; DecodeFailed says why one cannot be."""
    try:
        with Image.open(BytesIO(image_png)) as probe:
            w, h = probe.size
    except (UnidentifiedImageError, OSError) as exc:
        raise BadInput(f"not a readable image: {exc}") from exc
    if min(h, w) < MIN_SIDE:
        raise DecodeFailed(f"the image is {w}x{h} px; a drawing needs at least {MIN_SIDE} px "
                           "on each side")
    work = _working_size(load_rgb(image_png, at_least=WORK_SIZE))
    found = find_parts(work)
    reason = unreadable(work, found)
    if reason:
        raise DecodeFailed(f"cannot read the drawing: {reason}")
    blobs = found.blobs
    text = read_parts_text(work, [b.full_mask(work.shape[:2]) for b in blobs])
    if len(blobs) < 2:
        raise DecodeFailed(f"found {len(blobs)} part(s) in the drawing; nothing to remove")
    named, has_base, family = name_parts(blobs, task, text)
    steps = named[:-1] if has_base else named
    task_text = task.strip().rstrip(".")
    # The answer follows the goal module's schema; the recorder validates it like any model's.
    return {
        "title": f"Disassembly plan: {task_text}" if task_text else "Disassembly plan",
        "components": [n for n, _ in named],
        "colors": [c for _, c in named],
        "pre_disassembly_checklist": [text.note] if text.note else [],
        "disassembly_steps": [f"Remove the {c} {n}" for n, c in steps],
        "safety_notes": _safety_notes(family, named[-1][0] if has_base else None),
    }
