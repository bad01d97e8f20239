"""Random training sheets for the part segmenter: a product of learn/solids.py on a random page
(white, tinted, graded, dark, textured, a CAD program's viewport) with what drawings carry
beside the parts (balloons and leaders, labels, a parts list, a parts box, title text, guide
lines, shadows, a floor grid, toolbars, a model tree, a view cube), then degraded as scans,
photos and JPEGs are. Only the product's parts are parts: every other mark is background, so
the segmenter learns to leave it out.

This generator was written for the segmenter alone, without reading the repository's other
drawing generators; the held-out sets stay held out.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from app.llm.symbolic.drawing.learn.solids import (
    PALETTE,
    Look,
    draw_solids,
    random_product,
    random_view,
)

SIDE = 320  # px: the long side the segmenter sees
FONTS = sorted(Path("/usr/share/fonts/truetype").rglob("*.ttf"))
WORDS = ["LID", "COVER", "CELL", "CASE", "BOARD", "PCB", "TRAY", "HOUSING", "BASE", "GEAR",
         "SHAFT", "FAN", "MOTOR", "SCREEN", "FRAME", "BATTERY", "PLATE", "CAP", "DRAWER",
         "HANDLE", "ANTENNA", "GUARD", "ROTOR", "BRUSH", "SEAL", "MODULE", "BRACKET", "PANEL"]


def _font(rng: np.random.Generator, size: int):
    """A TrueType font of the machine's, or PIL's own when it has none."""
    if not FONTS:
        return ImageFont.load_default()
    return ImageFont.truetype(str(FONTS[int(rng.integers(len(FONTS)))]), max(6, size))


def _paper(rng: np.random.Generator, h: int, w: int) -> tuple[np.ndarray, bool]:
    """A page: white, tinted, graded, dark, textured or a viewport's gradient; and whether dark."""
    kind = rng.choice(["white", "white", "tint", "graded", "dark", "texture", "viewport"])
    if kind == "white":
        tone = np.array([rng.uniform(238, 255)] * 3)
        page = np.tile(tone, (h, w, 1))
    elif kind == "tint":
        page = np.tile(rng.uniform(200, 250, 3), (h, w, 1))
    elif kind == "dark":
        page = np.tile(rng.uniform(0, 70, 3) * np.array([0.6, 0.8, 1.0]), (h, w, 1))
    else:
        a, b = rng.uniform(90, 255, 3), rng.uniform(90, 255, 3)
        if kind == "viewport":
            a, b = rng.uniform(150, 220) * np.array([0.8, 0.88, 1.0]), np.full(3, 250.0)
        angle = rng.uniform(0, 2 * np.pi)
        yy, xx = np.mgrid[0:h, 0:w]
        t = (np.cos(angle) * xx / w + np.sin(angle) * yy / h)
        t = (t - t.min()) / max(float(np.ptp(t)), 1e-6)
        page = a + (b - a) * t[..., None]
        if kind == "texture":
            grain = cv2.GaussianBlur(rng.normal(0, 18, (h, w)).astype(np.float32), (0, 0), 2)
            page = page + grain[..., None]
    page = np.clip(page, 0, 255).astype(np.uint8)
    return page, float(page.mean()) < 110


