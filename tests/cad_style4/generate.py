"""Held-out exploded-view drawings, style set 4: sheets plus ground truth for the drawing decoder.

`python tests/cad_style4/generate.py [OUT_DIR] [--seed N]` writes, for every sheet, X.png or
X.jpg next to X.json ({"title", "task", "view", "style", "components", "colors"}). The committed
set lives next to this script and was made with seed 4; other seeds give jittered variants
(colours, angles, sizes, part counts).

This set exists to MEASURE the decoder on drawing styles it was never tuned on. It was written
separately from the decoder (app/llm/symbolic/), from app/sim/cad.py and from the other
generators (tests/cad_style2, tests/cad_style3, tests/cad_tune): none of their code or images was
read. Only the rubric (app/sim/cad_eval.py) and the colour vocabulary (app/vision/colors.py) were
consulted, so truth colours are canonical names.

Every sheet is real 3D geometry (boxes, upright and lying cylinders, extruded gears, open trays,
flat blades and rings) projected by an orthographic or perspective camera, shaded from a light
direction and filled back to front (painter's order) into a depth-tested canvas, with outlines
from the part and face boundaries. Styles: isometric CAD renders with balloons, photographed
manual pages, service-manual pages, line art with a colour parts list, toy instructions with a
parts box, sideways explodes, cylinder products, dark blueprints, drawers pulled toward the
viewer, and screenshots of CAD programs. Truth lists one entry per physical part in disassembly
order (first removed first, the base last); thumbnails, toolbar icons, view cubes and floors are
not parts.
"""

from __future__ import annotations

import argparse
import colorsys
import functools
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, ImageDraw, ImageFont

# ----------------------------------------------------------------------------------------------
# Colours: canonical names (as in app/vision/colors.py) and how this generator paints them.

PAINT: dict[str, tuple[int, int, int]] = {
    "red": (206, 44, 40), "orange": (242, 136, 34), "yellow": (236, 206, 42),
    "green": (48, 162, 70), "cyan": (38, 182, 196), "blue": (44, 94, 206),
    "purple": (134, 68, 182), "pink": (236, 124, 176), "brown": (128, 80, 44),
    "black": (34, 34, 36), "gray": (112, 114, 118), "silver": (186, 188, 193),
    "white": (245, 245, 243),
}
# Shading factor range per colour (darkest face, brightest face): narrow for greys so that a
# white part never shades into silver, wide enough for chromatic ones to look solid.
SHADE_RANGE: dict[str, tuple[float, float]] = {
    "white": (0.9, 1.0), "silver": (0.86, 1.07), "gray": (0.84, 1.14), "black": (0.8, 1.45),
    "brown": (0.8, 1.06), "orange": (0.76, 1.0), "yellow": (0.74, 1.0),
}
ACHROMATIC_V = {"white": (222, 250), "silver": (158, 212), "gray": (92, 134), "black": (20, 48)}
METALS = {"silver"}


def jitter_rgb(name: str, rng: np.random.Generator) -> np.ndarray:
    """The paint of a colour name with a small hue/saturation/value jitter that keeps the name."""
    r, g, b = (c / 255.0 for c in PAINT[name])
    h, s, v = colorsys.rgb_to_hsv(r, g, b)
    if name in ACHROMATIC_V:
        v = float(np.clip(v + rng.uniform(-0.02, 0.02), 0, 1))
    else:
        h = (h + rng.uniform(-0.012, 0.012)) % 1.0
        s = float(np.clip(s * rng.uniform(0.92, 1.04), 0, 1))
        v = float(np.clip(v * rng.uniform(0.96, 1.02), 0, 1))
    return np.array(colorsys.hsv_to_rgb(h, s, v)) * 255.0


def shade_rgb(base: np.ndarray, name: str, lam: float, spec: float = 0.0) -> np.ndarray:
    """A face colour: the base scaled into the name's shading range by lambert term `lam`."""
    lo, hi = SHADE_RANGE.get(name, (0.7, 1.0))
    rgb = base * (lo + (hi - lo) * float(np.clip(lam, 0, 1)))
    if name in METALS:
        rgb = rgb + spec * 0.3 * (255 - rgb)
    if name in ACHROMATIC_V:
        lo_v, hi_v = ACHROMATIC_V[name]
        rgb = np.clip(rgb, lo_v, hi_v)
    return np.clip(rgb, 0, 255)


# ----------------------------------------------------------------------------------------------
# Geometry: solids are lists of planar faces (with smoothing groups) and feature edges.


