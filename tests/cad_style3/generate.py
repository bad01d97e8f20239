"""Third-style drawing set, held out: manual-style exploded views the decoder was not tuned on.

Separate from app.sim.cad and tests/cad_style2/generate.py (no shared code). What is new here:
identical parts drawn touching or overlapping (rows and grids of 1-8 cells, keys, drawers),
views from the left (isometric, a low trimetric, a high bird's-eye view and planometric oblique),
per-face gradient fills, black outlines scaled with the sheet, tinted and gradient papers,
numbered balloons whose leader lines end in an arrowhead on the part, a bordered parts list
(ITEM / PART / QTY), plain text labels, JPEG compression and scanner noise, 700-4000 px, and
products beyond batteries: a stool and a table with no base, a laptop, a phone, a keypad,
a toolbox and a drawer cabinet.

`python tests/cad_style3/generate.py [OUT_DIR] [--seed N]` writes X.png or X.jpg with X.json
(components top first, base last when the product has one; colours; task). The committed set
uses seed 3; other seeds give variants with other jitter (papers, sizes, noise) for development.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import random
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, ImageDraw, ImageFont

HERE = Path(__file__).resolve().parent
SEED = 3

# Fill colours of this set (truth name -> top-face RGB), unlike the other two sets' palettes.
PALETTE = {
    "red": (192, 52, 48), "green": (72, 158, 92), "blue": (58, 108, 192),
    "orange": (226, 122, 44), "yellow": (236, 196, 62), "gray": (122, 124, 130),
    "silver": (184, 186, 193), "black": (42, 42, 46), "white": (246, 246, 244),
    "brown": (128, 82, 52), "purple": (118, 82, 168), "cyan": (62, 170, 186),
}


@dataclass
class Part:
    name: str  # truth name
    color: str  # PALETTE key
    size: tuple[float, float, float]  # x, y, z extent
    at: tuple[float, float, float]  # assembled bottom-centre
    level: int  # explosion level; 0 is the bottom layer


@dataclass
class Product:
    title: str
    task: str
    parts: list[Part]
    has_base: bool = True


@dataclass
class Sheet:
    stem: str
    product: str
    view: str
    size: tuple[int, int]
    paper: str  # "white", "tint", "gradient"
    text: str  # "list" (balloons + parts list), "labels", "none"
    jpeg: int = 0  # JPEG quality, 0 for PNG
    noise: float = 0.0  # scanner noise sigma
    gap: float = 0.6  # gap between exploded levels, in eighths of the largest part size
    extra: dict = field(default_factory=dict)


def _row(name: str, colour: str, size: tuple, n: int, z: float, level: int, *,
         axis: int = 0, y: float = 0.0, overlap: float = 0.0) -> list[Part]:
    """n identical parts in a touching row along x (axis 0) or y (axis 1), centred."""
    step = size[axis] * (1.0 - overlap)
    out = []
    for i in range(n):
        off = (i - (n - 1) / 2) * step
        at = (off, y, z) if axis == 0 else (y, off, z)
        out.append(Part(name, colour, size, at, level))
    return out


def _grid(name: str, colour: str, size: tuple, nx: int, ny: int, z: float,
          level: int) -> list[Part]:
    """nx x ny identical parts touching on all sides."""
    out = []
    for j in range(ny):
        yy = (j - (ny - 1) / 2) * size[1]
        out += _row(name, colour, size, nx, z, level, y=yy)
    return out


def products() -> dict[str, Product]:
    """The products of the set, assembled; every part is a box."""
    cell = (0.07, 0.16, 0.09)
    p: dict[str, Product] = {}
    p["pack1"] = Product("Single cell module", "Disassemble the battery pack", [
        Part("case", "gray", (0.22, 0.22, 0.06), (0, 0, 0), 0),
        Part("cell", "green", (0.12, 0.15, 0.09), (0, 0, 0.06), 1),
        Part("lid", "blue", (0.22, 0.22, 0.015), (0, 0, 0.15), 2)])
    p["pack4"] = Product("Four-cell battery module", "Disassemble the battery pack", [
        Part("case", "gray", (0.34, 0.22, 0.06), (0, 0, 0), 0),
        *_row("cell", "green", cell, 4, 0.06, 1),
        Part("lid", "blue", (0.34, 0.22, 0.015), (0, 0, 0.15), 2)])
    p["pack8"] = Product("Eight-cell battery pack", "Take the battery pack apart", [
        Part("case", "black", (0.36, 0.38, 0.05), (0, 0, 0), 0),
        *_grid("cell", "orange", (0.08, 0.17, 0.09), 4, 2, 0.05, 1),
        Part("lid", "silver", (0.36, 0.38, 0.015), (0, 0, 0.14), 2)])
    p["stack"] = Product("Two-layer cell stack", "Disassemble the two-layer battery stack", [
        Part("case", "gray", (0.26, 0.22, 0.05), (0, 0, 0), 0),
        *_row("cell", "cyan", (0.09, 0.16, 0.07), 2, 0.05, 1),
        *_row("cell", "cyan", (0.09, 0.16, 0.07), 2, 0.12, 2),
        Part("lid", "red", (0.26, 0.22, 0.015), (0, 0, 0.19), 3)])
    p["bank5"] = Product("Power bank, 5 cells", "Disassemble the power bank", [
        Part("case", "purple", (0.40, 0.20, 0.05), (0, 0, 0), 0),
        *_row("cell", "yellow", (0.066, 0.15, 0.06), 5, 0.05, 1),
        Part("lid", "white", (0.40, 0.20, 0.015), (0, 0, 0.11), 2)])
    p["stool"] = Product("Workshop stool", "Disassemble the stool", [
        *[Part("leg", "black", (0.035, 0.035, 0.34), (sx * 0.15, sy * 0.15, 0), 0)
          for sy in (1, -1) for sx in (-1, 1)],
        Part("seat", "brown", (0.40, 0.40, 0.035), (0, 0, 0.34), 1)], has_base=False)
    p["table"] = Product("Side table", "Take the side table apart", [
        *[Part("leg", "gray", (0.04, 0.04, 0.42), (sx * 0.24, sy * 0.14, 0), 0)
          for sy in (1, -1) for sx in (-1, 1)],
        Part("top", "white", (0.60, 0.40, 0.03), (0, 0, 0.42), 1)], has_base=False)
    p["laptop"] = Product("Notebook computer", "Disassemble the laptop", [
        Part("case", "gray", (0.44, 0.30, 0.025), (0, 0, 0), 0),
        Part("board", "green", (0.36, 0.22, 0.008), (0, 0, 0.025), 1),
        Part("battery", "silver", (0.22, 0.08, 0.02), (0, -0.08, 0.033), 2),
        Part("keyboard", "black", (0.44, 0.30, 0.01), (0, 0, 0.06), 3)])
    p["phone"] = Product("Smartphone", "Disassemble the phone", [
        Part("case", "blue", (0.32, 0.16, 0.025), (0, 0, 0), 0),
        Part("board", "green", (0.26, 0.12, 0.008), (0, 0, 0.025), 1),
        Part("battery", "silver", (0.15, 0.10, 0.03), (0, 0, 0.033), 2),
        Part("screen", "black", (0.32, 0.16, 0.01), (0, 0, 0.07), 3)])
    p["keypad"] = Product("Numeric keypad", "Disassemble the keypad device", [
        Part("case", "gray", (0.30, 0.22, 0.04), (0, 0, 0), 0),
        Part("board", "green", (0.26, 0.18, 0.01), (0, 0, 0.04), 1),
        *_grid("key", "white", (0.075, 0.07, 0.03), 3, 2, 0.05, 2)])
    p["toolbox"] = Product("Cantilever toolbox", "Disassemble the toolbox", [
        Part("case", "red", (0.44, 0.22, 0.14), (0, 0, 0), 0),
        Part("tray", "gray", (0.40, 0.19, 0.05), (0, 0, 0.14), 1),
        Part("lid", "red", (0.44, 0.22, 0.03), (0, 0, 0.19), 2)])
    p["cabinet"] = Product("Three-drawer cabinet", "Disassemble the drawer cabinet", [
        Part("frame", "brown", (0.48, 0.26, 0.05), (0, 0, 0), 0),
        *_row("drawer", "white", (0.16, 0.24, 0.10), 3, 0.05, 1),
        Part("top", "brown", (0.48, 0.26, 0.025), (0, 0, 0.15), 2)])
    p["tray6"] = Product("Cell tray, six cells", "Disassemble the battery tray", [
        Part("case", "silver", (0.40, 0.26, 0.05), (0, 0, 0), 0),
        *_grid("cell", "blue", (0.12, 0.12, 0.08), 3, 2, 0.05, 1)])
    p["bench"] = Product("Bench power supply", "Disassemble the electronic device", [
        Part("case", "black", (0.36, 0.24, 0.08), (0, 0, 0), 0),
        Part("board", "green", (0.30, 0.19, 0.01), (0, 0, 0.08), 1),
        *_row("block", "orange", (0.07, 0.07, 0.06), 2, 0.09, 2, overlap=0.0),
        Part("lid", "yellow", (0.36, 0.24, 0.015), (0, 0, 0.15), 3)])
    return p


SHEETS = [
    Sheet("pack4_isoleft", "pack4", "iso_left", (1400, 1000), "white", "list"),
    Sheet("pack8_high", "pack8", "high", (2400, 1800), "tint", "list", jpeg=80),
    Sheet("stack_trimetric", "stack", "trimetric", (1100, 1100), "gradient", "none"),
    Sheet("pack1_planometric", "pack1", "planometric", (700, 560), "white", "labels"),
    Sheet("bank5_isoleft", "bank5", "iso_left", (1600, 1000), "tint", "none", jpeg=70),
    Sheet("stool_isoleft", "stool", "iso_left", (1000, 1200), "white", "list"),
    Sheet("table_trimetric", "table", "trimetric", (1300, 1000), "gradient", "labels"),
    Sheet("laptop_high", "laptop", "high", (1500, 1200), "white", "list"),
    Sheet("laptop_isoleft", "laptop", "iso_left", (900, 800), "tint", "none", jpeg=75),
    Sheet("phone_trimetric", "phone", "trimetric", (1200, 1000), "tint", "list"),
    Sheet("keypad_planometric", "keypad", "planometric", (4000, 3000), "white", "list",
          jpeg=85),
    Sheet("toolbox_isoleft", "toolbox", "iso_left", (1200, 1000), "gradient", "labels",
          noise=4.0),
    Sheet("cabinet_high", "cabinet", "high", (1400, 1100), "tint", "list"),
    Sheet("tray6_trimetric", "tray6", "trimetric", (1000, 800), "white", "none", noise=3.0),
    Sheet("bench_isoleft", "bench", "iso_left", (1800, 1300), "white", "list", jpeg=65),
    Sheet("stool_planometric", "stool", "planometric", (800, 900), "tint", "none"),
]


# --- projection ---------------------------------------------------------------------------

def _axes(view: str) -> np.ndarray:
    """2x3 matrix: screen (u right, v up) per world axis (x, y, z)."""
    if view == "planometric":  # the plan in true shape turned 30/60 degrees, verticals true
        a = math.radians(30)
        return np.array([[math.cos(a), -math.sin(a), 0.0],
                         [math.sin(a), math.cos(a), 1.0]])
    azimuth, elevation = {"iso_left": (-45.0, 35.264), "trimetric": (-22.0, 24.0),
                          "high": (-32.0, 56.0)}[view]
    az, el = math.radians(azimuth), math.radians(elevation)
    toward = np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)])
    right = np.cross(-toward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, -toward)
    return np.stack([right, up])


def _toward(m: np.ndarray) -> np.ndarray:
    """The world direction the projection flattens (towards the viewer, z positive)."""
    t = np.cross(m[0], m[1])
    return t if t[2] > 0 else -t


_CORNER = np.array([[(i >> 0) & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], float) - 0.5
_FACE_IDX = {(0, -1): (0, 2, 6, 4), (0, 1): (1, 3, 7, 5), (1, -1): (0, 1, 5, 4),
             (1, 1): (2, 3, 7, 6), (2, -1): (0, 1, 3, 2), (2, 1): (4, 5, 7, 6)}


def _exploded(prod: Product, m: np.ndarray, gap: float) -> list[np.ndarray]:
    """Each part's centre once every level is lifted until, on the sheet, it clears everything
    below it by a gap; copies within a level keep touching."""
    extent = max(max(p.size[0], p.size[1]) for p in prod.parts)
    centres = [np.array([p.at[0], p.at[1], p.at[2] + p.size[2] / 2]) for p in prod.parts]
    levels = sorted({p.level for p in prod.parts})
    margin = gap * 0.07 * extent

    def v_range(ids: list[int]) -> tuple[float, float]:
        v = np.concatenate([(centres[i] + _CORNER * np.array(prod.parts[i].size)) @ m[1]
                            for i in ids])
        return float(v.min()), float(v.max())

    for k in levels[1:]:
        below = [i for i, p in enumerate(prod.parts) if p.level < k]
        here = [i for i, p in enumerate(prod.parts) if p.level >= k]
        need = v_range(below)[1] + margin - v_range([i for i in here
                                                      if prod.parts[i].level == k])[0]
        if need > 0:
            for i in here:
                centres[i][2] += need / m[1][2]
    return centres


# --- painting -----------------------------------------------------------------------------

def _font(px: int, bold: bool = False) -> ImageFont.ImageFont:
    names = (["LiberationSans-Bold.ttf", "DejaVuSans-Bold.ttf"] if bold
             else ["LiberationSans-Regular.ttf", "DejaVuSans.ttf"])
    for name in names:
        for folder in ("", "/usr/share/fonts/truetype/liberation/",
                       "/usr/share/fonts/truetype/dejavu/"):
            try:
                return ImageFont.truetype(folder + name, px)
            except OSError:
                continue
    return ImageFont.load_default(size=px)


def _paper(kind: str, w: int, h: int, rng: random.Random) -> np.ndarray:
    """White, a tinted paper, or a diagonal two-tone gradient."""
    if kind == "white":
        return np.full((h, w, 3), 255, np.uint8)
    tints = [(246, 240, 222), (232, 240, 246), (238, 246, 234), (244, 236, 240)]
    a = np.array(rng.choice(tints), float)
    if kind == "tint":
        return np.broadcast_to(a, (h, w, 3)).astype(np.uint8).copy()
    b = a - np.array([rng.randint(18, 30), rng.randint(12, 24), rng.randint(4, 14)])
    yy, xx = np.mgrid[0:h, 0:w]
    t = ((xx / w) * 0.4 + (yy / h) * 0.6)[..., None]
    return ((1 - t) * a + t * b).round().astype(np.uint8)


def _fill_face(img: np.ndarray, poly: np.ndarray, rgb: np.ndarray, shade: float,
               slope: float) -> None:
    """A face in its shade with a linear gradient across it (lighter at its top-left)."""
    x0, y0 = poly.min(0).astype(int) - 2
    x1, y1 = poly.max(0).astype(int) + 3
    x0, y0 = max(0, x0), max(0, y0)
    x1, y1 = min(img.shape[1], x1), min(img.shape[0], y1)
    if x1 <= x0 or y1 <= y0:
        return
    mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.fillPoly(mask, [np.round((poly - [x0, y0]) * 8).astype(np.int32)], 255, cv2.LINE_AA, 3)
    yy, xx = np.mgrid[y0:y1, x0:x1]
    span = max(x1 - x0 + y1 - y0, 1)
    t = ((xx - x0) + (yy - y0)) / span - 0.5  # -0.5 top-left .. 0.5 bottom-right
    tone = np.clip(rgb[None, None, :] * (shade * (1.0 - slope * t))[..., None], 0, 255)
    alpha = (mask / 255.0)[..., None]
    region = img[y0:y1, x0:x1].astype(float)
    img[y0:y1, x0:x1] = (alpha * tone + (1 - alpha) * region).round().astype(np.uint8)


def render(sheet: Sheet, prod: Product, rng: random.Random) -> tuple[Image.Image, list]:
    """Draw one sheet; returns the image and each part's screen anchor (for text)."""
    w, h = sheet.size
    s = min(w, h) / 1000.0  # line widths and text scale with the sheet
    img = _paper(sheet.paper, w, h, rng)
    m = _axes(sheet.view)
    toward = _toward(m)
    centres = _exploded(prod, m, sheet.gap)
    corners = [c + _CORNER * np.array(p.size) for p, c in zip(prod.parts, centres, strict=True)]
    pts = np.concatenate(corners) @ m.T
    lo, hi = pts.min(0), pts.max(0)
    left = 0.18 if sheet.text == "labels" else 0.06
    right = 0.76 if sheet.text == "list" else 0.94
    box = np.array([w * left, h * 0.09, w * right, h * (0.78 if sheet.text == "list" else 0.95)])
    scale = float(min((box[2] - box[0]) / (hi[0] - lo[0]), (box[3] - box[1]) / (hi[1] - lo[1])))
    origin = np.array([(box[0] + box[2]) / 2 - scale * (lo[0] + hi[0]) / 2,
                       (box[1] + box[3]) / 2 + scale * (lo[1] + hi[1]) / 2])

    def px(p3: np.ndarray) -> np.ndarray:
        q = p3 @ m.T
        return np.stack([origin[0] + scale * q[..., 0], origin[1] - scale * q[..., 1]], -1)

    line = max(2, round(2.6 * s))
    slope = rng.uniform(0.12, 0.22)
    # Painter's order: farthest first (depth along the view, then lower first).
    order = sorted(range(len(prod.parts)), key=lambda i: (float(centres[i] @ toward),
                                                         centres[i][2]))
    anchors: dict[int, np.ndarray] = {}
    for i in order:
        part = prod.parts[i]
        rgb = np.array(PALETTE[part.color], float)
        if part.color == "black":
            rgb = np.array([52.0, 52.0, 56.0])
        faces = []
        for (axis, sign), idx in _FACE_IDX.items():
            n = np.zeros(3)
            n[axis] = sign
            if float(n @ toward) > 1e-6:
                faces.append((axis, corners[i][list(idx)]))
        faces.sort(key=lambda f: (2, 1, 0).index(f[0]))  # top, then y, then x faces
        shades = (1.0, 0.74, 0.58) if part.color != "black" else (1.0, 0.8, 0.66)
        polys = []
        for rank, (_, quad) in enumerate(faces):
            poly = px(quad)
            _fill_face(img, poly, rgb, shades[rank], slope if part.color != "white" else 0.04)
            polys.append(poly)
        edge = (150, 150, 154) if part.color == "black" else (12, 12, 14)
        for poly in polys:
            cv2.polylines(img, [np.round(poly * 8).astype(np.int32)], True, edge, line,
                          cv2.LINE_AA, 3)
        anchors[i] = px(faces[0][1]).mean(0)
    pil = Image.fromarray(img)
    draw = ImageDraw.Draw(pil)
    title_font = _font(max(16, round(34 * s)), bold=True)
    draw.text((w * 0.06, h * 0.05), prod.title.upper(), fill=(16, 16, 18), font=title_font,
              anchor="lm")
    if sheet.text == "list":
        _callouts(draw, prod, anchors, (w, h), s, rng)
    elif sheet.text == "labels":
        _labels(draw, prod, anchors, centres, (w, h), s)
    out = np.asarray(pil).astype(float)
    if sheet.noise:
        noise_rng = np.random.default_rng(rng.randint(0, 2**31))
        out = out + noise_rng.normal(0.0, sheet.noise, out.shape)
    return Image.fromarray(np.clip(out, 0, 255).round().astype(np.uint8)), []