def _look(rng: np.random.Generator, paper: np.ndarray, dark: bool) -> Look:
    """Fill and outline style, fitted to the page's brightness."""
    fill = str(rng.choice(["lambert", "lambert", "flat", "tones", "white", "gradient"]))
    width = int(rng.choice([0, 1, 2, 2, 3, 4]))
    if fill == "white":
        width = max(width, 2)
    line = None
    if dark:
        line = tuple(int(v) for v in rng.uniform(170, 255, 3))
    elif rng.random() < 0.6:
        line = tuple(int(v) for v in rng.uniform(0, 60, 3))
    light = rng.normal(0, 1, 3)
    light[2] = abs(light[2]) + 0.5
    paper_rgb = tuple(int(v) for v in paper[paper.shape[0] // 2, paper.shape[1] // 2])
    return Look(fill, width, line, paper_rgb, light / np.linalg.norm(light))


def _ink(dark: bool, rng: np.random.Generator) -> tuple[int, int, int]:
    """A colour for text and lines that shows on the page."""
    return tuple(int(v) for v in (rng.uniform(190, 255, 3) if dark else rng.uniform(0, 70, 3)))


def _text(page: np.ndarray, xy: tuple[int, int], words: str, size: int,
          colour: tuple[int, int, int], rng: np.random.Generator) -> tuple[int, int, int, int]:
    """Write words on the page; the box they cover."""
    img = Image.fromarray(page)
    draw = ImageDraw.Draw(img)
    font = _font(rng, size)
    box = draw.textbbox(xy, words, font=font)
    draw.text(xy, words, fill=colour, font=font)
    page[:] = np.asarray(img)
    return tuple(int(v) for v in box)


def _word(rng: np.random.Generator) -> str:
    """A part name, sometimes numbered or counted."""
    word = WORDS[int(rng.integers(len(WORDS)))]
    r = rng.random()
    if r < 0.2:
        return f"{word} ({int(rng.integers(2, 9))}x)"
    if r < 0.35:
        return word.title()
    return word if r < 0.8 else word.lower()


def _callouts(page, ids, dark, rng) -> None:
    """Balloons or name labels on leader lines to points on parts."""
    parts = [p for p in np.unique(ids) if p]
    if not parts:
        return
    h, w = ids.shape
    ys, xs = np.nonzero(ids)
    cx, cy = xs.mean(), ys.mean()
    balloons = rng.random() < 0.5
    ink = _ink(dark, rng)
    for n, part in enumerate(rng.permutation(parts)[: int(rng.integers(1, len(parts) + 1))]):
        where = np.argwhere(ids == part)
        if not len(where):  # covered by an earlier balloon
            continue
        py, px = where[int(rng.integers(len(where)))]
        angle = math.atan2(py - cy, px - cx) + rng.normal(0, 0.4)
        reach = rng.uniform(0.15, 0.45) * max(h, w)
        lx = int(np.clip(px + reach * math.cos(angle), 15, w - 60))
        ly = int(np.clip(py + reach * math.sin(angle), 15, h - 20))
        cv2.line(page, (int(px), int(py)), (lx, ly), ink, int(rng.integers(1, 3)), cv2.LINE_AA)
        if rng.random() < 0.5:
            cv2.circle(page, (int(px), int(py)), int(rng.integers(2, 5)), ink, -1, cv2.LINE_AA)
        size = int(rng.uniform(0.022, 0.045) * max(h, w))
        if balloons:
            r = int(size * 0.9)
            fill = (255, 255, 255) if not dark else tuple(int(v) for v in page[ly, lx])
            cv2.circle(page, (lx, ly), r, fill, -1, cv2.LINE_AA)
            cv2.circle(page, (lx, ly), r, ink, 2, cv2.LINE_AA)
            cv2.circle(ids, (lx, ly), r + 1, 0, -1)
            _text(page, (lx - size // 3, ly - size // 2), str(n + 1), size, ink, rng)
        else:
            box = _text(page, (lx, ly - size // 2), _word(rng), size, ink, rng)
            ids[max(0, box[1]):box[3], max(0, box[0]):box[2]] = 0


def _table(page, ids, dark, rng, region) -> None:
    """A parts list in the region's corner: numbered rows of names and counts, of any text
    size, unruled, ruled under each row or a full grid, sometimes with colour swatches."""
    x0, y0, x1, y1 = region
    rows = int(rng.integers(2, 9))
    size = int(rng.uniform(8, 24))
    pitch = int(size * rng.uniform(1.3, 1.8))
    ink = _ink(dark, rng)
    rules, swatch = rng.choice(["none", "rows", "grid"]), rng.random() < 0.3
    widths = [size * 2, size * int(rng.integers(5, 9)), size * 2]
    x1 = min(x1, x0 + sum(widths) + (size + 6 if swatch else 0))
    y1 = min(y1, y0 + pitch * (rows + 1) + 4)
    for r in range(rows + 1):
        y = y0 + r * pitch
        if y + pitch > y1:
            break
        cells = ["NO.", "PART", "QTY"] if r == 0 else [str(r), _word(rng), str(rng.integers(1, 9))]
        x = x0
        for cell, width in zip(cells, widths, strict=True):
            _text(page, (x + 3, y + 2), cell, size, ink, rng)
            x += width
        if swatch and r:
            colour = PALETTE[int(rng.integers(len(PALETTE)))]
            cv2.rectangle(page, (x + 2, y + 3), (x + size, y + pitch - 3), colour, -1)
        if rules != "none":
            cv2.line(page, (x0, y + pitch), (x1, y + pitch), ink, 1)
    if rules == "grid":
        x = x0
        for width in [0, *widths]:
            x += width
            cv2.line(page, (min(x, x1), y0), (min(x, x1), y1), ink, 1)
        cv2.rectangle(page, (x0, y0), (x1, y1), ink, 1)
    ids[y0:y1 + 1, x0:x1 + 1] = 0


def _parts_box(page, ids, dark, rng, region) -> None:
    """A framed box of small part pictures with counts: pictures, not parts."""
    x0, y0, x1, y1 = region
    ink = _ink(dark, rng)
    cv2.rectangle(page, (x0, y0), (x1, y1), ink, 2)
    scratch = np.zeros_like(ids)
    n = int(rng.integers(1, 4))
    step = (x1 - x0) // n
    for i in range(n):
        solids = random_product(rng)[:1]
        look = _look(rng, page, dark)
        bx = (x0 + i * step + 8, y0 + 8, x0 + (i + 1) * step - 8, y1 - 30)
        if bx[2] - bx[0] > 10 and bx[3] - bx[1] > 10:
            draw_solids(page, scratch, solids, random_view(rng), look, bx, rng)
            _text(page, (bx[0], y1 - 26), f"{int(rng.integers(1, 9))}x", 18, ink, rng)
    ids[y0:y1 + 1, x0:x1 + 1] = 0


def _chrome(page, ids, rng) -> None:
    """A CAD program's toolbar, model tree and view cube around its viewport."""
    h, w = ids.shape
    bar = int(rng.uniform(0.04, 0.08) * h)
    grey = tuple(int(v) for v in rng.uniform(200, 240) * np.ones(3))
    page[:bar] = grey
    for x in range(8, w - bar, int(bar * 1.2)):
        colour = PALETTE[int(rng.integers(len(PALETTE)))]
        cv2.rectangle(page, (x, bar // 5), (x + bar * 3 // 5, bar * 4 // 5), colour, -1)
    ids[:bar] = 0
    if rng.random() < 0.7:
        tree = int(rng.uniform(0.12, 0.22) * w)
        page[bar:, :tree] = grey
        for i, y in enumerate(range(bar + 10, h - 20, 22)):
            colour = PALETTE[int(rng.integers(len(PALETTE)))]
            cv2.rectangle(page, (8 + 10 * (i % 3), y), (18 + 10 * (i % 3), y + 10), colour, -1)
            _text(page, (24 + 10 * (i % 3), y - 2), _word(rng), 13, (30, 30, 30), rng)
        ids[:, :tree] = 0
    s = int(rng.uniform(0.06, 0.1) * min(h, w))
    cube = random_product(rng)[:1]
    scratch = np.zeros_like(ids)
    look = Look("tones", 1, (60, 60, 60), (230, 230, 230), np.array([0.3, -0.4, 0.86]))
    cube[0].rgb = (215, 220, 230)
    draw_solids(page, scratch, cube, random_view(rng), look, (w - s - 10, bar + 10, w - 10,
                                                               bar + 10 + s), rng)


def _shadow_and_floor(page, ids, rng) -> None:
    """A soft shadow cast by the product and floor grid lines around it: background."""
    if rng.random() < 0.5:
        shift = np.float32([[1, 0, rng.uniform(-20, 20)], [0, 1, rng.uniform(5, 30)]])
        cast = cv2.warpAffine((ids > 0).astype(np.float32), shift, ids.shape[::-1])
        cast = cv2.GaussianBlur(cast, (0, 0), rng.uniform(3, 10)) * rng.uniform(0.2, 0.5)
        dim = np.where(ids[..., None] > 0, 1.0, 1.0 - cast[..., None])
        page[:] = np.clip(page * dim, 0, 255).astype(np.uint8)
    else:
        h, w = ids.shape
        ink = tuple(int(v) for v in rng.uniform(120, 200, 3))
        horizon, vx = rng.uniform(0.3, 0.6) * h, rng.uniform(0.3, 0.7) * w
        for k in range(-10, 11):
            x = int(vx + k * w / 8)
            cv2.line(page, (int(vx), int(horizon)), (x, h), ink, 1, cv2.LINE_AA)
        for y in np.geomspace(horizon + 5, h, 8):
            cv2.line(page, (0, int(y)), (w, int(y)), ink, 1, cv2.LINE_AA)


def _guides(page, ids, dark, rng) -> None:
    """Dashed lines along the explode axis through the parts, and a sheet border."""
    ink = _ink(dark, rng)
    ys, xs = np.nonzero(ids)
    if len(xs) and rng.random() < 0.5:
        x = int(np.median(xs))
        for y in range(int(ys.min()) - 20, int(ys.max()) + 20, 14):
            cv2.line(page, (x, y), (x, y + 7), ink, 1, cv2.LINE_AA)
    if rng.random() < 0.4:
        h, w = ids.shape
        m = int(rng.integers(4, 20))
        cv2.rectangle(page, (m, m), (w - m, h - m), ink, int(rng.integers(1, 4)))


def _photo(page, ids, rng) -> tuple[np.ndarray, np.ndarray]:
    """The sheet photographed on a desk: a perspective warp, uneven light, blur and noise."""
    h, w = ids.shape
    out_h, out_w = int(h * 1.25), int(w * 1.25)
    src = np.float32([[0, 0], [w, 0], [w, h], [0, h]])
    jitter = rng.uniform(-0.08, 0.08, (4, 2)) * [w, h]
    dst = (src + [w * 0.125, h * 0.125] + jitter).astype(np.float32)
    warp = cv2.getPerspectiveTransform(src, dst)
    desk = np.tile(rng.uniform(40, 160, 3), (out_h, out_w, 1)).astype(np.uint8)
    page = cv2.warpPerspective(page, warp, (out_w, out_h), dst=desk,
                               borderMode=cv2.BORDER_TRANSPARENT)
    ids = cv2.warpPerspective(ids.astype(np.float32), warp, (out_w, out_h),
                              flags=cv2.INTER_NEAREST).astype(np.int32)
    yy, xx = np.mgrid[0:out_h, 0:out_w]
    light = 0.7 + 0.5 * (xx / out_w * rng.uniform(-1, 1) + yy / out_h * rng.uniform(-1, 1))
    page = np.clip(page * np.clip(light, 0.5, 1.2)[..., None], 0, 255).astype(np.uint8)
    return page, ids


def _degrade(page: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Blur, sensor noise and JPEG, each sometimes."""
    if rng.random() < 0.25:
        page = cv2.GaussianBlur(page, (0, 0), rng.uniform(0.5, 1.6))
    if rng.random() < 0.25:
        page = np.clip(page + rng.normal(0, rng.uniform(2, 9), page.shape), 0, 255)
        page = page.astype(np.uint8)
    if rng.random() < 0.4:
        ok, data = cv2.imencode(".jpg", page, [cv2.IMWRITE_JPEG_QUALITY,
                                               int(rng.integers(30, 92))])
        page = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    return page


def make_sheet(rng: np.random.Generator, side: int = SIDE) -> tuple[np.ndarray, np.ndarray]:
    """One training sheet at `side` px on its long side: RGB (uint8) and instance ids (0 for
    everything that is not a part)."""
    w = int(rng.uniform(700, 1200))
    h = int(w * rng.uniform(0.6, 1.45))
    page, dark = _paper(rng, h, w)
    ids = np.zeros((h, w), np.int32)
    # A parts list or parts box beside the figure: right, left, below or above it.
    room = rng.choice(["none", "none", "right", "left", "below", "above"])
    fig = {"none": (0.04, 0.04, 0.96, 0.96), "right": (0.04, 0.04, 0.62, 0.96),
           "left": (0.38, 0.04, 0.96, 0.96), "below": (0.04, 0.04, 0.96, 0.68),
           "above": (0.04, 0.32, 0.96, 0.96)}[room]
    fill = rng.uniform(0.45, 1.0)
    fw, fh = (fig[2] - fig[0]) * w * fill, (fig[3] - fig[1]) * h * fill
    x0 = rng.uniform(fig[0] * w, fig[2] * w - fw)
    y0 = rng.uniform(fig[1] * h, fig[3] * h - fh)
    look = _look(rng, page, dark)
    solids = random_product(rng, outlined=look.line_width > 0)
    draw_solids(page, ids, solids, random_view(rng), look,
                (int(x0), int(y0), int(x0 + fw), int(y0 + fh)), rng)
    if rng.random() < 0.35:
        _shadow_and_floor(page, ids, rng)
    _guides(page, ids, dark, rng)
    if rng.random() < 0.6:
        _callouts(page, ids, dark, rng)
    if room != "none":
        region = {"right": (0.65, 0.05, 0.97, 0.95), "left": (0.03, 0.05, 0.35, 0.95),
                  "below": (0.03, 0.7, 0.97, 0.97), "above": (0.03, 0.03, 0.97, 0.3)}[room]
        region = (int(region[0] * w), int(rng.uniform(region[1], (region[1] + region[3]) / 2)
                                          * h), int(region[2] * w), int(region[3] * h))
        (_table if rng.random() < 0.65 else _parts_box)(page, ids, dark, rng, region)
    if rng.random() < 0.5:
        _text(page, (int(0.05 * w), int(rng.choice([0.01, 0.92]) * h)),
              " ".join(_word(rng) for _ in range(3)), int(0.035 * h), _ink(dark, rng), rng)
    if rng.random() < 0.15:
        _chrome(page, ids, rng)
    if rng.random() < 0.15:
        page, ids = _photo(page, ids, rng)
    page = _degrade(page, rng)
    scale = side / max(page.shape[:2])
    size = (max(1, round(page.shape[1] * scale)), max(1, round(page.shape[0] * scale)))
    small = cv2.resize(page, size, interpolation=cv2.INTER_AREA)
    return small, cv2.resize(ids, size, interpolation=cv2.INTER_NEAREST)