def unit(v) -> np.ndarray:
    """The vector scaled to length one."""
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def rot(axis, deg: float) -> np.ndarray:
    """Rotation matrix about `axis` by `deg` degrees (right hand)."""
    x, y, z = unit(axis)
    a = math.radians(deg)
    c, s, t = math.cos(a), math.sin(a), 1 - math.cos(a)
    return np.array([[t * x * x + c, t * x * y - s * z, t * x * z + s * y],
                     [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
                     [t * x * z - s * y, t * y * z + s * x, t * z * z + c]])


AXIS_ROT = {"z": np.eye(3), "x": rot((0, 1, 0), 90), "y": rot((1, 0, 0), -90)}


@dataclass
class Face:
    """A planar polygon of a solid; `rgb` None means the part's colour."""

    pts: np.ndarray
    normal: np.ndarray
    group: int
    rgb: tuple | None = None
    decal: bool = False
    two_sided: bool = False


@dataclass
class Solid:
    """Faces plus feature edges (p0, p1, face a, face b or -1, smooth) of one closed body."""

    faces: list[Face]
    edges: list[tuple]

    def moved(self, rmat=None, shift=(0, 0, 0)) -> Solid:
        """A copy rotated by `rmat` about the origin, then shifted."""
        m = np.eye(3) if rmat is None else np.asarray(rmat, float)
        t = np.asarray(shift, float)
        faces = [Face(f.pts @ m.T + t, f.normal @ m.T, f.group, f.rgb, f.decal, f.two_sided)
                 for f in self.faces]
        edges = [(a @ m.T + t, b @ m.T + t, fa, fb, s) for a, b, fa, fb, s in self.edges]
        return Solid(faces, edges)

    def decal(self, pts, normal, rgb, lift: float = 0.12) -> Solid:
        """Add a flat coloured polygon lying on one of the faces (a hole, a screen, a label)."""
        n = unit(normal)
        pts = np.asarray(pts, float) + n * lift
        group = max(f.group for f in self.faces) + 1
        self.faces.append(Face(pts, n, group, tuple(rgb), decal=True))
        idx = len(self.faces) - 1
        for i in range(len(pts)):
            self.edges.append((pts[i], pts[(i + 1) % len(pts)], idx, -1, False))
        return self


def signed_area(poly: np.ndarray) -> float:
    """Signed area of a 2D polygon (positive when counter-clockwise)."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def prism(poly, height: float, smooth_deg: float = 24.0) -> Solid:
    """Extrude a 2D polygon from z=0 to z=height; sides meeting under `smooth_deg` shade as one."""
    poly = np.asarray(poly, float)
    if signed_area(poly) < 0:
        poly = poly[::-1]
    n = len(poly)
    bot = np.c_[poly, np.zeros(n)]
    top = np.c_[poly, np.full(n, float(height))]
    d = np.roll(poly, -1, 0) - poly
    n2 = np.c_[d[:, 1], -d[:, 0]]
    n2 /= np.linalg.norm(n2, axis=1, keepdims=True)
    cosang = np.sum(n2 * np.roll(n2, 1, 0), axis=1)
    sharp = cosang < math.cos(math.radians(smooth_deg))
    groups = [0] * n
    g, start = 2, int(np.argmax(sharp)) if sharp.any() else 0
    for k in range(n):
        i = (start + k) % n
        if k > 0 and sharp[i]:
            g += 1
        groups[i] = g
    faces = [Face(top, np.array([0, 0, 1.0]), 0), Face(bot[::-1].copy(), np.array([0, 0, -1.0]), 1)]
    edges = []
    for i in range(n):
        j = (i + 1) % n
        faces.append(Face(np.array([bot[i], bot[j], top[j], top[i]]),
                          np.array([n2[i, 0], n2[i, 1], 0.0]), groups[i]))
        edges.append((top[i], top[j], 0, 2 + i, False))
        edges.append((bot[i], bot[j], 1, 2 + i, False))
        edges.append((bot[i], top[i], 2 + (i - 1) % n, 2 + i, not sharp[i]))
    return Solid(faces, edges)


def rect_poly(w: float, d: float) -> np.ndarray:
    """A w x d rectangle centred on the origin."""
    return np.array([[-w / 2, -d / 2], [w / 2, -d / 2], [w / 2, d / 2], [-w / 2, d / 2]])


def round_rect_poly(w: float, d: float, r: float, seg: int = 6) -> np.ndarray:
    """A w x d rectangle with corner radius r."""
    r = min(r, w / 2 - 1e-3, d / 2 - 1e-3)
    pts = []
    for cx, cy, a0 in ((w / 2 - r, -d / 2 + r, -90), (w / 2 - r, d / 2 - r, 0),
                       (-w / 2 + r, d / 2 - r, 90), (-w / 2 + r, -d / 2 + r, 180)):
        for k in range(seg + 1):
            a = math.radians(a0 + 90 * k / seg)
            pts.append((cx + r * math.cos(a), cy + r * math.sin(a)))
    return np.array(pts)


def circle_poly(r: float, n: int = 48, cx: float = 0, cy: float = 0) -> np.ndarray:
    """A regular n-gon approximating a circle."""
    a = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return np.c_[cx + r * np.cos(a), cy + r * np.sin(a)]


def gear_poly(r_root: float, r_tip: float, teeth: int) -> np.ndarray:
    """Outline of a spur gear: trapezoid teeth on a root circle."""
    pts = []
    pitch = 2 * math.pi / teeth
    for k in range(teeth):
        a = k * pitch
        for frac, r in ((0.0, r_root), (0.12, r_root), (0.22, r_tip), (0.42, r_tip),
                        (0.52, r_root), (0.76, r_root)):
            pts.append((r * math.cos(a + frac * pitch), r * math.sin(a + frac * pitch)))
    return np.array(pts)


def box(sx: float, sy: float, sz: float, center=(0, 0, 0), radius: float = 0.0) -> Solid:
    """An axis-aligned box (optionally with rounded vertical edges) centred at `center`."""
    poly = round_rect_poly(sx, sy, radius) if radius > 0 else rect_poly(sx, sy)
    c = np.asarray(center, float)
    return prism(poly, sz).moved(None, (c[0], c[1], c[2] - sz / 2))


def cyl(r: float, h: float, center=(0, 0, 0), axis: str = "z", n: int = 48) -> Solid:
    """A cylinder of radius r and length h along `axis`, centred at `center`."""
    s = prism(circle_poly(r, n), h).moved(None, (0, 0, -h / 2))
    return s.moved(AXIS_ROT[axis], center)


def gear(r_root: float, r_tip: float, teeth: int, h: float, center=(0, 0, 0),
         axis: str = "z") -> Solid:
    """A spur gear of thickness h along `axis`, centred at `center`."""
    s = prism(gear_poly(r_root, r_tip, teeth), h, smooth_deg=8).moved(None, (0, 0, -h / 2))
    return s.moved(AXIS_ROT[axis], center)


def open_box(w: float, d: float, h: float, t: float, center=(0, 0, 0)) -> list[Solid]:
    """A tray: floor and four walls of thickness t, outer size w x d x h, floor centred low."""
    cx, cy, cz = center
    z0 = cz - h / 2
    return [box(w, d, t, (cx, cy, z0 + t / 2)),
            box(w, t, h - t, (cx, cy - d / 2 + t / 2, z0 + t + (h - t) / 2)),
            box(w, t, h - t, (cx, cy + d / 2 - t / 2, z0 + t + (h - t) / 2)),
            box(t, d - 2 * t, h - t, (cx - w / 2 + t / 2, cy, z0 + t + (h - t) / 2)),
            box(t, d - 2 * t, h - t, (cx + w / 2 - t / 2, cy, z0 + t + (h - t) / 2))]


def flat_quad(corners, rgb=None, group: int = 0) -> Face:
    """A two-sided flat polygon (a blade, a ring segment)."""
    pts = np.asarray(corners, float)
    n = unit(np.cross(pts[1] - pts[0], pts[2] - pts[0]))
    return Face(pts, n, group, rgb, two_sided=True)


def sheet_solid(faces: list[Face]) -> Solid:
    """A body made of two-sided flat faces, with their outlines as edges."""
    edges = []
    for i, f in enumerate(faces):
        for k in range(len(f.pts)):
            edges.append((f.pts[k], f.pts[(k + 1) % len(f.pts)], i, -1, False))
    return Solid(faces, edges)


def ring_faces(r0: float, r1: float, z: float, n: int = 48) -> list[Face]:
    """A flat annulus in the plane z=const as two-sided quads."""
    a = np.linspace(0, 2 * math.pi, n + 1)
    out = []
    for k in range(n):
        p = [(r1 * math.cos(a[k]), r1 * math.sin(a[k]), z),
             (r1 * math.cos(a[k + 1]), r1 * math.sin(a[k + 1]), z),
             (r0 * math.cos(a[k + 1]), r0 * math.sin(a[k + 1]), z),
             (r0 * math.cos(a[k]), r0 * math.sin(a[k]), z)]
        out.append(flat_quad(p))
    return out


def top_circle(s: Solid, r: float, cx: float, cy: float, z: float, rgb, n: int = 32) -> Solid:
    """Add a circular decal (a hole, a terminal) on a face facing +z at height z."""
    pts = np.c_[circle_poly(r, n, cx, cy), np.full(n, z)]
    return s.decal(pts, (0, 0, 1), rgb)


def top_rect(s: Solid, x0, y0, x1, y1, z: float, rgb) -> Solid:
    """Add a rectangular decal on a face facing +z at height z."""
    pts = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]], float)
    return s.decal(pts, (0, 0, 1), rgb)


HOLE = (28, 28, 30)


@dataclass
class Part:
    """One physical part: a name, a canonical colour and its solids in assembled position."""

    name: str
    color: str
    solids: list[Solid]
    level: float = 0.0
    offset: np.ndarray | None = None  # explicit explode offset; None: stacked along the axis
    label: str = ""
    rgb: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def points(self) -> np.ndarray:
        """All face vertices in assembled position."""
        return np.concatenate([f.pts for s in self.solids for f in s.faces])

    def moved(self, rmat=None, shift=(0, 0, 0)) -> Part:
        """A copy with every solid rotated and shifted."""
        p = Part(self.name, self.color, [s.moved(rmat, shift) for s in self.solids], self.level,
                 None if self.offset is None else
                 (np.eye(3) if rmat is None else np.asarray(rmat)) @ self.offset,
                 self.label, self.rgb)
        return p


def transform(parts: list[Part], rmat=None, shift=(0, 0, 0)) -> list[Part]:
    """Rotate and shift a whole assembly."""
    return [p.moved(rmat, shift) for p in parts]


def explode(parts: list[Part], axis, gap: float) -> list[Part]:
    """Set explode offsets: levels are stacked along `axis` with `gap` between their extents;
    parts with an explicit offset keep it (added to their level's shift)."""
    axis = unit(axis)
    levels = sorted({p.level for p in parts})
    shift_of: dict[float, float] = {}
    top = None
    for lv in levels:
        members = [p for p in parts if p.level == lv and p.offset is None] or \
            [p for p in parts if p.level == lv]
        proj = np.concatenate([p.points() @ axis for p in members])
        if top is None:
            shift_of[lv] = 0.0
        else:
            shift_of[lv] = max(0.0, top + gap - proj.min())
        top = proj.max() + shift_of[lv]
    out = []
    for p in parts:
        extra = np.zeros(3) if p.offset is None else np.asarray(p.offset, float)
        q = p.moved(None, axis * shift_of[p.level] + extra)
        q.offset = None
        out.append(q)
    return out


# ----------------------------------------------------------------------------------------------
# Camera and rasteriser.


class Camera:
    """Orthographic (persp=0) or perspective camera looking at the scene from azimuth/elevation."""

    def __init__(self, azim: float, elev: float, persp: float = 0.0):
        self.azim, self.elev = azim, elev
        a, e = math.radians(azim), math.radians(elev)
        self.to_cam = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
        self.fwd = -self.to_cam
        self.right = unit(np.cross(self.fwd, (0, 0, 1)))
        self.up = np.cross(self.right, self.fwd)
        self.persp = persp
        self.eye = np.zeros(3)

    def aim(self, center: np.ndarray, radius: float) -> None:
        """Place a perspective camera at `persp` scene radii from the centre."""
        self.eye = center + self.to_cam * self.persp * radius

    def project(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unscaled screen coordinates (x right, y down) and nearness w (bigger is nearer)."""
        p = np.atleast_2d(p)
        if self.persp <= 0:
            return np.c_[p @ self.right, -(p @ self.up)], -(p @ self.fwd)
        q = p - self.eye
        depth = np.maximum(q @ self.fwd, 1e-6)
        return np.c_[(q @ self.right) / depth, -(q @ self.up) / depth], 1.0 / depth

    def facing(self, face: Face) -> bool:
        """Whether the face's front side is towards the camera."""
        if self.persp <= 0:
            return float(face.normal @ self.to_cam) > 1e-6
        return float(face.normal @ (self.eye - face.pts[0])) > 1e-6

    def light_dir(self, spin: float = 0.0) -> np.ndarray:
        """A key light from the upper left of the viewer (optionally spun about the vertical)."""
        lt = -0.55 * self.right + 0.45 * self.to_cam + 0.9 * np.array([0, 0, 1.0])
        return unit(rot((0, 0, 1), spin) @ lt)


@dataclass
class Look:
    """How a figure is drawn."""

    fill: str = "shaded"          # shaded | white | xray
    line_rgb: tuple = (22, 22, 24)
    line_px: float = 2.0
    crease_px: float = 1.2
    crease_rgb: tuple | None = None   # None: line colour; else a highlight colour (bevels)
    crease_alpha: float = 1.0
    floor: bool = False
    grid_rgb: tuple = (150, 155, 165)
    shadow: float = 0.0
    hidden_rgb: tuple = (110, 140, 190)
    xray_alpha: float = 0.22
    light_spin: float = 0.0
    margin: float = 0.08


@dataclass
class Figure:
    """A rendered figure: pixels, a part-index map and where each part is on the page."""

    img: np.ndarray
    pid: np.ndarray
    origin: tuple[int, int]
    anchors: dict[int, tuple[int, int]]
    bbox: tuple[int, int, int, int]
    to_px: Callable | None = None   # 3D points -> figure pixel coordinates

    def page_point(self, p) -> tuple[float, float]:
        """Where a 3D point lands on the page."""
        x, y = self.to_px(np.asarray(p, float))[0]
        return x + self.origin[0], y + self.origin[1]

    def page_anchor(self, k: int) -> tuple[int, int]:
        """Part k's anchor point in page coordinates."""
        x, y = self.anchors[k]
        return x + self.origin[0], y + self.origin[1]

    def page_bbox(self) -> tuple[int, int, int, int]:
        """Bounding box of all drawn parts in page coordinates."""
        x0, y0, x1, y1 = self.bbox
        return x0 + self.origin[0], y0 + self.origin[1], x1 + self.origin[0], y1 + self.origin[1]


def _fit(cam: Camera, pts: np.ndarray, w: int, h: int, margin: float):
    """Scale and offset mapping unscaled screen coordinates into a w x h box with a margin."""
    xy, _ = cam.project(pts)
    lo, hi = xy.min(0), xy.max(0)
    span = np.maximum(hi - lo, 1e-9)
    s = min(w * (1 - 2 * margin) / span[0], h * (1 - 2 * margin) / span[1])
    off = np.array([w, h]) / 2 - s * (lo + hi) / 2
    return s, off


def _fill_face(bufs, xy: np.ndarray, w: np.ndarray, rgb, pid: int, fid: int,
               depth_test: bool = True, alpha: float = 1.0) -> None:
    """Rasterise one polygon into the colour, nearness, part and face buffers."""
    col, zb, pb, fb = bufs
    hgt, wid = zb.shape
    x0, y0 = np.floor(xy.min(0)).astype(int)
    x1, y1 = np.ceil(xy.max(0)).astype(int) + 1
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, wid), min(y1, hgt)
    if x1 <= x0 or y1 <= y0:
        return
    mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
    poly = np.round((xy - [x0, y0]) * 16).astype(np.int32)
    cv2.fillPoly(mask, [poly], 1, lineType=cv2.LINE_8, shift=4)
    m = mask.astype(bool)
    if not m.any():
        return
    sub = (slice(y0, y1), slice(x0, x1))
    if depth_test:
        a = np.c_[xy, np.ones(len(xy))]
        coef, *_ = np.linalg.lstsq(a, w, rcond=None)
        yy, xx = np.mgrid[y0:y1, x0:x1].astype(np.float32)
        wz = coef[0] * xx + coef[1] * yy + coef[2]
        m &= wz > zb[sub]
        zb[sub][m] = wz[m]
    if alpha >= 1.0:
        col[sub][m] = rgb
    else:
        col[sub][m] = col[sub][m] * (1 - alpha) + np.asarray(rgb) * alpha
    pb[sub][m] = pid
    fb[sub][m] = fid


def _boundary(a: np.ndarray) -> np.ndarray:
    """Pixels on either side of a change in a label image."""
    e = np.zeros(a.shape, bool)
    dh = a[:, 1:] != a[:, :-1]
    e[:, 1:] |= dh
    e[:, :-1] |= dh
    dv = a[1:, :] != a[:-1, :]
    e[1:, :] |= dv
    e[:-1, :] |= dv
    return e


def _thicken(m: np.ndarray, px: float) -> np.ndarray:
    """Dilate a 2-pixel boundary mask to about `px` pixels wide."""
    k = int(round(px)) - 1
    if k <= 1:
        return m
    ker = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    return cv2.dilate(m.astype(np.uint8), ker).astype(bool)


def _paint(col: np.ndarray, mask: np.ndarray, rgb, alpha: float = 1.0) -> None:
    """Paint a colour over masked pixels."""
    if alpha >= 1:
        col[mask] = rgb
    else:
        col[mask] = col[mask] * (1 - alpha) + np.asarray(rgb, np.float32) * alpha


def render(parts: list[Part], cam: Camera, bg: np.ndarray, look: Look, ss: int = 2,
           origin=(0, 0)) -> Figure:
    """Render exploded parts into a copy of `bg` (H x W x 3 uint8) and find each part."""
    hgt, wid = bg.shape[:2]
    all_pts = np.concatenate([p.points() for p in parts])
    center = (all_pts.min(0) + all_pts.max(0)) / 2
    radius = float(np.linalg.norm(all_pts.max(0) - all_pts.min(0))) / 2
    cam.aim(center, radius)
    s, off = _fit(cam, all_pts, wid * ss, hgt * ss, look.margin)

    def screen(p):
        xy, w = cam.project(p)
        return xy * s + off, w

    col = cv2.resize(bg, (wid * ss, hgt * ss), interpolation=cv2.INTER_LINEAR).astype(np.float32)
    zb = np.full((hgt * ss, wid * ss), -np.inf, np.float32)
    pb = np.full(zb.shape, -1, np.int16)
    fb = np.full(zb.shape, -1, np.int32)
    light = cam.light_dir(look.light_spin)
    if look.floor:
        _floor(col, parts, cam, screen, all_pts, radius, light, look, ss)

    items = []
    fid = 0
    for k, part in enumerate(parts):
        for solid in part.solids:
            for face in solid.faces:
                front = cam.facing(face)
                if not front and not face.two_sided and look.fill != "xray":
                    continue
                xy, w = screen(face.pts)
                n = face.normal if front else -face.normal
                lam = 0.18 + 0.82 * max(0.0, float(n @ light))
                half = unit(light + cam.to_cam)
                spec = max(0.0, float(n @ half)) ** 24
                if look.fill == "white":
                    rgb = np.array([255.0, 255, 255])
                elif face.rgb is not None:
                    rgb = np.asarray(face.rgb, float) * (0.82 + 0.18 * lam)
                else:
                    rgb = shade_rgb(part.rgb, part.color, lam, spec)
                items.append((float(w.mean()) + (1e-4 if face.decal else 0), xy, w, rgb, k,
                              fid + face.group, front))
            fid += max(f.group for f in solid.faces) + 1
    items.sort(key=lambda t: t[0])
    bufs = (col, zb, pb, fb)
    if look.fill == "xray":
        for _, xy, w, rgb, k, g, _front in items:
            tint = 0.55 * np.asarray(rgb) + 0.45 * 255
            _fill_face(bufs, xy, w, tint, k, g, depth_test=False, alpha=look.xray_alpha)
        _xray_edges(col, parts, cam, screen, look, ss)
    else:
        for _, xy, w, rgb, k, g, _front in items:
            _fill_face(bufs, xy, w, rgb, k, g)
        sil = _thicken(_boundary(pb), look.line_px * ss)
        crease = _thicken(_boundary(fb), look.crease_px * ss) & ~sil & (pb >= 0)
        _paint(col, crease, look.crease_rgb or look.line_rgb, look.crease_alpha)
        _paint(col, sil, look.line_rgb)
    img = cv2.resize(np.clip(col, 0, 255).astype(np.uint8), (wid, hgt),
                     interpolation=cv2.INTER_AREA)
    pid = pb[ss // 2::ss, ss // 2::ss][:hgt, :wid]
    return Figure(img, pid, origin, _anchors(pid, len(parts)), _bbox(pid),
                  lambda p: screen(p)[0] / ss)


def _anchors(pid: np.ndarray, n: int) -> dict[int, tuple[int, int]]:
    """For each part, its most interior visible pixel (where a leader line should end)."""
    out = {}
    for k in range(n):
        m = (pid == k).astype(np.uint8)
        if m.sum() == 0:
            continue
        dist = cv2.distanceTransform(np.pad(m, 1), cv2.DIST_L2, 3)[1:-1, 1:-1]
        y, x = np.unravel_index(int(np.argmax(dist)), dist.shape)
        out[k] = (int(x), int(y))
    return out


def _bbox(pid: np.ndarray) -> tuple[int, int, int, int]:
    """Bounding box of all part pixels."""
    ys, xs = np.nonzero(pid >= 0)
    return int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())


def _floor(col, parts, cam, screen, all_pts, radius, light, look: Look, ss: int) -> None:
    """A perspective floor grid and soft shadows cast straight down-ish from the light."""
    z0 = float(all_pts[:, 2].min())
    c = (all_pts.min(0) + all_pts.max(0)) / 2
    step = radius / 4
    ext = radius * 2.2
    ticks = np.arange(-ext, ext + 1e-6, step)
    grid = np.zeros(col.shape[:2], np.float32)
    for t in ticks:
        for a, b in (((c[0] + t, c[1] - ext), (c[0] + t, c[1] + ext)),
                     ((c[0] - ext, c[1] + t), (c[0] + ext, c[1] + t))):
            seg = np.linspace(a, b, 24)
            p = np.c_[seg, np.full(len(seg), z0)]
            xy, _ = screen(p)
            fade = np.clip(1.2 - np.linalg.norm(seg - c[:2], axis=1) / ext, 0, 1)
            for i in range(len(seg) - 1):
                cv2.line(grid, tuple(np.round(xy[i]).astype(int)),
                         tuple(np.round(xy[i + 1]).astype(int)), float(fade[i]), max(1, ss),
                         cv2.LINE_AA)
    g = grid[..., None] * 0.55
    col[:] = col * (1 - g) + np.asarray(look.grid_rgb, np.float32) * g
    if look.shadow <= 0:
        return
    sdir = unit(light * np.array([0.35, 0.35, 1.0]))
    mask = np.zeros(col.shape[:2], np.uint8)
    for part in parts:
        for solid in part.solids:
            for face in solid.faces:
                p = face.pts - sdir * ((face.pts[:, 2] - z0) / sdir[2])[:, None]
                xy, _ = screen(p)
                cv2.fillPoly(mask, [np.round(xy * 4).astype(np.int32)], 255, cv2.LINE_8, 2)
    k = int(col.shape[1] / 90) | 1
    soft = cv2.GaussianBlur(mask.astype(np.float32) / 255, (0, 0), k / 2)[..., None]
    col[:] = col * (1 - look.shadow * soft)


def _xray_edges(col, parts, cam, screen, look: Look, ss: int) -> None:
    """Blueprint edges: visible feature edges and silhouettes bright, hidden ones dim."""
    for part in parts:
        for solid in part.solids:
            front = [cam.facing(f) or f.two_sided for f in solid.faces]
            for a, b, fa, fb, smooth in solid.edges:
                fa_front = front[fa]
                fb_front = front[fb] if fb >= 0 else fa_front
                if smooth and fa_front == fb_front:
                    continue
                vis = fa_front or fb_front
                xy, _ = screen(np.array([a, b]))
                p0, p1 = (tuple(np.round(q * 4).astype(int)) for q in xy)
                rgb = look.line_rgb if vis else look.hidden_rgb
                px = look.line_px if vis else look.crease_px
                cv2.line(col, p0, p1, tuple(float(c) for c in rgb), max(1, int(px * ss)),
                         cv2.LINE_AA, 2)


# ----------------------------------------------------------------------------------------------
# Products: parts in assembled position, listed in disassembly order (first removed first).


@dataclass
class Product:
    """An assembly: what it is, its parts and how it explodes."""

    kind: str           # "battery pack"
    task: str           # "Disassemble the battery pack"
    parts: list[Part]
    axis: tuple = (0, 0, 1)
    gap: float = 20.0


def choose(rng: np.random.Generator, options, k: int = 1):
    """k distinct random picks (one item when k == 1)."""
    idx = rng.choice(len(options), size=k, replace=False)
    picks = [options[int(i)] for i in idx]
    return picks[0] if k == 1 else picks


def paint(parts: list[Part], rng: np.random.Generator) -> list[Part]:
    """Give every part its jittered paint; identical parts (same name and colour) share it."""
    seen: dict[tuple[str, str], np.ndarray] = {}
    for p in parts:
        key = (p.name, p.color)
        if key not in seen:
            seen[key] = jitter_rgb(p.color, rng)
        p.rgb = seen[key]
    return parts


def chips(rng, w: float, d: float, z: float, n: int) -> list[Solid]:
    """Small black chips scattered on a board (drawn as part of the board)."""
    out = []
    for _ in range(n):
        cw, cd = rng.uniform(0.12, 0.22) * w, rng.uniform(0.15, 0.3) * d
        x = rng.uniform(-w / 2 + cw, w / 2 - cw) * 0.8
        y = rng.uniform(-d / 2 + cd, d / 2 - cd) * 0.8
        s = box(cw, cd, 2.0, (x, y, z + 1.0))
        for f in s.faces:
            f.rgb = PAINT["black"]
            f.decal = False
        out.append(s)
    return out


def coloured(s: Solid, rgb) -> Solid:
    """Paint every face of a solid a fixed colour (a detail drawn as part of another part)."""
    for f in s.faces:
        f.rgb = tuple(rgb)
    return s


def battery_pack(rng, n: int, rows: int = 1, cylinders: bool = False,
                 board: bool = False) -> Product:
    """A pack of n identical touching cells in a case, optional board, and a lid."""
    lid_c, cell_c, case_c = choose(rng, [("blue", "green", "gray"), ("black", "blue", "gray"),
                                         ("gray", "red", "black"), ("white", "blue", "black"),
                                         ("orange", "green", "black"), ("purple", "yellow", "gray"),
                                         ("red", "cyan", "gray"), ("green", "purple", "white")])
    per_row = math.ceil(n / rows)
    if cylinders:
        cr = rng.uniform(8.5, 10)
        cw = cd = 2 * cr
        ch = rng.uniform(60, 68)
    else:
        cw, cd, ch = rng.uniform(17, 23), rng.uniform(50, 64), rng.uniform(60, 76)
    cells = []
    for k in range(n):
        r, i = divmod(k, per_row)
        x = (i - (per_row - 1) / 2) * cw
        y = (r - (rows - 1) / 2) * cd
        if cylinders:
            s = cyl(cw / 2, ch, (x, y, ch / 2))
            top_circle(s, cw * 0.2, x, y, ch, PAINT["silver"], 20)
        else:
            s = box(cw, cd, ch, (x, y, ch / 2))
            for sx in (-1, 1):
                top_rect(s, x - cw * 0.22, y + sx * cd * 0.3 - 3, x + cw * 0.22,
                         y + sx * cd * 0.3 + 3, ch, PAINT["silver"])
        cells.append(Part("cell", cell_c, [s], level=1))
    bw, bd, t = per_row * cw, rows * cd, 3.0
    ow, od = bw + 2 * t + 2, bd + 2 * t + 2
    ch_case = ch * rng.uniform(0.45, 0.6) + t
    case = Part("case", case_c, open_box(ow, od, ch_case, t, (0, 0, ch_case / 2 - t)))
    lid_s = box(ow, od, 8, (0, 0, ch + 4.5), radius=3)
    for sx in (-1, 1):
        top_circle(lid_s, 3.2, sx * ow * 0.3, od * 0.25, ch + 8.5, HOLE, 24)
    lid = Part("lid", lid_c, [lid_s], level=3)
    parts = [lid]
    if board:
        if lid_c == "green":
            lid.color = "blue"
        bz = ch + 1.5
        b = [box(bw * 0.9, bd * 0.7, 1.6, (0, 0, bz))] + chips(rng, bw * 0.9, bd * 0.7,
                                                               bz + 0.8, 3)
        parts.append(Part("board", "green", b, level=2))
        if cell_c == "green":
            for c in cells:
                c.color = "blue"
    parts += cells + [case]
    return Product("battery pack", choose(rng, ["Disassemble the battery pack",
                                                "Take the battery pack apart"]),
                   paint(parts, rng), gap=rng.uniform(0.3, 0.42) * max(ow, od))


def power_tool_battery(rng, n: int = 5) -> Product:
    """A slide-on power-tool battery: cover, board, lying cells, cell holder, case."""
    cover_c = choose(rng, ["cyan", "yellow", "red", "orange"])
    cell_c = choose(rng, ["blue", "purple", "pink", "red" if cover_c != "red" else "blue"])
    r, ln = 9.0, 65.0
    w = n * 2 * r
    cells = []
    for i in range(n):
        x = (i - (n - 1) / 2) * 2 * r
        s = cyl(r, ln, (x, 0, r + 3), axis="y")
        cells.append(Part("cell", cell_c, [s], level=2))
    holder = []
    for sy in (-1, 1):
        p = box(w + 4, 4, 2 * r + 4, (0, sy * (ln / 2 + 2), r + 3))
        for i in range(n):
            x = (i - (n - 1) / 2) * 2 * r
            pts = np.c_[circle_poly(r * 0.55, 20, x, r + 3)]
            pts3 = np.c_[pts[:, 0], np.full(20, sy * (ln / 2 + 4)), pts[:, 1]]
            p.decal(pts3, (0, sy, 0), HOLE)
        holder.append(p)
    holder.append(box(w + 4, ln + 8, 3, (0, 0, 1.5)))
    ow, od = w + 16, ln + 22
    case = Part("case", "black", open_box(ow, od, 34, 3, (0, 0, 14)), level=0)
    board = Part("board", "green", [box(w * 0.9, ln * 0.7, 1.6, (0, 0, 2 * r + 5))]
                 + chips(rng, w * 0.9, ln * 0.7, 2 * r + 5.8, 3), level=3)
    cz = 2 * r + 7
    cover_s = [box(ow, od, 16, (0, 0, cz + 8), radius=5),
               box(ow * 0.55, od * 0.9, 10, (0, -od * 0.02, cz + 21), radius=2)]
    for sx in (-1, 1):
        cover_s.append(box(4, od * 0.9, 4, (sx * (ow * 0.275 + 2), -od * 0.02, cz + 24)))
    top_rect(cover_s[1], -ow * 0.12, -od * 0.43, ow * 0.12, -od * 0.37, cz + 26, HOLE)
    cover = Part("cover", cover_c, cover_s, level=4)
    parts = [cover, board] + cells + [Part("holder", "gray", holder, level=1), case]
    return Product("power tool battery", choose(rng, ["Take the power tool battery apart",
                                                      "Disassemble the power tool battery"]),
                   paint(parts, rng), gap=rng.uniform(20, 26))


def laptop(rng) -> Product:
    """A laptop: screen on its hinge, keyboard deck, battery and board, bottom base."""
    base_c = choose(rng, ["silver", "gray", "white"])
    kb_c = "black"
    w, d = 300.0, 210.0
    base = Part("base", base_c, open_box(w, d, 12, 2, (0, 0, 6)), level=0)
    bat = box(w * 0.55, 62, 7, (-w * 0.12, -d * 0.22, 5.5))
    battery = Part("battery", "gray" if base_c != "gray" else "black", [bat], level=1)
    brd = [box(w * 0.8, 70, 1.6, (0, d * 0.22, 3))] + chips(rng, w * 0.8, 70, 3.8, 4)
    brd = [s.moved(None, (0, d * 0.22, 0)) if i else s for i, s in enumerate(brd)]
    board = Part("board", "green", brd, level=1)
    kb = box(w, d, 4, (0, 0, 14))
    for row in range(5):
        for col in range(13):
            x0 = -w * 0.42 + col * w * 0.065
            y0 = d * 0.05 + row * d * 0.075
            top_rect(kb, x0, y0, x0 + w * 0.055, y0 + d * 0.06, 16, (62, 62, 66))
    top_rect(kb, -w * 0.14, -d * 0.44, w * 0.14, -d * 0.1, 16, (52, 52, 56))
    keyboard = Part("keyboard", kb_c, [kb], level=2)
    sc = box(w, 4, d * 0.98, (0, 0, 0))
    sc.decal(np.array([[-w * 0.46, -2, -d * 0.44], [w * 0.46, -2, -d * 0.44],
                       [w * 0.46, -2, d * 0.44], [-w * 0.46, -2, d * 0.44]]),
             (0, -1, 0), (24, 30, 46))
    sc = sc.moved(rot((1, 0, 0), -14), (0, d / 2 + 4, 16 + d * 0.49))
    screen = Part("screen", "black", [sc], level=2, offset=np.array([0, 60.0, 30]))
    parts = [screen, keyboard, battery, board, base]
    return Product("laptop", "Disassemble the laptop", paint(parts, rng), gap=rng.uniform(50, 64))


def phone(rng) -> Product:
    """A smartphone: screen, battery, board, mid frame, back cover (lying flat, z up)."""
    cover_c = choose(rng, ["blue", "purple", "pink", "red", "white", "orange"])
    w, d = 72.0, 150.0
    scr = box(w, d, 1.6, (0, 0, 8.8), radius=8)
    top_rect(scr, -w * 0.45, -d * 0.46, w * 0.45, d * 0.46, 9.6, (22, 26, 38))
    screen = Part("screen", "black", [scr], level=3)
    battery = Part("battery", choose(rng, ["gray", "silver"]),
                   [box(w * 0.8, d * 0.45, 4.5, (0, -d * 0.15, 4.5))], level=2)
    brd = [box(w * 0.85, d * 0.28, 1.2, (0, d * 0.3, 3))] + [
        s.moved(None, (0, d * 0.3, 0)) for s in chips(rng, w * 0.85, d * 0.28, 3.6, 3)]
    board = Part("board", "green", brd, level=2)
    frame = Part("frame", "silver", open_box(w, d, 6.8, 1.2, (0, 0, 4.6)), level=1)
    cov = box(w, d, 1.2, (0, 0, 0.6), radius=8)
    top_circle(cov, 5, -w * 0.28, d * 0.38, 1.2, (60, 60, 64), 24)
    cover = Part("cover", cover_c, [cov], level=0)
    parts = [screen, battery, board, frame, cover]
    return Product("phone", choose(rng, ["Disassemble the phone", "Take the smartphone apart"]),
                   paint(parts, rng), gap=rng.uniform(10, 16))


def router(rng, n_ant: int = 2) -> Product:
    """A wifi router: antennas, lid, board, base."""
    lid_c, base_c = choose(rng, [("white", "gray"), ("black", "gray"), ("white", "black"),
                                 ("blue", "white"), ("silver", "black")])
    w, d = 200.0, 140.0
    lid_s = box(w, d, 28, (0, 0, 26), radius=10)
    for k in range(7):
        y0 = -d * 0.3 + k * d * 0.09
        top_rect(lid_s, -w * 0.3, y0, w * 0.3, y0 + d * 0.035, 40, HOLE)
    for k in range(4):
        top_circle(lid_s, 1.8, -w * 0.3 + k * 10, -d * 0.42, 40, (60, 200, 90), 12)
    lid = Part("lid", lid_c, [lid_s], level=2)
    brd = [box(w * 0.85, d * 0.8, 1.6, (0, 0, 12))] + chips(rng, w * 0.85, d * 0.8, 12.8, 5)
    for k in range(3):
        brd.append(coloured(box(14, 12, 10, (-30 + k * 20, d * 0.34, 17.8)), PAINT["black"]))
    board = Part("board", "green", brd, level=1)
    base = Part("base", base_c, [box(w, d, 10, (0, 0, 5), radius=10)], level=0)
    ant_c = "black" if lid_c != "black" else "gray"
    ants = []
    for k in range(n_ant):
        x = (k - (n_ant - 1) / 2) * w * 0.8 / max(n_ant - 1, 1)
        ants.append(Part("antenna", ant_c, [cyl(5, 110, (x, d * 0.42, 95), n=24)], level=3))
    parts = ants + [lid, board, base]
    return Product("router", choose(rng, ["Disassemble the router",
                                          "Take the wifi router apart"]),
                   paint(parts, rng), gap=rng.uniform(18, 26))


def toy_car(rng) -> Product:
    """A toy car: body, four wheels pulled sideways, two axles, chassis."""
    body_c, chassis_c = choose(rng, [("red", "yellow"), ("blue", "white"), ("green", "gray"),
                                     ("orange", "blue"), ("yellow", "red"), ("purple", "silver")])
    wheel_r, wheel_w = 14.0, 10.0
    body_s = box(120, 58, 20, (0, 0, 33), radius=6)
    cab = box(60, 52, 18, (-8, 0, 52), radius=5)
    for sy in (-1, 1):
        y = sy * 26.1
        cab.decal(np.array([[-32, y, 46], [14, y, 46], [12, y, 58], [-28, y, 58]]),
                  (0, sy, 0), (70, 92, 112))
    top_rect(cab, -12, -18, 10, 18, 61, (80, 102, 122))
    body = Part("body", body_c, [body_s, cab], level=1)
    chassis = Part("chassis", chassis_c, [box(124, 60, 6, (0, 0, 20))], level=0)
    wheels, axles = [], []
    for x in (-38, 38):
        for sy in (-1, 1):
            s = cyl(wheel_r, wheel_w, (x, sy * 37, wheel_r), axis="y")
            pts = circle_poly(6, 24)
            s.decal(np.c_[x + pts[:, 0], np.full(24, sy * 42), wheel_r + pts[:, 1]], (0, sy, 0),
                    PAINT["silver"])
            wheels.append(Part("wheel", "black", [s], level=0,
                               offset=np.array([0, sy * 44.0, 0])))
        axles.append(Part("axle", "silver", [cyl(2.5, 84, (x, 0, wheel_r), axis="y", n=16)],
                          level=0, offset=np.array([0, 0, -6.0])))
    parts = [body] + wheels + axles + [chassis]
    return Product("toy car", choose(rng, ["Disassemble the toy car", "Take the toy car apart"]),
                   paint(parts, rng), gap=rng.uniform(40, 52))


def drawer_cabinet(rng, n: int = 3, top: bool = False) -> Product:
    """A cabinet of n drawers (front at -y) whose drawers pull out forward; optional top."""
    frame_c, drawer_c = choose(rng, [("white", "blue"), ("brown", "white"), ("gray", "yellow"),
                                     ("white", "green"), ("black", "red"), ("silver", "orange")])
    w, d, dh, t = 400.0, 340.0, 110.0, 14.0
    h = n * dh + 2 * t
    fr = [box(t, d, h, (-w / 2 + t / 2, 0, h / 2)), box(t, d, h, (w / 2 - t / 2, 0, h / 2)),
          box(w - 2 * t, d, t, (0, 0, t / 2)), box(w - 2 * t, t, h - 2 * t, (0, d / 2 - t / 2,
                                                                              h / 2))]
    for k in range(1, n):
        fr.append(box(w - 2 * t, 20, 6, (0, -d / 2 + 10, t + k * dh)))
    if not top:
        fr.append(box(w, d, t, (0, 0, h - t / 2)))
    parts = []
    if top:
        parts.append(Part("top", choose(rng, [c for c in ("brown", "black", "gray")
                                              if c != frame_c]),
                          [box(w + 20, d + 16, 18, (0, -4, h + 9))], level=1))
    drawers = []
    for k in range(n):
        z0 = h - t - (k + 1) * dh + 6
        body = open_box(w - 2 * t - 8, d - 30, dh - 22, 8, (0, 8, z0 + (dh - 22) / 2))
        front = box(w - 2 * t - 4, 12, dh - 8, (0, -d / 2 + 6, z0 + (dh - 8) / 2 - 2))
        yf = -d / 2 - 0.1
        zc = z0 + (dh - 8) * 0.62
        front.decal(np.array([[-45, yf, zc - 7], [45, yf, zc - 7], [45, yf, zc + 7],
                              [-45, yf, zc + 7]]), (0, -1, 0), HOLE)
        pull = d * (0.85 + 0.22 * k)
        drawers.append(Part("drawer", drawer_c, body + [front], level=0,
                            offset=np.array([0, -pull, 0])))
    parts += drawers + [Part("frame", frame_c, fr, level=0)]
    return Product("drawer cabinet", choose(rng, ["Disassemble the drawer cabinet",
                                                  "Take the chest of drawers apart"]),
                   paint(parts, rng), axis=(0, 0, 1), gap=rng.uniform(40, 60))


def gearbox(rng, n_gears: int = 2) -> Product:
    """A gearbox: cover, gears on shafts, shafts, housing with shaft holes."""
    housing_c, cover_c = choose(rng, [("gray", "silver"), ("blue", "gray"), ("silver", "blue"),
                                      ("black", "silver"), ("gray", "orange")])
    gear_cs = choose(rng, ["yellow", "white", "orange", "green", "red"], 2)
    radii = [30.0, 18.0, 22.0][:n_gears]
    xs = [-34.0, 17.0, 58.0][:n_gears]
    w = (xs[-1] + radii[-1]) - (xs[0] - radii[0]) + 30
    cx = (xs[-1] + radii[-1] + xs[0] - radii[0]) / 2
    d = 2 * max(radii) + 30
    hs = open_box(w, d, 52, 5, (cx, 0, 21))
    for x in xs:
        top_circle(hs[0], 5.5, x, 0, 0, HOLE, 24)
    housing = Part("housing", housing_c, hs, level=0)
    cov = box(w, d, 6, (cx, 0, 50))
    for x in xs:
        top_circle(cov, 5.5, x, 0, 53, HOLE, 24)
    for sx in (-1, 1):
        for sy in (-1, 1):
            top_circle(cov, 2.5, cx + sx * (w / 2 - 8), sy * (d / 2 - 8), 53, HOLE, 16)
    cover = Part("cover", cover_c, [cov], level=3)
    gears, shafts = [], []
    for i, (x, r) in enumerate(zip(xs, radii, strict=True)):
        teeth = int(round(r * 0.75))
        g = gear(r - 3, r + 1.5, teeth, 10, (x, 0, 26))
        top_circle(g, 4.5, x, 0, 31, HOLE, 20)
        gears.append(Part("gear", gear_cs[i % 2 if n_gears > 2 else i], [g], level=2))
        shafts.append(Part("shaft", "silver", [cyl(4, 44, (x, 0, 22), n=20)], level=1))
    parts = [cover] + gears + shafts + [housing]
    return Product("gearbox", choose(rng, ["Disassemble the gearbox",
                                           "Take the gearbox apart"]),
                   paint(parts, rng), gap=rng.uniform(38, 48))


def toolbox(rng) -> Product:
    """A toolbox: handle, lid, lift-out tray, case."""
    case_c, tray_c, handle_c = choose(rng, [("red", "black", "black"), ("blue", "gray", "black"),
                                            ("yellow", "black", "gray"),
                                            ("green", "orange", "black")])
    w, d, h = 300.0, 160.0, 130.0
    case = Part("case", case_c, open_box(w, d, h, 4, (0, 0, h / 2)), level=0)
    tray = Part("tray", tray_c, open_box(w - 10, d - 10, 40, 3, (0, 0, h - 22)), level=1)
    lid = Part("lid", case_c, [box(w + 4, d + 4, 28, (0, 0, h + 14), radius=6)], level=2)
    hz = h + 28
    handle = Part("handle", handle_c, [box(14, 20, 24, (-70, 0, hz + 12)),
                                       box(14, 20, 24, (70, 0, hz + 12)),
                                       box(160, 22, 14, (0, 0, hz + 30), radius=6)], level=3)
    parts = [handle, lid, tray, case]
    return Product("toolbox", choose(rng, ["Disassemble the toolbox", "Take the toolbox apart"]),
                   paint(parts, rng), gap=rng.uniform(50, 64))


def furniture(rng, round_top: bool = False, apron: bool = True) -> Product:
    """A table or stool without a base: top (or seat), optional apron frame, four legs."""
    top_c, leg_c = choose(rng, [("brown", "black"), ("white", "silver"), ("brown", "brown"),
                                ("black", "silver"), ("white", "brown"), ("yellow", "gray")])
    if round_top:
        r, hgt = rng.uniform(150, 175), 420.0
        top = Part("seat", top_c, [cyl(r, 32, (0, 0, hgt + 16), n=64)], level=2)
        legs = [Part("leg", leg_c, [cyl(14, hgt, (r * 0.6 * math.cos(a), r * 0.6 * math.sin(a),
                                                 hgt / 2), n=24)], level=0)
                for a in np.linspace(math.pi / 4, 2 * math.pi + math.pi / 4, 4, endpoint=False)]
        parts = [top] + legs
        kind, task = "stool", choose(rng, ["Disassemble the stool", "Take the stool apart"])
    else:
        w, d, hgt = 640.0, 400.0, 420.0
        top = Part("top", top_c, [box(w, d, 26, (0, 0, hgt + 13), radius=8)], level=2)
        legs = [Part("leg", leg_c, [box(40, 40, hgt - 4, (sx * (w / 2 - 45), sy * (d / 2 - 45),
                                                         (hgt - 4) / 2))], level=0)
                for sx in (-1, 1) for sy in (-1, 1)]
        parts = [top]
        if apron:
            fr = [box(w - 170, 20, 70, (0, sy * (d / 2 - 45), hgt - 40)) for sy in (-1, 1)] + \
                 [box(20, d - 130, 70, (sx * (w / 2 - 45), 0, hgt - 40)) for sx in (-1, 1)]
            parts.append(Part("frame", leg_c if leg_c != "silver" else "gray", fr, level=1))
        parts += legs
        kind, task = "table", choose(rng, ["Disassemble the table", "Take the table apart"])
    return Product(kind, task, paint(parts, rng), gap=rng.uniform(50, 80))


def fan_parts(rng, y0: float = 0.0) -> list[Part]:
    """A fan head facing -y: guard, fan, motor, housing (housing front face at y=y0)."""
    housing_c, fan_c, guard_c = choose(rng, [("white", "blue", "silver"),
                                             ("black", "orange", "silver"),
                                             ("gray", "black", "silver"),
                                             ("white", "cyan", "gray"), ("blue", "white", "gray")])
    hs = box(150, 150, 46, (0, 0, 0), radius=12).moved(rot((1, 0, 0), -90), (0, y0 + 23, 0))
    front = np.c_[circle_poly(64, 48)]
    hs.decal(np.c_[front[:, 0], np.full(48, y0), front[:, 1]], (0, -1, 0), (46, 46, 50))
    housing = Part("housing", housing_c, [hs], level=0)
    motor = Part("motor", "gray" if housing_c != "gray" else "black",
                 [cyl(20, 30, (0, y0 - 15, 0), axis="y")], level=1)
    blades = []
    for k in range(5):
        a = 2 * math.pi * k / 5
        rmat = rot((0, 1, 0), math.degrees(a))
        quad = np.array([[12, 0, -9], [58, 0, -14], [58, 0, 14], [12, 0, 9]]) @ \
            rot((1, 0, 0), 28).T
        blades.append(flat_quad(quad @ rmat.T + (0, y0 - 44, 0)))
    fan = Part("fan", fan_c, [cyl(13, 18, (0, y0 - 44, 0), axis="y", n=32),
                              sheet_solid(blades)], level=2)
    guard_faces = []
    for r0 in (22, 40, 56):
        guard_faces += ring_faces(r0, r0 + 2.4, 0, 48)
    guard_faces += ring_faces(64, 70, 0, 48)
    for k in range(8):
        a = 2 * math.pi * k / 8
        c, s = math.cos(a), math.sin(a)
        p = [(c * 10 - s * 1.4, s * 10 + c * 1.4, 0), (c * 65 - s * 1.4, s * 65 + c * 1.4, 0),
             (c * 65 + s * 1.4, s * 65 - c * 1.4, 0), (c * 10 + s * 1.4, s * 10 - c * 1.4, 0)]
        guard_faces.append(flat_quad(p))
    guard_faces += ring_faces(0.01, 10, 0, 24)
    gs = sheet_solid(guard_faces).moved(rot((1, 0, 0), -90), (0, y0 - 70, 0))
    guard = Part("guard", guard_c, [gs], level=3)
    return [guard, fan, motor, housing]


def fan_unit(rng) -> Product:
    """A fan unit exploding toward the viewer (-y)."""
    return Product("fan unit", choose(rng, ["Disassemble the fan unit", "Take the fan apart"]),
                   paint(fan_parts(rng), rng), axis=(0, -1, 0), gap=rng.uniform(18, 26))


def cyl_battery(rng, n: int = 3) -> Product:
    """A cylindrical battery: cap, n stacked cells, tube."""
    tube_c, cell_c, cap_c = choose(rng, [("silver", "blue", "black"), ("gray", "green", "red"),
                                         ("silver", "orange", "black"),
                                         ("black", "yellow", "silver"),
                                         ("white", "purple", "gray")])
    ch = 52.0
    th = n * ch + 6
    tube = cyl(21, th, (0, 0, th / 2), n=64)
    top_circle(tube, 18.5, 0, 0, th, (40, 40, 44), 64)
    parts = [Part("cap", cap_c, [top_circle(cyl(22, 14, (0, 0, th + 7), n=64), 5, 0, 0, th + 14,
                                            PAINT["silver"], 24)], level=n + 1)]
    for k in range(n - 1, -1, -1):
        z = 3 + k * ch + ch / 2
        s = cyl(17, ch - 1, (0, 0, z), n=64)
        top_circle(s, 5, 0, 0, z + ch / 2 - 0.5, PAINT["silver"], 24)
        parts.append(Part("cell", cell_c, [s], level=k + 1))
    parts.append(Part("tube", tube_c, [tube], level=0))
    return Product("cylindrical battery", choose(rng, ["Disassemble the cylindrical battery",
                                                       "Take the battery apart"]),
                   paint(parts, rng), gap=rng.uniform(12, 20))


def motor(rng) -> Product:
    """A small DC motor lying along x: cap, two brushes, shaft, rotor, can."""
    can_c, cap_c = choose(rng, [("silver", "black"), ("gray", "white"), ("silver", "blue")])
    can = cyl(26, 64, (0, 0, 32), axis="x", n=64)
    pts = circle_poly(22, 64)
    can.decal(np.c_[np.full(64, -0.1), pts[:, 0], 32 + pts[:, 1]], (-1, 0, 0), (40, 40, 44))
    rotor = Part("rotor", "orange", [cyl(20, 40, (10, 0, 32), axis="x", n=48)], level=1)
    shaft = Part("shaft", "silver", [cyl(3, 88, (10, 0, 32), axis="x", n=16)], level=2)
    brushes = [Part("brush", "gray" if can_c == "silver" else "black",
                    [box(14, 8, 8, (-4, 0, 32 + sz * 14))], level=3,
                    offset=np.array([0, 0, sz * 24.0])) for sz in (1, -1)]
    cap = cyl(26, 12, (-8, 0, 32), axis="x", n=64)
    pts = circle_poly(5, 24)
    cap.decal(np.c_[np.full(24, -14.1), pts[:, 0], 32 + pts[:, 1]], (-1, 0, 0), HOLE)
    parts = [Part("cap", cap_c, [cap], level=4)] + brushes + [shaft, rotor,
                                                             Part("can", can_c, [can])]
    return Product("motor", choose(rng, ["Disassemble the electric motor",
                                         "Take the motor apart"]),
                   paint(parts, rng), axis=(-1, 0, 0), gap=rng.uniform(14, 22))


def desk_fan(rng) -> Product:
    """A desk fan in two sub-assemblies: the head (guard, fan, motor, housing), the stand."""
    head = fan_parts(rng)
    stand_c, base_c = choose(rng, [("silver", "black"), ("gray", "white"), ("black", "gray")])
    stand = Part("stand", stand_c, [cyl(9, 150, (0, 0, 75 + 20), n=32)], level=1)
    base = Part("base", base_c, [cyl(80, 20, (0, 0, 10), n=64)], level=0)
    return Product("desk fan", choose(rng, ["Disassemble the desk fan", "Take the fan apart"]),
                   paint(head + [stand, base], rng), axis=(0, -1, 0), gap=rng.uniform(18, 26))


# ----------------------------------------------------------------------------------------------
# Pages: text, balloons, leader lines, tables.

FONT_FILES = {
    "sans": ["dejavu/DejaVuSans.ttf", "liberation/LiberationSans-Regular.ttf"],
    "bold": ["dejavu/DejaVuSans-Bold.ttf", "liberation/LiberationSans-Bold.ttf"],
    "mono": ["dejavu/DejaVuSansMono.ttf", "liberation/LiberationMono-Regular.ttf"],
    "serif": ["dejavu/DejaVuSerif.ttf", "liberation/LiberationSerif-Regular.ttf"],
    "cond": ["dejavu/DejaVuSansCondensed.ttf", "liberation/LiberationSansNarrow-Regular.ttf"],
    "condb": ["dejavu/DejaVuSansCondensed-Bold.ttf", "liberation/LiberationSansNarrow-Bold.ttf"],
}


@functools.lru_cache(maxsize=256)
def font(kind: str, size: int) -> ImageFont.FreeTypeFont:
    """A TrueType font of the given family and pixel size (Pillow's default as a fallback)."""
    for rel in FONT_FILES[kind]:
        try:
            return ImageFont.truetype(f"/usr/share/fonts/truetype/{rel}", max(6, int(size)))
        except OSError:
            continue
    return ImageFont.load_default(size=max(6, int(size)))


class Page:
    """A sheet being drawn: a Pillow image with drawing helpers."""

    def __init__(self, w: int, h: int, rgb=(255, 255, 255)):
        self.img = Image.new("RGB", (int(w), int(h)), tuple(rgb))
        self.draw = ImageDraw.Draw(self.img)

    @property
    def w(self) -> int:
        """Width in pixels."""
        return self.img.width

    @property
    def h(self) -> int:
        """Height in pixels."""
        return self.img.height

    def set_array(self, arr: np.ndarray) -> None:
        """Replace the pixels."""
        self.img = Image.fromarray(np.clip(arr, 0, 255).astype(np.uint8))
        self.draw = ImageDraw.Draw(self.img)

    def figure(self, parts: list[Part], cam: Camera, look: Look, rect) -> Figure:
        """Render exploded parts into a page rectangle and check every part shows."""
        x0, y0, x1, y1 = (int(v) for v in rect)
        bg = np.asarray(self.img)[y0:y1, x0:x1].copy()
        fig = render(parts, cam, bg, look, origin=(x0, y0))
        self.img.paste(Image.fromarray(fig.img), (x0, y0))
        min_px = max(40, int(0.00025 * (x1 - x0) * (y1 - y0)))
        for k, p in enumerate(parts):
            if int((fig.pid == k).sum()) < min_px:
                raise ValueError(f"part {k} ({p.name}) is hidden in the figure")
        return fig

    def text(self, xy, s: str, size: float, kind: str = "sans", fill=(20, 20, 20),
             anchor: str = "la") -> tuple[int, int, int, int]:
        """Draw text and return its box."""
        f = font(kind, int(size))
        self.draw.text(tuple(int(v) for v in xy), s, font=f, fill=tuple(fill), anchor=anchor)
        return self.draw.textbbox(tuple(int(v) for v in xy), s, font=f, anchor=anchor)

    def text_w(self, s: str, size: float, kind: str = "sans") -> int:
        """Width of a text."""
        x0, _, x1, _ = self.draw.textbbox((0, 0), s, font=font(kind, int(size)))
        return x1 - x0


def groups(parts: list[Part]) -> list[tuple[str, str, list[int]]]:
    """Identical parts grouped (name, colour, indices), in order of first appearance."""
    out: dict[tuple[str, str], list[int]] = {}
    for k, p in enumerate(parts):
        out.setdefault((p.name, p.color), []).append(k)
    return [(n, c, ks) for (n, c), ks in out.items()]


def title_case(name: str) -> str:
    """'cell' -> 'Cell'."""
    return name[:1].upper() + name[1:]


def _spread(ys: list[float], sep: float, lo: float, hi: float) -> list[float]:
    """Move sorted label positions apart by at least `sep`, keeping them inside [lo, hi]."""
    out = list(ys)
    for i in range(1, len(out)):
        out[i] = max(out[i], out[i - 1] + sep)
    if out and out[-1] > hi:
        shift = out[-1] - hi
        out = [y - shift for y in out]
        for i in range(len(out) - 2, -1, -1):
            out[i] = min(out[i], out[i + 1] - sep)
    return [max(lo, y) for y in out]


def callouts(page: Page, fig: Figure, items: list[tuple[int, str]], kind: str = "balloon",
             size: float = 20, ink=(20, 20, 20), paper=(255, 255, 255), gap: float = 40,
             bounds=None, line_w: int = 2, font_kind: str = "sans") -> None:
    """Labels around the figure with haloed leader lines to their parts (balloon|text|box)."""
    bx0, by0, bx1, by1 = fig.page_bbox()
    bounds = bounds or (0, 0, page.w, page.h)
    cx = (bx0 + bx1) / 2
    sides: dict[str, list] = {"L": [], "R": []}
    for k, label in items:
        ax, ay = fig.page_anchor(k)
        sides["L" if ax < cx else "R"].append((ay, ax, label))
    while abs(len(sides["L"]) - len(sides["R"])) > 1:
        big, small = ("L", "R") if len(sides["L"]) > len(sides["R"]) else ("R", "L")
        move = max(sides[big], key=lambda t: t[1]) if big == "L" else \
            min(sides[big], key=lambda t: t[1])
        sides[big].remove(move)
        sides[small].append(move)
    r = size * 0.95
    for side, entries in sides.items():
        entries.sort()
        ys = _spread([e[0] for e in entries], 2.6 * r if kind == "balloon" else 1.9 * size,
                     bounds[1] + 2 * r, bounds[3] - 2 * r)
        for (ay, ax, label), y in zip(entries, ys, strict=True):
            if kind == "balloon":
                x = bx0 - gap - r if side == "L" else bx1 + gap + r
                x = min(max(x, bounds[0] + r + 4), bounds[2] - r - 4)
                end = (x + r, y) if side == "L" else (x - r, y)
                page.draw.line([end, (ax, ay)], fill=tuple(paper), width=line_w + 4)
                page.draw.line([end, (ax, ay)], fill=tuple(ink), width=line_w)
                page.draw.ellipse([ax - line_w * 1.6, ay - line_w * 1.6, ax + line_w * 1.6,
                                   ay + line_w * 1.6], fill=tuple(ink))
                page.draw.ellipse([x - r, y - r, x + r, y + r], fill=tuple(paper),
                                  outline=tuple(ink), width=line_w)
                page.text((x, y), label, size, font_kind, ink, "mm")
            else:
                tw = page.text_w(label, size, font_kind)
                if side == "L":
                    x = max(bx0 - gap, bounds[0] + tw + 8)
                    box_ = page.text((x, y), label, size, font_kind, ink, "rm")
                    end = (box_[2] + 6, y)
                else:
                    x = min(bx1 + gap, bounds[2] - tw - 8)
                    box_ = page.text((x, y), label, size, font_kind, ink, "lm")
                    end = (box_[0] - 6, y)
                if kind == "box":
                    page.draw.rectangle([box_[0] - 5, box_[1] - 4, box_[2] + 5, box_[3] + 4],
                                        outline=tuple(ink), width=max(1, line_w - 1))
                    end = (end[0] + (5 if side == "L" else -5), y)
                knee = (end[0] + (gap * 0.4 if side == "L" else -gap * 0.4), y)
                page.draw.line([end, knee, (ax, ay)], fill=tuple(paper), width=line_w + 4)
                page.draw.line([end, knee, (ax, ay)], fill=tuple(ink), width=line_w)
                page.draw.ellipse([ax - line_w * 1.5, ay - line_w * 1.5, ax + line_w * 1.5,
                                   ay + line_w * 1.5], fill=tuple(ink))


def table(page: Page, x: float, y: float, headers: list[str], rows: list[list[str]],
          widths: list[float], size: float, ink=(25, 25, 25), head_fill=(228, 228, 228),
          line_w: int = 2, kind: str = "sans") -> tuple[float, float]:
    """A ruled table; returns its bottom-right corner."""
    rh = size * 1.8
    xs = [x]
    for w in widths:
        xs.append(xs[-1] + w)
    page.draw.rectangle([x, y, xs[-1], y + rh], fill=tuple(head_fill) if head_fill else None)
    for r, row in enumerate([headers] + rows):
        yy = y + r * rh
        for c, cell in enumerate(row):
            page.text((xs[c] + size * 0.45, yy + rh / 2), cell, size,
                      "bold" if r == 0 else kind, ink, "lm")
    y1 = y + rh * (len(rows) + 1)
    for r in range(len(rows) + 2):
        page.draw.line([(x, y + r * rh), (xs[-1], y + r * rh)], fill=tuple(ink), width=line_w)
    for xx in xs:
        page.draw.line([(xx, y), (xx, y1)], fill=tuple(ink), width=line_w)
    return xs[-1], y1


def frame_border(page: Page, m: float, ink=(30, 30, 30), w: int = 3) -> None:
    """A drawing-sheet border: a heavy outer and a thin inner rectangle."""
    page.draw.rectangle([m, m, page.w - m, page.h - m], outline=tuple(ink), width=w)
    page.draw.rectangle([m + 2.5 * w, m + 2.5 * w, page.w - m - 2.5 * w, page.h - m - 2.5 * w],
                        outline=tuple(ink), width=max(1, w // 2))


def title_block(page: Page, x1: float, y1: float, title: str, rng, size: float,
                ink=(25, 25, 25)) -> None:
    """A CAD title block ending at (x1, y1)."""
    w, rh = size * 22, size * 1.9
    x0, y0 = x1 - w, y1 - 3 * rh
    page.draw.rectangle([x0, y0, x1, y1], outline=tuple(ink), width=2)
    for k in (1, 2):
        page.draw.line([(x0, y0 + k * rh), (x1, y0 + k * rh)], fill=tuple(ink), width=1)
    page.draw.line([(x0 + w * 0.5, y0 + rh), (x0 + w * 0.5, y1)], fill=tuple(ink), width=1)
    page.text((x0 + size * 0.5, y0 + rh / 2), title.upper(), size, "bold", ink, "lm")
    page.text((x0 + size * 0.5, y0 + 1.5 * rh), f"DWG NO. {rng.integers(1000, 9999)}-"
              f"{rng.integers(10, 99)}", size * 0.8, "sans", ink, "lm")
    page.text((x0 + w * 0.5 + size * 0.5, y0 + 1.5 * rh), f"SCALE 1:{rng.integers(1, 5)}",
              size * 0.8, "sans", ink, "lm")
    page.text((x0 + size * 0.5, y0 + 2.5 * rh), "SHEET 1 OF 1", size * 0.8, "sans", ink, "lm")
    page.text((x0 + w * 0.5 + size * 0.5, y0 + 2.5 * rh), "UNITS: mm", size * 0.8, "sans", ink,
              "lm")


def part_list_rows(parts: list[Part], colour: bool = False) -> list[list[str]]:
    """Rows ITEM / NAME / QTY (/ COLOUR) of the grouped parts."""
    rows = []
    for i, (n, c, ks) in enumerate(groups(parts), start=1):
        row = [str(i), title_case(n), str(len(ks))]
        if colour:
            row.append(title_case(c))
        rows.append(row)
    return rows


def legend_text(parts: list[Part], style: str = "off") -> str:
    """A one-line legend such as '1 Lid   2 Cell (4 off)   3 Case'."""
    bits = []
    for i, (n, _c, ks) in enumerate(groups(parts), start=1):
        qty = ""
        if len(ks) > 1:
            qty = f" ({len(ks)} off)" if style == "off" else f" x{len(ks)}"
        bits.append(f"{i} {title_case(n)}{qty}")
    return "   ".join(bits)


def number_items(parts: list[Part], letters: bool = False, each: bool = False):
    """Callout items: one per group (pointing at its first part) or one per physical part."""
    items = []
    for i, (_n, _c, ks) in enumerate(groups(parts)):
        tag = chr(ord("A") + i) if letters else str(i + 1)
        for k in (ks if each else ks[:1]):
            items.append((k, tag))
    return items


def gradient(w: int, h: int, top, bottom, horizontal: bool = False) -> np.ndarray:
    """A linear colour gradient image."""
    t = np.linspace(0, 1, w if horizontal else h, dtype=np.float32)
    cols = np.asarray(top, np.float32) * (1 - t[:, None]) + np.asarray(bottom, np.float32) * \
        t[:, None]
    if horizontal:
        return np.broadcast_to(cols[None, :, :], (h, w, 3)).copy()
    return np.broadcast_to(cols[:, None, :], (h, w, 3)).copy()


# ----------------------------------------------------------------------------------------------
# Sheets: one drawing function per style.


@dataclass
class Sheet:
    """One sheet of the set: which product, drawn how."""

    stem: str
    style: str
    build: Callable
    draw: Callable
    size: int
    text: str = ""                 # what text the sheet carries (style specific)
    explode: str = "vertical"      # vertical | sideways | tilted | natural
    jpeg: bool = False
    pre: np.ndarray | None = None  # rotation applied before orienting the explode
    azim: float = 45.0
    elev: float = 32.0
    gap: float = 1.0               # scales the product's explode gap
    title: str = ""


def exploded(prod: Product, sh: Sheet, rng) -> tuple[list[Part], str]:
    """The product's parts oriented for the sheet and exploded; and a word for the axis."""
    parts, axis = prod.parts, np.asarray(prod.axis, float)
    if sh.pre is not None:
        parts, axis = transform(parts, sh.pre), sh.pre @ axis
    word = "vertical" if abs(axis[2]) > 0.9 else "horizontal"
    if sh.explode == "sideways":
        rmat = AXIS_ROT["x"] if abs(axis[2]) > 0.9 else rot((0, 0, 1), 90)
        parts, axis, word = transform(parts, rmat), rmat @ axis, "sideways, left to right"
    elif sh.explode == "tilted":
        about = np.cross(axis, (0, 0, 1))
        about = about if np.linalg.norm(about) > 1e-6 else np.array([0, 1.0, 0])
        rmat = rot(about, rng.uniform(24, 34))
        parts, axis, word = transform(parts, rmat), rmat @ axis, "tilted"
    elif sh.explode == "forward":
        word = "drawers pulled toward the viewer"
    return explode(parts, axis, prod.gap * sh.gap), word


def camera(sh: Sheet, rng, persp: float = 0.0) -> Camera:
    """The sheet's camera with a little jitter."""
    return Camera(sh.azim + rng.uniform(-4, 4), sh.elev + rng.uniform(-3, 3), persp)


def draw_iso(prod: Product, rng, sh: Sheet):
    """Isometric CAD render: frame, title, balloons, optional BOM / letter key / legend."""
    W = sh.size
    H = int(W * rng.uniform(0.68, 0.76))
    page = Page(W, H)
    m, fs = W * 0.02, W / 72
    frame_border(page, m, w=max(2, W // 700))
    page.text((m + 2.5 * fs, m + 2 * fs), f"EXPLODED VIEW - {sh.title.upper()}", fs * 1.25,
              "bold")
    parts, word = exploded(prod, sh, rng)
    cam = Camera(45 + rng.uniform(-4, 4), 35.26 + rng.uniform(-2, 2))
    look = Look(line_px=max(1.6, W / 800), crease_px=max(1.0, W / 1400))
    right = W * 0.68 if sh.text == "bom" else W - m - 2 * fs
    fig = page.figure(parts, cam, look, (m + 7 * fs, m + 4.5 * fs, right - 5 * fs,
                                         H - m - 6.5 * fs))
    bounds = (m + 2 * fs, m + 4 * fs, right, H - m - 2 * fs)
    items = number_items(parts, letters=sh.text == "letters", each=sh.text == "numbers")
    callouts(page, fig, items, "balloon", fs, gap=2.5 * fs, bounds=bounds,
             line_w=max(1, W // 900))
    if sh.text == "bom":
        page.text((W * 0.71, m + 5 * fs), "BILL OF MATERIALS", fs, "bold")
        table(page, W * 0.71, m + 6.6 * fs, ["ITEM", "PART NAME", "QTY"], part_list_rows(parts),
              [4 * fs, 10 * fs, 4 * fs], fs * 0.85, line_w=max(1, W // 1200))
    elif sh.text == "letters":
        y = H - m - 6 * fs - 1.6 * fs * len(groups(parts))
        page.text((W - m - 16 * fs, y - 1.8 * fs), "KEY", fs, "bold")
        for i, (n, _c, ks) in enumerate(groups(parts)):
            qty = f"  x{len(ks)}" if len(ks) > 1 else ""
            page.text((W - m - 16 * fs, y + i * 1.6 * fs), f"{chr(65 + i)}   {title_case(n)}{qty}",
                      fs * 0.9)
    elif sh.text == "legend":
        page.text((m + 2.5 * fs, H - m - 2.5 * fs), legend_text(parts), fs, "sans", anchor="lm")
    title_block(page, W - m - 8, H - m - 8, sh.title, rng, fs * 0.75)
    return page.img, f"isometric exploded view, {word} explode, numbered balloons"


STEP_VERBS = ["Remove", "Lift off", "Take out", "Pull out", "Detach"]


def manual_page(prod: Product, parts: list[Part], rng, pw: int, ph: int, cam: Camera,
                look: Look, paper=(250, 249, 245)) -> Page:
    """A printed manual page: heading, numbered steps naming the parts, figure, legend."""
    page = Page(pw, ph, paper)
    fs = pw / 46
    m = pw * 0.08
    page.text((m, m), f"{rng.integers(2, 9)}  Disassembly", fs * 1.6, "bold")
    page.draw.line([(m, m + 2.4 * fs), (pw - m, m + 2.4 * fs)], fill=(40, 40, 40), width=2)
    y = m + 3.4 * fs
    for i, (n, _c, ks) in enumerate(groups(parts), start=1):
        what = f"the {n}s" if len(ks) > 1 else f"the {n}"
        page.text((m, y), f"{i}. {choose(rng, STEP_VERBS)} {what} ({i}).", fs * 0.95, "serif",
                  (40, 40, 40))
        y += fs * 1.45
    fig_top = y + fs
    fig = page.figure(parts, cam, look, (m + 3 * fs, fig_top, pw - m - 3 * fs, ph - m - 5 * fs))
    callouts(page, fig, number_items(parts), "balloon", fs * 0.9, gap=2 * fs,
             bounds=(m - fs, fig_top, pw - m + fs, ph - m - 4 * fs), line_w=2)
    page.text((m, ph - m - 2.5 * fs), legend_text(parts), fs * 0.95, "sans", anchor="lm")
    page.text((pw / 2, ph - m * 0.6), str(rng.integers(8, 60)), fs * 0.9, "sans", (90, 90, 90),
              "mm")
    return page


def desk_texture(w: int, h: int, rng) -> np.ndarray:
    """A dark table top: wood grain or a speckled desk."""
    if rng.random() < 0.5:
        base = np.array(choose(rng, [(92, 62, 40), (70, 50, 36), (110, 78, 52)]), np.float32)
        yy = np.arange(h, dtype=np.float32)[:, None]
        xx = np.arange(w, dtype=np.float32)[None, :]
        grain = np.sin(yy / h * rng.uniform(40, 70) + np.sin(xx / w * 6) * 3) * 0.08
        streak = cv2.GaussianBlur(rng.normal(0, 1, (h, w // 8 + 1)).astype(np.float32), (0, 0), 2)
        streak = cv2.resize(streak, (w, h))[:, :, None] * 0.06
        img = base * (1 + grain[..., None] + streak)
    else:
        base = np.array(choose(rng, [(58, 60, 64), (40, 42, 46), (84, 82, 78)]), np.float32)
        img = base + rng.normal(0, 6, (h, w, 1)).astype(np.float32)
        img = np.broadcast_to(img, (h, w, 3)).copy()
    return img


def photograph(page_img: Image.Image, W: int, H: int, rng) -> np.ndarray:
    """A phone photo of a printed page: perspective on a desk, shadow, uneven light, blur."""
    src = np.asarray(page_img).astype(np.float32)
    ph, pw = src.shape[:2]
    desk = desk_texture(W, H, rng)
    s = min(W * 0.8 / pw, H * 0.84 / ph)
    cx, cy = W / 2 + rng.uniform(-0.03, 0.03) * W, H / 2 + rng.uniform(-0.02, 0.02) * H
    hw, hh = pw * s / 2, ph * s / 2
    j = lambda a: rng.uniform(-a, a) * W  # noqa: E731
    top_in = rng.uniform(0.03, 0.07) * W
    dst = np.float32([[cx - hw + top_in + j(0.01), cy - hh + j(0.01)],
                      [cx + hw - top_in + j(0.01), cy - hh + j(0.01)],
                      [cx + hw + j(0.008), cy + hh + j(0.01)],
                      [cx - hw + j(0.008), cy + hh + j(0.01)]])
    turn = math.radians(rng.uniform(-4, 4))
    rm = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]])
    dst = ((dst - (cx, cy)) @ rm.T + (cx, cy)).astype(np.float32)
    m = cv2.getPerspectiveTransform(np.float32([[0, 0], [pw, 0], [pw, ph], [0, ph]]), dst)
    warped = cv2.warpPerspective(src, m, (W, H), flags=cv2.INTER_AREA)
    mask = cv2.warpPerspective(np.ones((ph, pw), np.float32), m, (W, H), flags=cv2.INTER_LINEAR)
    shadow = cv2.GaussianBlur(np.roll(mask, (int(W * 0.008), int(W * 0.01)), (0, 1)), (0, 0),
                              W * 0.01)
    desk *= (1 - 0.45 * shadow)[..., None]
    out = desk * (1 - mask[..., None]) + warped * mask[..., None]
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    lx, ly = rng.uniform(0.2, 0.8) * W, rng.uniform(0.1, 0.5) * H
    d = np.sqrt((xx - lx) ** 2 + (yy - ly) ** 2) / math.hypot(W, H)
    light = 1.08 - 0.55 * d ** 1.5
    tint = np.array([1.0, rng.uniform(0.97, 1.0), rng.uniform(0.88, 0.96)], np.float32)
    out = out * light[..., None] * tint
    out = cv2.GaussianBlur(out, (0, 0), max(0.6, W / 1800))
    out += rng.normal(0, 3.0, out.shape).astype(np.float32)
    return np.clip(out, 0, 255).astype(np.uint8)


def draw_photo(prod: Product, rng, sh: Sheet):
    """A phone photo of a printed manual page."""
    H = sh.size
    W = int(H * 0.75)
    pw = int(W * 0.78)
    ph = int(pw * 1.414)
    parts, word = exploded(prod, sh, rng)
    look = Look(line_px=max(1.6, pw / 600), crease_px=max(1.0, pw / 1000))
    page = manual_page(prod, parts, rng, pw, ph, camera(sh, rng), look)
    return Image.fromarray(photograph(page.img, W, H, rng)), \
        f"phone photo of a printed manual page, {word} explode"


def draw_service(prod: Product, rng, sh: Sheet):
    """A service-manual page: gradient background, header band, labels on leader lines."""
    W = sh.size
    H = int(W * rng.uniform(1.15, 1.3))
    band = np.array(choose(rng, [(24, 52, 96), (120, 24, 30), (18, 84, 90), (40, 40, 46)]))
    bg = gradient(W, H, (246, 248, 252), choose(rng, [(206, 216, 232), (220, 222, 214),
                                                      (214, 226, 230)]))
    page = Page(W, H)
    page.set_array(bg)
    fs = W / 52
    bh = fs * 3.4
    page.draw.rectangle([0, 0, W, bh], fill=tuple(int(c) for c in band))
    page.text((fs * 1.5, bh / 2), "SERVICE MANUAL", fs * 1.3, "bold", (255, 255, 255), "lm")
    page.text((W - fs * 1.5, bh / 2), f"{prod.kind.upper()}  {sh.title.split()[-1]}", fs,
              "sans", (230, 236, 245), "rm")
    page.draw.rectangle([0, bh, W, bh + fs * 0.35], fill=(205, 160, 40))
    sec = rng.integers(3, 9)
    page.text((fs * 1.5, bh + 2.2 * fs), f"{sec}-2  Exploded view and parts identification",
              fs * 1.15, "bold", tuple(int(c) for c in band))
    parts, word = exploded(prod, sh, rng)
    look = Look(line_px=max(1.6, W / 750), crease_px=max(1.0, W / 1300))
    fig = page.figure(parts, camera(sh, rng), look, (fs * 9, bh + 4 * fs, W - fs * 9,
                                                     H - 9 * fs))
    items = []
    for n, _c, ks in groups(parts):
        items.append((ks[0], f"{title_case(n)}" + (f" x{len(ks)}" if len(ks) > 1 else "")))
    callouts(page, fig, items, "box" if rng.random() < 0.5 else "text", fs * 0.95,
             gap=2.5 * fs, bounds=(fs, bh + 4 * fs, W - fs, H - 8 * fs),
             line_w=max(1, W // 1000))
    y = H - 7.2 * fs
    page.draw.rectangle([fs * 1.5, y, W - fs * 1.5, y + 3.4 * fs], outline=(180, 120, 20),
                        fill=(255, 246, 222), width=2)
    page.text((fs * 2.3, y + 1.7 * fs), "CAUTION: Disconnect power before disassembly. "
              "Keep screws sorted by location.", fs * 0.85, "sans", (90, 60, 10), "lm")
    page.draw.rectangle([0, H - 2.4 * fs, W, H], fill=tuple(int(c) for c in band))
    page.text((W / 2, H - 1.2 * fs), f"{sec}-{rng.integers(2, 9)}", fs * 0.9, "sans",
              (255, 255, 255), "mm")
    return page.img, f"service manual page, {word} explode, text labels on leader lines"


def draw_line_art(prod: Product, rng, sh: Sheet):
    """Black line art on white; colours only in the parts list (ITEM / NAME / QTY / COLOUR)."""
    W = sh.size
    H = int(W * rng.uniform(0.66, 0.74))
    page = Page(W, H)
    m, fs = W * 0.025, W / 75
    frame_border(page, m, w=max(2, W // 800))
    page.text((m + 2.5 * fs, m + 2.2 * fs), sh.title, fs * 1.4, "bold")
    parts, word = exploded(prod, sh, rng)
    look = Look(fill="white", line_rgb=(0, 0, 0), line_px=max(1.6, W / 900),
                crease_px=max(1.2, W / 1400))
    right = W * 0.64
    fig = page.figure(parts, camera(sh, rng), look, (m + 6 * fs, m + 4.5 * fs, right - 4 * fs,
                                                     H - m - 3 * fs))
    callouts(page, fig, number_items(parts), "balloon", fs, gap=2.5 * fs,
             bounds=(m + 2 * fs, m + 4 * fs, right, H - m - 2 * fs), line_w=max(1, W // 1000))
    x = W * 0.66
    page.text((x, m + 6 * fs), "PARTS LIST", fs * 1.1, "bold")
    table(page, x, m + 7.8 * fs, ["ITEM", "NAME", "QTY", "COLOUR"],
          [[a, b.upper(), c, d.upper()] for a, b, c, d in part_list_rows(parts, colour=True)],
          [3.6 * fs, 8.5 * fs, 3.4 * fs, 6.4 * fs], fs * 0.85, head_fill=None,
          line_w=max(1, W // 1300))
    return page.img, f"black line art without fills, {word} explode, parts list with colours"


def draw_toy(prod: Product, rng, sh: Sheet):
    """A toy-instruction page: step number, a parts box of thumbnails with counts, big figure."""
    W = sh.size
    H = int(W * rng.uniform(0.68, 0.75))
    paper = choose(rng, [(255, 252, 238), (236, 244, 252), (250, 246, 250)])
    page = Page(W, H, paper)
    fs = W / 60
    r = fs * 2.4
    page.draw.ellipse([fs * 1.5, fs * 1.5, fs * 1.5 + 2 * r, fs * 1.5 + 2 * r],
                      fill=choose(rng, [(230, 60, 50), (40, 110, 210), (250, 170, 20)]))
    page.text((fs * 1.5 + r, fs * 1.5 + r), str(rng.integers(1, 9)), fs * 2.6, "bold",
              (255, 255, 255), "mm")
    parts, word = exploded(prod, sh, rng)
    grp = groups(parts)
    cam = camera(sh, rng)
    look = Look(line_px=max(2.5, W / 450), crease_px=max(1.5, W / 900), line_rgb=(30, 30, 30))
    # the parts box: thumbnails of each kind of part with a count (not parts of the figure)
    left = rng.random() < 0.5
    bw = W * 0.26
    bx0 = fs * 1.5 if left else W - bw - fs * 1.5
    by0 = fs * 8
    cell_h = min((H - by0 - 2 * fs) / len(grp), bw * 0.55)
    bh = cell_h * len(grp) + fs
    page.draw.rounded_rectangle([bx0, by0, bx0 + bw, by0 + bh], radius=fs, fill=(255, 255, 255),
                                outline=(60, 60, 60), width=max(2, W // 500))
    for i, (_n, _c, ks) in enumerate(grp):
        y0 = by0 + fs / 2 + i * cell_h
        cell = (int(bx0 + bw * 0.34), int(y0 + 4), int(bx0 + bw - fs), int(y0 + cell_h - 4))
        arr = np.asarray(page.img)[cell[1]:cell[3], cell[0]:cell[2]].copy()
        thumb = render([parts[ks[0]]], Camera(cam.azim, cam.elev), arr,
                       Look(line_px=2, crease_px=1.2, margin=0.12))
        page.img.paste(Image.fromarray(thumb.img), cell[:2])
        page.text((bx0 + bw * 0.17, y0 + cell_h / 2), f"{len(ks)}x", fs * 1.5, "bold",
                  (30, 30, 30), "mm")
    fx0, fx1 = (bx0 + bw + fs * 2, W - fs * 2) if left else (fs * 2, bx0 - fs * 2)
    fig = page.figure(parts, cam, look, (fx0, fs * 2, fx1, H - fs * 2))
    if sh.text == "arrows":
        _explode_arrows(page, fig, parts, fs)
    return page.img, f"toy instruction page with a parts box inset, {word} explode"


def _explode_arrows(page: Page, fig: Figure, parts: list[Part], fs: float) -> None:
    """Small arrows beside the figure showing which way the parts come off."""
    tops = [p for p in parts if p.level == max(q.level for q in parts)]
    pts = np.concatenate([p.points() for p in tops])
    c = (pts.min(0) + pts.max(0)) / 2
    a = np.array(fig.page_point(c + (0, 0, 0)))
    b = np.array(fig.page_point(c + np.array([0, 0, 1.0]) * 60))
    d = b - a
    if np.linalg.norm(d) < 1:
        return
    d = d / np.linalg.norm(d)
    x0, y0, x1, y1 = fig.page_bbox()
    start = np.array([x1 + fs * 1.5, (y0 + y1) / 2 + fs * 3])
    end = start + d * fs * 6
    page.draw.line([tuple(start), tuple(end)], fill=(40, 40, 40), width=int(fs * 0.5))
    nrm = np.array([-d[1], d[0]])
    tip = end + d * fs * 1.6
    page.draw.polygon([tuple(tip), tuple(end + nrm * fs), tuple(end - nrm * fs)],
                      fill=(40, 40, 40))


def draw_plain(prod: Product, rng, sh: Sheet):
    """A plain manual figure (sideways explodes, cylinder products, drawers pulled forward):
    optional heading and labels; `sh.text` none|labels|letters|legend."""
    W = sh.size
    aspect = {"side_explode": rng.uniform(0.5, 0.6), "cylinders": rng.uniform(0.72, 0.8),
              "drawer_forward": rng.uniform(0.78, 0.9)}.get(sh.style, 0.7)
    if sh.style == "cylinders" and sh.explode == "vertical":
        aspect = rng.uniform(1.25, 1.4)
    H = int(W * aspect) if aspect < 1 else W
    if aspect > 1:
        W = int(W / aspect)
    paper = choose(rng, [(255, 255, 255), (248, 248, 246), (244, 246, 248)])
    page = Page(W, H, paper)
    fs = max(W, H) / 70
    parts, word = exploded(prod, sh, rng)
    look = Look(line_px=max(1.6, max(W, H) / 800), crease_px=max(1.0, max(W, H) / 1400),
                light_spin=rng.uniform(-20, 20))
    top = fs * 4 if sh.text != "none" else fs
    side = fs * 9 if sh.text in ("labels", "letters") else fs * 2
    bottom = fs * 4 if sh.text in ("legend", "letters") else fs
    if sh.text != "none":
        page.text((fs * 1.5, fs * 1.8), sh.title, fs * 1.2, "bold", (30, 30, 30), "lm")
        page.draw.line([(fs * 1.5, fs * 3), (W - fs * 1.5, fs * 3)], fill=(60, 60, 60), width=2)
    fig = page.figure(parts, camera(sh, rng), look, (side, top, W - side, H - bottom))
    bounds = (fs, top, W - fs, H - bottom)
    if sh.text == "labels":
        items = []
        for n, _c, ks in groups(parts):
            items += [(k, title_case(n)) for k in ks[:1]]
        callouts(page, fig, items, "text", fs * 0.9, gap=2 * fs, bounds=bounds,
                 line_w=max(1, W // 1100))
    elif sh.text in ("letters", "legend"):
        callouts(page, fig, number_items(parts, letters=sh.text == "letters"), "balloon",
                 fs * 0.85, gap=2 * fs, bounds=bounds, line_w=max(1, W // 1100))
        if sh.text == "legend":
            line = legend_text(parts, "x")
        else:
            line = "   ".join(f"{chr(65 + i)} = {title_case(n)}" + (f" ({len(ks)})" if len(ks) > 1
                                                                     else "")
                              for i, (n, _c, ks) in enumerate(groups(parts)))
        page.text((fs * 1.5, H - fs * 2), line, fs * 0.95, "sans", (30, 30, 30), "lm")
    what = {"side_explode": "sideways exploded view", "cylinders": "exploded view of cylinders",
            "drawer_forward": "exploded view"}.get(sh.style, "exploded view")
    return page.img, f"{what}, {word} explode" + (", no text" if sh.text == "none" else "")


def draw_blueprint(prod: Product, rng, sh: Sheet):
    """A dark blueprint: blue ground, grid, light translucent parts; colours in a FINISH key."""
    W = sh.size
    H = int(W * rng.uniform(0.66, 0.74))
    ground = np.array(choose(rng, [(18, 46, 104), (14, 36, 84), (22, 54, 118)]), np.float32)
    arr = np.broadcast_to(ground, (H, W, 3)).copy()
    step = int(W / 48)
    arr[::step, :] = ground * 0.6 + 255 * 0.12
    arr[:, ::step] = ground * 0.6 + 255 * 0.12
    page = Page(W, H)
    page.set_array(arr)
    ink = (226, 236, 255)
    m, fs = W * 0.02, W / 72
    frame_border(page, m, ink=ink, w=max(2, W // 800))
    page.text((m + 2.5 * fs, m + 2.2 * fs), sh.title.upper(), fs * 1.3, "mono", ink)
    parts, word = exploded(prod, sh, rng)
    look = Look(fill="xray", line_rgb=ink, hidden_rgb=(96, 134, 196), line_px=max(1.5, W / 900),
                crease_px=max(1.0, W / 1800), xray_alpha=0.2)
    right = W * 0.66 if sh.text == "table" else W - m - 3 * fs
    fig = page.figure(parts, camera(sh, rng), look, (m + 8 * fs, m + 4.5 * fs, right - 6 * fs,
                                                     H - m - 4 * fs))
    bounds = (m + 2 * fs, m + 4 * fs, right, H - m - 2 * fs)
    paper = tuple(int(c) for c in ground)
    if sh.text == "table":
        callouts(page, fig, number_items(parts), "balloon", fs, gap=2.5 * fs, bounds=bounds,
                 ink=ink, paper=paper, font_kind="mono", line_w=max(1, W // 1100))
        table(page, W * 0.68, m + 6 * fs, ["NO", "DESCRIPTION", "QTY", "FINISH"],
              [[a, b.upper(), c, d.upper()] for a, b, c, d in part_list_rows(parts, True)],
              [3 * fs, 8 * fs, 3.2 * fs, 5.6 * fs], fs * 0.8, ink=ink, head_fill=None,
              line_w=1, kind="mono")
    else:
        items = [(ks[0], f"{title_case(n).upper()} - {c.upper()}" + (f" x{len(ks)}"
                                                                    if len(ks) > 1 else ""))
                 for n, c, ks in groups(parts)]
        callouts(page, fig, items, "text", fs * 0.85, gap=2.5 * fs, bounds=bounds, ink=ink,
                 paper=paper, font_kind="mono", line_w=max(1, W // 1100))
    title_block(page, W - m - 8, H - m - 8, sh.title, rng, fs * 0.7, ink=ink)
    return page.img, f"dark blueprint, translucent fills, {word} explode"


def icon(page: Page, x: float, y: float, s: float, rng, theme_dark: bool) -> None:
    """A small toolbar icon: a simple glyph (cube, cylinder, sketch, hole, arrow)."""
    fg = (205, 210, 220) if theme_dark else (70, 78, 92)
    acc = choose(rng, [(70, 130, 210), (220, 150, 40), (90, 170, 90), (200, 70, 70)])
    kind = rng.integers(0, 6)
    d = page.draw
    if kind == 0:
        d.rectangle([x + s * 0.2, y + s * 0.3, x + s * 0.7, y + s * 0.8], outline=fg, width=2)
        d.line([(x + s * 0.2, y + s * 0.3), (x + s * 0.4, y + s * 0.15),
                (x + s * 0.9, y + s * 0.15), (x + s * 0.7, y + s * 0.3)], fill=fg, width=2)
    elif kind == 1:
        d.ellipse([x + s * 0.2, y + s * 0.15, x + s * 0.8, y + s * 0.4], outline=acc, width=2)
        d.line([(x + s * 0.2, y + s * 0.28), (x + s * 0.2, y + s * 0.8)], fill=acc, width=2)
        d.line([(x + s * 0.8, y + s * 0.28), (x + s * 0.8, y + s * 0.8)], fill=acc, width=2)
    elif kind == 2:
        d.line([(x + s * 0.15, y + s * 0.8), (x + s * 0.5, y + s * 0.2),
                (x + s * 0.85, y + s * 0.8), (x + s * 0.15, y + s * 0.8)], fill=fg, width=2)
    elif kind == 3:
        d.ellipse([x + s * 0.25, y + s * 0.25, x + s * 0.75, y + s * 0.75], outline=fg, width=2)
        d.ellipse([x + s * 0.42, y + s * 0.42, x + s * 0.58, y + s * 0.58], fill=acc)
    elif kind == 4:
        d.line([(x + s * 0.2, y + s * 0.5), (x + s * 0.8, y + s * 0.5)], fill=acc, width=3)
        d.polygon([(x + s * 0.8, y + s * 0.3), (x + s * 0.95, y + s * 0.5),
                   (x + s * 0.8, y + s * 0.7)], fill=acc)
    else:
        d.rectangle([x + s * 0.2, y + s * 0.2, x + s * 0.8, y + s * 0.8], outline=fg, width=1)
        d.line([(x + s * 0.2, y + s * 0.8), (x + s * 0.8, y + s * 0.2)], fill=fg, width=2)


def view_cube(page: Page, cx: float, cy: float, size: float, cam: Camera, dark: bool) -> None:
    """A navigation cube in the corner of the viewport (not a part)."""
    c = Camera(cam.azim, cam.elev)
    faces = [((0, 0, 1), "TOP"), ((1, 0, 0), "FRONT"), ((0, 1, 0), "RIGHT"),
             ((-1, 0, 0), "BACK"), ((0, -1, 0), "LEFT")]
    base = np.array([225, 228, 234]) if not dark else np.array([120, 126, 138])
    for n, label in faces:
        n = np.array(n, float)
        if n @ c.to_cam <= 0:
            continue
        u = np.array([0, 0, 1.0]) if abs(n[2]) < 0.5 else np.array([1.0, 0, 0])
        v = np.cross(n, u)
        corners = [n + a * u + b * v for a, b in ((-1, -1), (-1, 1), (1, 1), (1, -1))]
        xy, _ = c.project(np.array(corners))
        pts = [(cx + px * size / 2, cy + py * size / 2) for px, py in xy]
        shade = 0.8 + 0.2 * float(n @ c.to_cam)
        page.draw.polygon(pts, fill=tuple(int(k * shade) for k in base), outline=(60, 64, 72))
        mx = sum(p[0] for p in pts) / 4
        my = sum(p[1] for p in pts) / 4
        page.text((mx, my), label, size * 0.17, "condb", (40, 44, 52), "mm")


def tree_rows(parts: list[Part], prod: Product, sub: bool) -> list[tuple[int, str, int | None]]:
    """Model-tree rows (indent, text, part index) with instance numbers like 'Cell<2>'."""
    rows = [(0, f"{prod.kind.replace(' ', '_')}_asm", None)]
    count: dict[str, int] = {}
    split = len(parts) - 2 if sub else None
    for k, p in enumerate(parts):
        if sub and k == 0:
            rows.append((1, "head_subasm", None))
        if sub and k == split:
            rows.append((1, "stand_subasm", None))
        count[p.name] = count.get(p.name, 0) + 1
        rows.append((2 if sub else 1, f"{title_case(p.name)}<{count[p.name]}>", k))
    return rows


def draw_screenshot(prod: Product, rng, sh: Sheet):
    """A CAD program window: toolbar, model tree, perspective viewport with floor, view cube."""
    W = sh.size
    H = int(W * choose(rng, [0.5625, 0.625, 0.6]))
    dark = rng.random() < 0.4
    chrome = (52, 54, 60) if dark else (236, 237, 240)
    panel = (44, 46, 52) if dark else (246, 246, 248)
    txt = (214, 218, 226) if dark else (30, 32, 38)
    page = Page(W, H, chrome)
    fs = max(11, W / 128)
    y = 0
    page.draw.rectangle([0, 0, W, fs * 2], fill=(30, 32, 36) if dark else (214, 218, 226))
    page.text((fs, fs), f"{choose(rng, ['SolidPart', 'FormCAD', 'AsmStudio'])} - "
              f"[{prod.kind.replace(' ', '_')}_asm]", fs, "sans", txt, "lm")
    y = fs * 2
    menu = ["File", "Edit", "View", "Insert", "Assembly", "Tools", "Window", "Help"]
    x = fs
    for w_ in menu:
        page.text((x, y + fs * 0.9), w_, fs * 0.9, "sans", txt, "lm")
        x += page.text_w(w_, fs * 0.9) + fs * 1.4
    y += fs * 1.8
    ic = fs * 2.2
    page.draw.line([(0, y), (W, y)], fill=(90, 92, 98) if dark else (200, 202, 208))
    x = fs
    for i in range(int(W / (ic * 1.15)) - 8):
        icon(page, x, y + fs * 0.3, ic, rng, dark)
        x += ic * (1.15 if i % 6 else 1.6)
    y += ic + fs * 0.6
    status_h = fs * 1.8
    tree_w = W * rng.uniform(0.17, 0.21)
    page.draw.rectangle([0, y, tree_w, H - status_h], fill=panel)
    vx0, vy0, vx1, vy1 = int(tree_w + 4), int(y), W, int(H - status_h)
    top_c, bot_c = choose(rng, [((66, 76, 98), (176, 188, 206)),
                                ((214, 218, 226), (250, 250, 252)),
                                ((120, 134, 160), (226, 232, 240)),
                                ((40, 44, 52), (112, 118, 130))])
    page.img.paste(Image.fromarray(gradient(vx1 - vx0, vy1 - vy0, top_c, bot_c).astype(np.uint8)),
                   (vx0, vy0))
    if sh.text == "sub":
        parts, word = _two_subassemblies(prod, sh, rng), "two sub-assemblies side by side"
    else:
        parts, word = exploded(prod, sh, rng)
    cam = camera(sh, rng, persp=rng.uniform(3.2, 4.5))
    look = Look(line_rgb=(28, 30, 34), line_px=max(1.2, W / 1500), crease_px=max(1.0, W / 1800),
                crease_rgb=(255, 255, 255), crease_alpha=0.55, floor=True, shadow=0.32,
                grid_rgb=tuple(int(c * 0.75) for c in bot_c), margin=0.1,
                light_spin=rng.uniform(-15, 15))
    fig = page.figure(parts, cam, look, (vx0, vy0, vx1, vy1))
    sel = int(rng.integers(0, len(parts)))
    sel_rgb = choose(rng, [(40, 140, 255), (255, 140, 20)])
    m = (fig.pid == sel).astype(np.uint8)
    ring = cv2.dilate(m, np.ones((5, 5), np.uint8)) - cv2.dilate(m, np.ones((2, 2), np.uint8))
    arr = np.asarray(page.img).copy()
    sub = arr[vy0:vy1, vx0:vx1]
    sub[ring.astype(bool)] = sel_rgb
    page.set_array(arr)
    view_cube(page, vx1 - fs * 6, vy0 + fs * 6, fs * 6, cam, dark)
    ox, oy = vx0 + fs * 4, vy1 - fs * 4
    for vec, col, lab in (((1, 0, 0), (220, 60, 60), "X"), ((0, 1, 0), (60, 180, 80), "Y"),
                          ((0, 0, 1), (60, 110, 230), "Z")):
        xy, _ = Camera(cam.azim, cam.elev).project(np.array([vec], float))
        ex, ey = ox + xy[0, 0] * fs * 2.6, oy + xy[0, 1] * fs * 2.6
        page.draw.line([(ox, oy), (ex, ey)], fill=col, width=2)
        page.text((ex, ey), lab, fs * 0.8, "bold", col, "mm")
    # model tree
    ty = y + fs * 0.8
    page.text((fs, ty), "Model Tree", fs, "bold", txt, "lm")
    ty += fs * 1.8
    for indent, label, k in tree_rows(parts, prod, sh.text == "sub"):
        if k == sel:
            page.draw.rectangle([2, ty - fs * 0.8, tree_w - 2, ty + fs * 0.8],
                                fill=(60, 100, 160) if dark else (200, 222, 250))
        ix = fs + indent * fs * 1.3
        glyph = (150, 156, 168) if k is None else tuple(int(c) for c in (120, 126, 138))
        page.draw.rectangle([ix, ty - fs * 0.45, ix + fs * 0.9, ty + fs * 0.45], outline=glyph,
                            width=1)
        page.text((ix + fs * 1.4, ty), label, fs * 0.9, "sans", txt, "lm")
        ty += fs * 1.7
    page.draw.rectangle([0, H - status_h, W, H], fill=(34, 36, 40) if dark else (222, 224, 230))
    page.text((fs, H - status_h / 2), f"Ready   |   {len(parts)} components   |   Units: mm   "
              f"|   Exploded view 1", fs * 0.85, "sans", txt, "lm")
    page.text((W - fs, H - status_h / 2), f"X {rng.uniform(-200, 200):.2f}  "
              f"Y {rng.uniform(-200, 200):.2f}  Z {rng.uniform(0, 200):.2f}", fs * 0.85, "mono",
              txt, "rm")
    return page.img, f"CAD program screenshot, perspective viewport, {word} explode"


def _two_subassemblies(prod: Product, sh: Sheet, rng) -> list[Part]:
    """The head exploded along its axis, and the last two parts (stand, base) exploded
    vertically as a second group standing beside it."""
    head_prod = Product(prod.kind, prod.task, prod.parts[:-2], prod.axis, prod.gap)
    head, _ = exploded(head_prod, sh, rng)
    stand = explode(prod.parts[-2:], (0, 0, 1), prod.gap * 1.5)
    hp = np.concatenate([p.points() for p in head])
    sp = np.concatenate([p.points() for p in stand])
    shift = (hp[:, 0].max() - sp[:, 0].min() + 90, hp[:, 1].mean() - sp[:, 1].mean(),
             hp[:, 2].min() - sp[:, 2].min())
    return head + transform(stand, None, shift)


# ----------------------------------------------------------------------------------------------
# The set.


def code(rng, prefix: str) -> str:
    """A model code such as 'BP-4120'."""
    return f"{prefix}-{rng.integers(100, 999)}{choose(rng, ['', 'A', 'S', 'X'])}"


SIDE = AXIS_ROT["x"] @ rot((0, 0, 1), 90)   # long side vertical, layers stacked along x


def sheets() -> list[Sheet]:
    """Every sheet of the set, in order."""
    def n(lo, hi):
        return lambda rng: int(rng.integers(lo, hi + 1))

    def pack(cells, **kw):
        return lambda rng: battery_pack(rng, cells(rng), **kw)

    return [
        # 1. isometric CAD renders with balloons
        Sheet("s01_iso_pack", "iso_cad", pack(n(3, 5), board=True), draw_iso, 2400, "bom"),
        Sheet("s02_iso_toolbox", "iso_cad", toolbox, draw_iso, 1600, "numbers"),
        Sheet("s03_iso_pack", "iso_cad", pack(n(2, 3)), draw_iso, 1200, "letters"),
        Sheet("s04_iso_table", "iso_cad", furniture, draw_iso, 3200, "legend", jpeg=True),
        Sheet("s05_iso_pack", "iso_cad", pack(n(5, 6), cylinders=True), draw_iso, 1800,
              "numbers"),
        # 2a. phone photos of printed pages
        Sheet("s06_photo_laptop", "photo_page", laptop, draw_photo, 2400, jpeg=True, azim=-58,
              elev=30),
        Sheet("s07_photo_pack", "photo_page", pack(n(3, 5)), draw_photo, 3000, jpeg=True,
              azim=40),
        # 2b. service-manual pages
        Sheet("s08_service_ptbattery", "service_manual", lambda rng: power_tool_battery(
            rng, int(rng.integers(4, 6))), draw_service, 1700, azim=38, elev=30),
        Sheet("s09_service_router", "service_manual", lambda rng: router(
            rng, int(rng.integers(2, 4))), draw_service, 2200, azim=-50, elev=30),
        # 2c. line art, colours only in the parts list
        Sheet("s10_lineart_gearbox", "line_art", lambda rng: gearbox(rng, 2), draw_line_art,
              1800, azim=-55, elev=34),
        Sheet("s11_lineart_car", "line_art", toy_car, draw_line_art, 2600, azim=-35, elev=38),
        # 2d. toy instructions with a parts box
        Sheet("s12_toy_car", "toy_parts_box", toy_car, draw_toy, 1600, azim=-35,
              elev=40),
        Sheet("s13_toy_stool", "toy_parts_box", lambda rng: furniture(rng, round_top=True),
              draw_toy, 2000, jpeg=True, azim=30, elev=26),
        # 2e. sideways explodes
        Sheet("s14_side_pack", "side_explode", pack(lambda rng: 8, rows=2), draw_plain, 2000,
              "none", explode="sideways", pre=rot((0, 0, 1), 90), azim=-62, elev=24, gap=2.2),
        Sheet("s15_side_phone", "side_explode", phone, draw_plain, 1400, "labels",
              explode="sideways", pre=rot((0, 0, 1), 90), azim=-48, elev=18, gap=3.0),
        # 2f. cylinders
        Sheet("s16_cyl_battery", "cylinders", lambda rng: cyl_battery(rng, int(rng.integers(2, 4))),
              draw_plain, 1500, "legend", azim=30, elev=24),
        Sheet("s17_cyl_motor", "cylinders", motor, draw_plain, 1100, "none", explode="natural",
              azim=-66, elev=22),
        # 2g. dark blueprints
        Sheet("s18_blueprint_fan", "blueprint", fan_unit, draw_blueprint, 2400, "table",
              explode="natural", azim=-24, elev=20),
        Sheet("s19_blueprint_gearbox", "blueprint", lambda rng: gearbox(rng, 3), draw_blueprint,
              1800, "labels", jpeg=True, azim=-50, elev=34),
        # 2h. drawers pulled toward the viewer
        Sheet("s20_drawers", "drawer_forward", lambda rng: drawer_cabinet(rng, 3), draw_plain,
              1500, "letters", explode="forward", azim=-58, elev=26),
        Sheet("s21_drawers_top", "drawer_forward", lambda rng: drawer_cabinet(rng, 4, top=True),
              draw_plain, 900, "none", explode="forward", azim=-62, elev=24),
        # 3. CAD program screenshots
        Sheet("s22_cad_gearbox", "cad_screenshot", lambda rng: gearbox(rng, 3), draw_screenshot,
              1920, azim=-52, elev=30),
        Sheet("s23_cad_fan_tilted", "cad_screenshot", fan_unit, draw_screenshot, 2560,
              explode="tilted", azim=-28, elev=18),
        Sheet("s24_cad_pack_tilted", "cad_screenshot", pack(n(4, 6)), draw_screenshot, 1600,
              explode="tilted", jpeg=True, azim=-60, elev=26),
        Sheet("s25_cad_router_side", "cad_screenshot", lambda rng: router(rng, 2),
              draw_screenshot, 2200, explode="sideways", azim=-64, elev=22),
        Sheet("s26_cad_deskfan", "cad_screenshot", desk_fan, draw_screenshot, 1366, "sub",
              explode="natural", azim=-56, elev=22),
    ]


PREFIX = {"battery pack": "BP", "power tool battery": "PTB", "laptop": "NB", "phone": "SP",
          "router": "WR", "toy car": "TC", "drawer cabinet": "DC", "gearbox": "GB",
          "toolbox": "TB", "table": "T", "stool": "ST", "fan unit": "FU", "desk fan": "DF",
          "cylindrical battery": "CB", "motor": "M"}


def make(sh: Sheet, seed: int, index: int, out: Path) -> dict:
    """Draw one sheet and write its image and truth JSON; return the truth."""
    rng = np.random.default_rng([seed, index])
    prod = sh.build(rng)
    sh.title = sh.title or f"{title_case(prod.kind)} {code(rng, PREFIX[prod.kind])}"
    img, view = sh.draw(prod, rng, sh)
    ext = ".jpg" if sh.jpeg else ".png"
    path = out / (sh.stem + ext)
    if sh.jpeg:
        img.save(path, quality=int(rng.integers(78, 90)))
    else:
        img.save(path, optimize=True)
    truth = {"title": sh.title, "task": prod.task, "view": view, "style": sh.style,
             "components": [p.name for p in prod.parts], "colors": [p.color for p in prod.parts]}
    assert all(c in PAINT for c in truth["colors"])
    body = ",\n".join(f"  {json.dumps(k)}: {json.dumps(v)}" for k, v in truth.items())
    (out / (sh.stem + ".json")).write_text("{\n" + body + "\n}\n")
    return truth


def main(argv: list[str] | None = None) -> None:
    """Write the set."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default=str(Path(__file__).resolve().parent))
    ap.add_argument("--seed", type=int, default=4)
    ap.add_argument("--only", default="", help="comma-separated stems to (re)draw")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    only = {s for s in args.only.split(",") if s}
    for i, sh in enumerate(sheets()):
        if only and sh.stem not in only:
            continue
        truth = make(sh, args.seed, i, out)
        print(f"{sh.stem:28s} {sh.style:15s} {len(truth['components']):2d} parts")


if __name__ == "__main__":
    main()