def _items(prod: Product) -> list[tuple[str, str, list[int]]]:
    """Distinct items (name, colour) top first with the parts of each."""
    items: dict[tuple[str, str], list[int]] = {}
    for i in sorted(range(len(prod.parts)), key=lambda i: -prod.parts[i].level):
        p = prod.parts[i]
        items.setdefault((p.name, p.color), []).append(i)
    return [(n, c, ids) for (n, c), ids in items.items()]


def _callouts(draw: ImageDraw.ImageDraw, prod: Product, anchors: dict, size: tuple,
              s: float, rng: random.Random) -> None:
    """Balloons on the right with arrowed leaders to one part of each item, and a parts list."""
    w, h = size
    font = _font(max(14, round(26 * s)), bold=True)
    small = _font(max(13, round(22 * s)))
    items = _items(prod)
    r = max(14, round(26 * s))
    col = w * 0.80
    ys = np.linspace(h * 0.22, h * 0.80, len(items)) if len(items) > 1 else [h * 0.5]
    lw = max(1, round(1.4 * s))
    for k, ((_, _, ids), by) in enumerate(zip(items, ys, strict=True), start=1):
        target = anchors[ids[len(ids) // 2]]
        bx = col + rng.uniform(-0.02, 0.02) * w
        d = target - np.array([bx, by])
        d /= max(np.linalg.norm(d), 1e-6)
        start = np.array([bx, by]) + d * r
        draw.line([tuple(start), tuple(target)], fill=(16, 16, 18), width=lw)
        # Arrowhead at the part.
        nrm = np.array([-d[1], d[0]])
        head = max(8, round(14 * s))
        tip = target
        draw.polygon([tuple(tip), tuple(tip - d * head + nrm * head * 0.4),
                      tuple(tip - d * head - nrm * head * 0.4)], fill=(16, 16, 18))
        draw.ellipse([bx - r, by - r, bx + r, by + r], outline=(16, 16, 18),
                     width=max(2, round(2.5 * s)), fill=(255, 255, 255))
        draw.text((bx, by), str(k), fill=(16, 16, 18), font=font, anchor="mm")
    # Parts list: a bordered table at the lower left, header row first.
    rows = [("ITEM", "PART", "QTY")] + [(str(k), n.upper(), str(len(ids)))
                                        for k, (n, _, ids) in enumerate(items, start=1)]
    rh = max(22, round(40 * s))
    cw = [round(90 * s) + 20, round(230 * s) + 40, round(90 * s) + 20]
    x0, y0 = w * 0.03, h - rh * len(rows) - h * 0.02
    for j, row in enumerate(rows):
        x = x0
        for c, text in enumerate(row):
            draw.rectangle([x, y0 + j * rh, x + cw[c], y0 + (j + 1) * rh], outline=(16, 16, 18),
                           width=max(1, round(2 * s)), fill=(255, 255, 255) if j else
                           (226, 226, 226))
            draw.text((x + 10, y0 + (j + 0.5) * rh), text, fill=(16, 16, 18), font=small,
                      anchor="lm")
            x += cw[c]


def _labels(draw: ImageDraw.ImageDraw, prod: Product, anchors: dict, centres: list,
            size: tuple, s: float) -> None:
    """A text label left of each item, with a short leader to one of its parts."""
    w, h = size
    font = _font(max(14, round(26 * s)))
    for name, _, ids in _items(prod):
        i = ids[0]
        ax, ay = anchors[i]
        tx = w * 0.03
        draw.line([(tx + w * 0.11, ay), (ax, ay)], fill=(60, 60, 60), width=max(1, round(s)))
        count = f" ({len(ids)})" if len(ids) > 1 else ""
        draw.text((tx, ay), name + count, fill=(20, 20, 20), font=font, anchor="lm")


def truth(sheet: Sheet, prod: Product) -> dict:
    """Names and colours top first (higher levels come off first), the base last if any."""
    order = sorted(prod.parts, key=lambda p: -p.level)
    if prod.has_base:
        base = [p for p in prod.parts if p.level == 0]
        order = [p for p in order if p.level != 0] + base
    return {"title": prod.title, "task": prod.task, "view": sheet.view,
            "components": [p.name for p in order], "colors": [p.color for p in order]}


def jitter(sheet: Sheet, rng: random.Random) -> Sheet:
    """A variant of a sheet for development seeds: other size, paper, compression."""
    w, h = sheet.size
    f = rng.uniform(0.7, 1.3)
    size = (int(min(4000, max(700, w * f))), int(min(4000, max(560, h * f))))
    return Sheet(sheet.stem, sheet.product, rng.choice(["iso_left", "trimetric", "high",
                                                        "planometric"]),
                 size, rng.choice(["white", "tint", "gradient"]),
                 rng.choice(["list", "labels", "none"]),
                 jpeg=rng.choice([0, 0, 60, 75, 90]), noise=rng.choice([0.0, 0.0, 3.0]),
                 gap=rng.uniform(0.5, 0.8))


def build(out: Path, seed: int) -> list[str]:
    """Render every sheet into out; the committed set is seed SEED with no jitter."""
    out.mkdir(parents=True, exist_ok=True)
    prods = products()
    written = []
    for sheet in SHEETS:
        rng = random.Random(f"{seed}:{sheet.stem}")
        if seed != SEED:
            sheet = jitter(sheet, rng)
        img, _ = render(sheet, prods[sheet.product], rng)
        for old in (out / f"{sheet.stem}.png", out / f"{sheet.stem}.jpg"):
            old.unlink(missing_ok=True)
        if sheet.jpeg:
            buf = io.BytesIO()
            img.save(buf, "JPEG", quality=sheet.jpeg)
            (out / f"{sheet.stem}.jpg").write_bytes(buf.getvalue())
        else:
            img.save(out / f"{sheet.stem}.png", optimize=True)
        (out / f"{sheet.stem}.json").write_text(
            json.dumps(truth(sheet, prods[sheet.product]), indent=2) + "\n")
        written.append(sheet.stem)
    return written


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default=str(HERE))
    ap.add_argument("--seed", type=int, default=SEED)
    args = ap.parse_args()
    for stem in build(Path(args.out), args.seed):
        print(stem)


if __name__ == "__main__":
    main()
