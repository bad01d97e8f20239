"""Tuning-set generator of exploded-view drawings for the CAD drawing decoder.

This is the set the decoder is tuned on. It was written separately from the decoder
(app/llm/symbolic/) and from the held-out generator (tests/cad_style4/), neither of which was
read while writing it; only the rubric (app/sim/cad_eval.py) and the colour vocabulary
(app/vision/colors.py) were.

Each sheet is an exploded view of a random product (battery packs of prismatic or cylindrical
cells, a power bank, a laptop, a phone, a router, a toy car, a drawer cabinet, a gearbox, a
toolbox, a fan unit, a table or stool) drawn by a small renderer of its own: axis-aligned prisms
(boxes, cylinders, gears, fan rotors) projected isometric, dimetric, trimetric, cabinet or
cavalier oblique, orthographic front or side, or in perspective; painter's order from
separating planes; Lambert shading from a random light; outlines of random weight or none.
Styles: manual, lineart (colours only in the parts list), blueprint, paper, photo (a phone
photo of a printed page), cad (a CAD-program screenshot) and toy (an instruction page with a
parts box). Text: none, balloons with a parts list, a legend, labels on leaders, or letter
callouts with a key.

Ground truth (X.json next to X.png / X.jpg):
    {"title", "task", "view", "style", "components", "colors"}
components in disassembly order (first removed first, the base last), one entry per physical
part; colours are canonical names of app.vision.colors and the drawn colour looks like it.
Thumbnails, icons, the view cube, grids, shadows, guide lines and highlights are not parts.

    python tests/cad_tune/generate.py [OUT_DIR] [--seed N] [--count K]
"""

from __future__ import annotations

import argparse
import heapq
import json
import math
import random
import sys
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, ImageDraw, ImageFont

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))
from app.vision.colors import COLOR_RGB, name_of_rgb, nearest_name  # noqa: E402

COLOURS = list(COLOR_RGB)
FONT_DIR = Path("/usr/share/fonts/truetype/dejavu")
FONT_FAMILIES = {
    "sans": ("DejaVuSans.ttf", "DejaVuSans-Bold.ttf"),
    "condensed": ("DejaVuSansCondensed.ttf", "DejaVuSansCondensed-Bold.ttf"),
    "serif": ("DejaVuSerif.ttf", "DejaVuSerif-Bold.ttf"),
    "mono": ("DejaVuSansMono.ttf", "DejaVuSansMono-Bold.ttf"),
}
# Local (a, b, extrusion) -> world axis indices; cyclic so a CCW profile has outward normals.
AXES = {"z": (0, 1, 2), "x": (1, 2, 0), "y": (2, 0, 1)}


# ----------------------------------------------------------------------------- geometry


@dataclass
class Prim:
    """A right prism: a CCW 2D profile extruded along a world axis, centred at `center`."""

    profile: np.ndarray
    axis: str
    center: np.ndarray
    length: float
    smooth: bool = False  # many-sided (a cylinder): outline the silhouette, not every facet
    decor: dict = field(default_factory=dict)  # face key ('+z', '-y') -> [(poly01, shade)]

    def mesh(self) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray, bool]]]:
        ia, ib, ie = AXES[self.axis]
        n = len(self.profile)
        verts = np.zeros((2 * n, 3))
        for half, e in ((0, -self.length / 2), (1, self.length / 2)):
            sl = slice(half * n, (half + 1) * n)
            verts[sl, ia], verts[sl, ib], verts[sl, ie] = self.profile[:, 0], self.profile[:, 1], e
        verts += self.center
        axis_vec = np.eye(3)[ie]
        faces = [(np.arange(n, 2 * n), axis_vec, True), (np.arange(n)[::-1], -axis_vec, True)]
        for i in range(n):
            j = (i + 1) % n
            ea = self.profile[j] - self.profile[i]
            nrm = np.zeros(3)
            nrm[ia], nrm[ib] = ea[1], -ea[0]
            nrm /= np.linalg.norm(nrm) + 1e-12
            faces.append((np.array([i, j, n + j, n + i]), nrm, False))
        return verts, faces


def rect_profile(w: float, d: float) -> np.ndarray:
    a, b = w / 2, d / 2
    return np.array([(-a, -b), (a, -b), (a, b), (-a, b)], float)


def circle_profile(r: float, n: int = 40) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([r * np.cos(t), r * np.sin(t)], 1)


def gear_profile(r: float, teeth: int, depth: float) -> np.ndarray:
    pts = []
    step = 2 * np.pi / teeth
    for k in range(teeth):
        for frac, rad in ((0.0, r - depth), (0.15, r), (0.5, r), (0.65, r - depth)):
            a = k * step + frac * step
            pts.append((rad * math.cos(a), rad * math.sin(a)))
    return np.array(pts)


def rotor_profile(r: float, blades: int) -> np.ndarray:
    hub = 0.28 * r
    pts = []
    for t in np.linspace(0, 2 * np.pi, blades * 14, endpoint=False):
        phase = (t * blades / (2 * np.pi)) % 1.0
        rad = hub + (r - hub) * math.sin(math.pi * phase / 0.7) ** 0.5 if phase < 0.7 else hub
        pts.append((rad * math.cos(t), rad * math.sin(t)))
    return np.array(pts)


def box(c, s, decor=None) -> Prim:
    return Prim(rect_profile(s[0], s[1]), "z", np.array(c, float), s[2], decor=decor or {})


def cyl(c, r, length, axis="z", decor=None) -> Prim:
    return Prim(circle_profile(r), axis, np.array(c, float), length, True, decor or {})


def gear(c, r, length, teeth, depth, axis="z", decor=None) -> Prim:
    return Prim(gear_profile(r, teeth, depth), axis, np.array(c, float), length, False,
                decor or {})


def rotor(c, r, length, blades, axis="z") -> Prim:
    return Prim(rotor_profile(r, blades), axis, np.array(c, float), length)


def rect01(s0, t0, s1, t1) -> np.ndarray:
    return np.array([(s0, t0), (s1, t0), (s1, t1), (s0, t1)], float)


def circle01(cs, ct, r, n=28) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([cs + r * np.cos(t), ct + r * np.sin(t)], 1)


@dataclass
class Part:
    name: str
    colour: str
    prims: list[Prim]
    group: int  # explode layer, 0 = first removed; the largest is the base
    own: tuple | None = None  # (unit vector, gap multiple[, extra]): an explode of its own


# ----------------------------------------------------------------------------- cameras


class Camera:
    """Parallel (matrix + direction to the viewer) or perspective (eye, look-at) projection."""

    def __init__(self, kind: str, rng: random.Random, center: np.ndarray, radius: float):
        self.kind = kind
        self.parallel = kind != "perspective"
        mirror = rng.choice((-1, 1))
        if kind in ("cabinet", "cavalier"):
            k = 0.5 if kind == "cabinet" else 1.0
            a = math.radians(rng.uniform(25, 50))
            cx, sx = mirror * k * math.cos(a), k * math.sin(a)
            self.M = np.array([[1, cx, 0], [0, sx, 1]], float)
            w = np.array([cx, -1, sx])
            self.w = w / np.linalg.norm(w)
            return
        az, el = {
            "isometric": (45, 35.264),
            "dimetric": (45, rng.uniform(12, 28)),
            "trimetric": (rng.choice((rng.uniform(15, 38), rng.uniform(52, 75))),
                          rng.uniform(14, 42)),
            "front": (0, 0),
            "side": (90, 0),
            "perspective": (rng.uniform(12, 75), rng.uniform(12, 48)),
        }[kind]
        az, el = math.radians(az * mirror), math.radians(el)
        self.w = np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el),
                           math.sin(el)])
        self.r = np.array([math.cos(az), math.sin(az), 0.0])
        self.up = np.cross(self.w, self.r)
        self.M = np.stack([self.r, self.up])
        if not self.parallel:
            self.eye = center + self.w * radius * rng.uniform(2.3, 5.0)

    def project(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Screen coordinates (x right, y up) and depth (larger = farther) of world points."""
        if self.parallel:
            return pts @ self.M.T, -(pts @ self.w)
        d = pts - self.eye
        zc = d @ -self.w
        return np.stack([d @ self.r, d @ self.up], 1) / zc[:, None], zc

    def facing(self, normal: np.ndarray, point: np.ndarray) -> bool:
        if self.parallel:
            return float(normal @ self.w) > 1e-6
        return float(normal @ (self.eye - point)) > 1e-9

    def side(self, n: np.ndarray, c: float) -> int:
        """+1 if the viewer is on the side n.p > c of a plane, -1 if on the other, 0 if edge-on."""
        s = float(n @ self.w) if self.parallel else float(n @ self.eye) - c
        return 0 if abs(s) < 1e-6 else (1 if s > 0 else -1)

    def view_cube_matrix(self) -> np.ndarray:
        return self.M if self.parallel else np.stack([self.r, self.up])


# ----------------------------------------------------------------------------- painter


@dataclass
class Item:
    part: int
    prim: Prim
    verts: np.ndarray
    faces: list
    uv: np.ndarray = None
    depth: np.ndarray = None


def make_items(parts: list[Part], cam: Camera) -> list[Item]:
    items = []
    for pi, part in enumerate(parts):
        for prim in part.prims:
            verts, faces = prim.mesh()
            uv, depth = cam.project(verts)
            items.append(Item(pi, prim, verts, faces, uv, depth))
    return items


def paint_order(items: list[Item], cam: Camera, dvec: np.ndarray) -> list[int]:
    """Back-to-front order: a separating plane (x, y, z or the explode direction) decides
    each overlapping pair, the mean depth the rest."""
    axes = list(np.eye(3))
    if np.max(np.abs(dvec)) < 0.999:
        axes.append(dvec)
    n = len(items)
    depth = [float(it.depth.mean()) for it in items]
    lo2 = [it.uv.min(0) for it in items]
    hi2 = [it.uv.max(0) for it in items]
    proj = [[it.verts @ a for a in axes] for it in items]
    span = max(float(np.ptp(np.concatenate([it.verts for it in items]), axis=0).max()), 1e-9)
    eps = 1e-6 * span
    succ: list[list[int]] = [[] for _ in range(n)]
    indeg = [0] * n

    def rel(i: int, j: int) -> int:  # +1: j in front of i
        for k, a in enumerate(axes):
            pi, pj = proj[i][k], proj[j][k]
            if pi.max() <= pj.min() + eps:
                s = cam.side(a, (pi.max() + pj.min()) / 2)
                if s:
                    return s
            elif pj.max() <= pi.min() + eps:
                s = cam.side(a, (pj.max() + pi.min()) / 2)
                if s:
                    return -s
        return 1 if depth[i] > depth[j] else -1

    for i in range(n):
        for j in range(i + 1, n):
            if np.any(hi2[i] < lo2[j]) or np.any(hi2[j] < lo2[i]):
                continue
            a, b = (i, j) if rel(i, j) > 0 else (j, i)
            succ[a].append(b)
            indeg[b] += 1
    heap = [(-depth[i], i) for i in range(n) if indeg[i] == 0]
    heapq.heapify(heap)
    done, order = [False] * n, []
    while len(order) < n:
        if not heap:  # a cycle: break it at the farthest remaining item
            i = max((k for k in range(n) if not done[k]), key=lambda k: depth[k])
            indeg[i] = 0
            heap.append((-depth[i], i))
        _, i = heapq.heappop(heap)
        if done[i]:
            continue
        done[i] = True
        order.append(i)
        for j in succ[i]:
            indeg[j] -= 1
            if indeg[j] == 0 and not done[j]:
                heapq.heappush(heap, (-depth[j], j))
    return order


# ----------------------------------------------------------------------------- rendering


@dataclass
class Look:
    """How faces and lines are painted."""

    fills: bool
    paper: tuple  # fill of faces when not filled (hidden-line removal)
    line: tuple | None  # None -> a darker shade of each part's colour
    lw: float  # final-image pixels; 0 -> no outlines
    light: np.ndarray
    ambient: float
    silhouette: float = 1.0  # silhouette line weight factor
    decor: bool = True


SHADE_RANGE = {"white": (0.9, 1.04), "silver": (0.84, 1.12), "gray": (0.72, 1.25),
               "yellow": (0.9, 1.08), "brown": (0.8, 1.14)}


def shade(name: str, rgb: np.ndarray, normal: np.ndarray, look: Look) -> tuple:
    inten = look.ambient + (1 - look.ambient) * max(0.0, float(normal @ look.light))
    if name == "black":
        out = rgb + 30 * inten
    else:
        lo, hi = SHADE_RANGE.get(name, (0.7, 1.1))
        out = rgb * (lo + (hi - lo) * inten)
    out = np.clip(out, 0, 255)
    if name_of_rgb(tuple(out)) != name:
        out = rgb
    return tuple(int(v) for v in out)


def jitter_colour(name: str, rng: random.Random) -> np.ndarray:
    base = np.array(COLOR_RGB[name], float)
    grey = name in ("black", "gray", "silver", "white")
    for _ in range(12):
        if grey:  # keep greys neutral: a common shift, almost no tint
            c = base + rng.uniform(-12, 12) + np.array([rng.uniform(-3, 3) for _ in range(3)])
        else:
            c = base + [rng.uniform(-14, 14) for _ in range(3)]
        c = np.clip(c, 0, 255)
        if name_of_rgb(tuple(c)) == name and nearest_name(tuple(c)) == name:
            return c
    return base


def face_key(normal: np.ndarray) -> str | None:
    k = int(np.argmax(np.abs(normal)))
    if abs(normal[k]) < 0.99:
        return None
    return ("+" if normal[k] > 0 else "-") + "xyz"[k]


def decor_points(verts: np.ndarray, key: str, poly01: np.ndarray) -> np.ndarray:
    k = "xyz".index(key[1])
    o1, o2 = [a for a in range(3) if a != k]
    lo, hi = verts.min(0), verts.max(0)
    pts = np.zeros((len(poly01), 3))
    pts[:, k] = verts[0, k] + (1e-4 if key[0] == "+" else -1e-4)
    pts[:, o1] = lo[o1] + poly01[:, 0] * (hi[o1] - lo[o1])
    pts[:, o2] = lo[o2] + poly01[:, 1] * (hi[o2] - lo[o2])
    return pts


def decor_colour(col: tuple, k: float, name: str) -> tuple:
    """A face's colour shaded by k, pulled back toward the face until it keeps its name."""
    for kk in (k, (k + 1) / 2, (3 + k) / 4, 1.0):
        out = tuple(int(min(255, c * kk)) for c in col)
        if name_of_rgb(out) == name:
            return out
    return col


class Canvas:
    """A supersampled BGR-free RGB drawing surface with an id buffer (part index + 1)."""

    def __init__(self, w: int, h: int, ss: int, bg: np.ndarray):
        self.ss = ss
        self.img = cv2.resize(bg, (w * ss, h * ss), interpolation=cv2.INTER_LINEAR)
        self.ids = np.zeros((h * ss, w * ss), np.uint8)

    def pts(self, xy: np.ndarray) -> np.ndarray:
        return np.round(xy * self.ss * 16).astype(np.int32).reshape(-1, 1, 2)

    def fill(self, xy, colour, pid: int | None):
        p = self.pts(xy)
        cv2.fillPoly(self.img, [p], colour, cv2.LINE_8, 4)
        if pid is not None:
            cv2.fillPoly(self.ids, [p], pid, cv2.LINE_8, 4)

    def line(self, xy, colour, lw: float, closed=True):
        t = max(1, int(round(lw * self.ss)))
        cv2.polylines(self.img, [self.pts(xy)], closed, colour, t, cv2.LINE_AA, 4)

    def final(self) -> tuple[np.ndarray, np.ndarray]:
        if self.ss == 1:
            return self.img, self.ids
        h, w = self.ids.shape[0] // self.ss, self.ids.shape[1] // self.ss
        return (cv2.resize(self.img, (w, h), interpolation=cv2.INTER_AREA),
                cv2.resize(self.ids, (w, h), interpolation=cv2.INTER_NEAREST))


def fit_transform(items: list[Item], rect, fill=0.94):
    """Screen -> image px mapping that fits the items' projection centred into rect."""
    uv = np.concatenate([it.uv for it in items])
    lo, hi = uv.min(0), uv.max(0)
    x0, y0, x1, y1 = rect
    s = fill * min((x1 - x0) / max(hi[0] - lo[0], 1e-9), (y1 - y0) / max(hi[1] - lo[1], 1e-9))
    cx, cy = (lo + hi) / 2
    ox, oy = (x0 + x1) / 2, (y0 + y1) / 2
    return lambda p: np.stack([ox + s * (p[:, 0] - cx), oy - s * (p[:, 1] - cy)], 1)


def draw_items(cv: Canvas | None, ids: np.ndarray | None, items: list[Item], order, to_px,
               cam: Camera, look: Look, colours: list, names: list, record_ids=True):
    """Paint items back to front onto the canvas (and/or a bare id buffer)."""
    for idx in order:
        it = items[idx]
        px = to_px(it.uv)
        pid = it.part + 1 if record_ids else None
        vis = [f for f in it.faces if cam.facing(f[1], it.verts[f[0]].mean(0))]
        vis.sort(key=lambda f: (f[2], -float(it.depth[f[0]].mean())))
        if cv is None:
            for f in vis:
                cv2.fillPoly(ids, [np.round(px[f[0]] * 16).astype(np.int32)], it.part + 1,
                             cv2.LINE_8, 4)
            continue
        base = colours[it.part]
        line = look.line or tuple(int(v * 0.42) for v in base)
        for f in vis:
            col = shade(names[it.part], base, f[1], look) if look.fills else look.paper
            cv.fill(px[f[0]], col, pid)
            key = face_key(f[1])
            if look.decor and key in it.prim.decor:
                for poly, k in it.prim.decor[key]:
                    dp = to_px(cam.project(decor_points(it.verts[f[0]], key, poly))[0])
                    if look.fills:
                        cv.fill(dp, decor_colour(col, k, names[it.part]), None)
                    if look.lw > 0 or not look.fills:
                        cv.line(dp, line, max(0.6, look.lw * 0.45))
        if look.lw <= 0:
            continue
        for f in vis:
            if not (it.prim.smooth and not f[2]):
                cv.line(px[f[0]], line, look.lw)
        if it.prim.smooth or len(it.prim.profile) == 4:
            hull = cv2.convexHull(px.astype(np.float32)).reshape(-1, 2)
            cv.line(hull, line, look.lw * look.silhouette)


# ----------------------------------------------------------------------------- products


class Palette:
    """Distinct colours per part type, with an optional preference list."""

    def __init__(self, rng: random.Random):
        self.rng, self.used = rng, set()

    def pick(self, prefer=None) -> str:
        pool = [c for c in (prefer or COLOURS) if c not in self.used]
        pool = pool or [c for c in COLOURS if c not in self.used] or COLOURS
        c = self.rng.choice(pool)
        self.used.add(c)
        return c


def grid_shape(rng: random.Random, n: int) -> tuple[int, int]:
    return rng.choice([(r, n // r) for r in range(1, n + 1) if n % r == 0])


def battery_pack(rng, pal):
    n = rng.randint(1, 8)
    rows, cols = grid_shape(rng, n)
    cw, cd, ch = rng.uniform(10, 28), rng.uniform(18, 45), rng.uniform(25, 65)
    t = rng.uniform(2, 5)
    iw, idp = cols * cw, rows * cd
    case_h = ch * rng.uniform(0.45, 0.85) + t
    opening = [(rect01(0.06, 0.06, 0.94, 0.94), 0.72)]
    parts = []
    lid_t = rng.uniform(3, 8)
    parts.append(Part("lid", pal.pick(), [box((0, 0, case_h + lid_t / 2),
                                              (iw + 2 * t, idp + 2 * t, lid_t))], 0))
    if rng.random() < 0.3:
        parts.append(Part("board", pal.pick(["green", "blue", "black"]), [
            box((0, 0, t + ch + 2), (iw * 0.8, idp * 0.6, 2.2),
                {"+z": [(rect01(0.1, 0.2, 0.35, 0.6), 0.55), (rect01(0.5, 0.3, 0.8, 0.8), 0.6)]})
        ], 1))
    cell_col = pal.pick(["yellow", "green", "blue", "orange", "red", "cyan", "purple", "silver"])
    cell_decor = {"+z": [(rect01(0.3, 0.08, 0.7, 0.22), 0.6), (rect01(0.3, 0.78, 0.7, 0.92), 0.6)],
                  "-y": [(rect01(0.0, 0.35, 1.0, 0.6), rng.choice((0.82, 1.12)))]}
    for i in range(cols):
        for j in range(rows):
            parts.append(Part("cell", cell_col, [box(
                (-iw / 2 + cw * (i + 0.5), -idp / 2 + cd * (j + 0.5), t + ch / 2), (cw, cd, ch),
                cell_decor)], 2))
    parts.append(Part("case", pal.pick(), [box((0, 0, case_h / 2),
                                               (iw + 2 * t, idp + 2 * t, case_h),
                                               {"+z": opening})], 3))
    noun = rng.choice(["battery pack", "battery pack", "battery module", "battery box"])
    return parts, noun


def cylinder_pack(rng, pal):
    n = rng.randint(1, 8)
    rows, cols = grid_shape(rng, n)
    r, h = rng.uniform(5, 11), rng.uniform(28, 65)
    t = rng.uniform(1.5, 4)
    iw, idp = cols * 2 * r, rows * 2 * r
    case_h = h * rng.uniform(0.4, 0.75) + t
    parts = []
    lid_t = rng.uniform(2.5, 6)
    parts.append(Part("lid", pal.pick(), [box((0, 0, t + h + 1.5 + lid_t / 2),
                                              (iw + 2 * t, idp + 2 * t, lid_t))], 0))
    if rng.random() < 0.35:
        parts.append(Part("plate", pal.pick(["silver", "gray", "white"]), [
            box((0, 0, t + h + 1.2), (iw * 0.92, idp * 0.85, 1.2))], 1))
    col = pal.pick(["green", "blue", "red", "purple", "yellow", "orange", "cyan", "pink"])
    for i in range(cols):
        for j in range(rows):
            x, y = -iw / 2 + r * (2 * i + 1), -idp / 2 + r * (2 * j + 1)
            parts.append(Part("cell", col, [
                cyl((x, y, t + h / 2), r, h, "z", {"+z": [(circle01(0.5, 0.5, 0.42), 0.85)]}),
                cyl((x, y, t + h + 0.6), r * 0.35, 1.2)], 2))
    parts.append(Part("case", pal.pick(), [box((0, 0, case_h / 2), (iw + 2 * t, idp + 2 * t,
                                                                   case_h),
                                               {"+z": [(rect01(0.05, 0.05, 0.95, 0.95), 0.7)]})],
                      3))
    return parts, rng.choice(["battery pack", "cell pack", "18650 battery pack"])


def power_bank(rng, pal):
    n = rng.randint(2, 4)
    r, length = rng.uniform(8, 10), rng.uniform(55, 70)
    t = rng.uniform(2, 3.5)
    bw = rng.uniform(14, 20)
    iw, idp = length + bw + 3, n * 2 * r
    case_h = 2 * r * 0.8 + t
    cover_t = rng.uniform(2.5, 5)
    parts = [Part("cover", pal.pick(), [box((0, 0, t + 2 * r + cover_t / 2),
                                            (iw + 2 * t, idp + 2 * t, cover_t))], 0),
             Part("board", pal.pick(["green", "blue", "black"]), [
                 box((iw / 2 - bw / 2, 0, t + 4), (bw, idp * 0.9, 2),
                     {"+z": [(rect01(0.2, 0.15, 0.8, 0.4), 0.5), (rect01(0.3, 0.6, 0.7, 0.85),
                                                                  0.6)]})], 1)]
    col = pal.pick(["blue", "green", "red", "yellow", "orange", "purple", "cyan"])
    for j in range(n):
        parts.append(Part("cell", col, [cyl((-iw / 2 + length / 2, -idp / 2 + r * (2 * j + 1),
                                             t + r), r, length, "x")], 1))
    parts.append(Part("case", pal.pick(), [box((0, 0, case_h / 2),
                                               (iw + 2 * t, idp + 2 * t, case_h),
                                               {"+z": [(rect01(0.04, 0.06, 0.96, 0.94), 0.7)]})],
                      2))
    return parts, "power bank"


def laptop(rng, pal):
    w, d = rng.uniform(260, 340), rng.uniform(180, 240)
    bh = rng.uniform(8, 14)
    z = bh
    keys = []
    rows, cols = rng.randint(4, 6), rng.randint(11, 14)
    for i in range(cols):
        for j in range(rows):
            s0, t0 = 0.06 + 0.88 * i / cols, 0.42 + 0.5 * j / rows
            keys.append((rect01(s0 + 0.006, t0 + 0.012, s0 + 0.88 / cols - 0.006,
                                t0 + 0.5 / rows - 0.012), 0.8))
    keys.append((rect01(0.36, 0.06, 0.64, 0.34), 0.88))
    screen_col = pal.pick(["black", "gray", "silver", "white"])
    parts = [
        Part("screen", screen_col, [box((0, 0, z + 30), (w, d, 5),
                                        {"+z": [(rect01(0.04, 0.05, 0.96, 0.95),
                                                 1.7 if screen_col == "black" else 0.9)]})], 0),
        Part("keyboard", pal.pick(), [box((0, 0, z + 18), (w * 0.96, d * 0.94, 4),
                                          {"+z": keys})], 1),
        Part("board", pal.pick(["green", "blue"]), [
            box((-w * 0.22, d * 0.05, z + 1.5), (w * 0.46, d * 0.7, 2),
                {"+z": [(rect01(0.15, 0.5, 0.4, 0.8), 0.5), (rect01(0.55, 0.2, 0.85, 0.5),
                                                             0.55)]})], 2),
        Part("fan", pal.pick(["black", "gray", "silver", "blue", "white"]),
             [rotor((w * 0.3, d * 0.22, z + 4), d * 0.13, 7, rng.randint(5, 9))], 2),
        Part("battery", pal.pick(["black", "gray", "silver", "orange", "yellow"]), [
            box((w * 0.22, -d * 0.25, z + 4), (w * 0.44, d * 0.38, 8))], 2),
        Part("base", pal.pick(), [box((0, 0, bh / 2), (w, d, bh))], 3),
    ]
    return parts, rng.choice(["laptop", "laptop computer", "notebook computer"])


def phone(rng, pal):
    w, d = rng.uniform(65, 80), rng.uniform(140, 165)
    fw = rng.uniform(5, 7)
    z = 1.8
    fcol = pal.pick(["silver", "gray", "black", "white", "blue"])
    frame = [box((0, -d / 2 + fw / 2, z + 8), (w, fw, 7)),
             box((0, d / 2 - fw / 2, z + 8), (w, fw, 7)),
             box((-w / 2 + fw / 2, 0, z + 8), (fw, d - 2 * fw, 7)),
             box((w / 2 - fw / 2, 0, z + 8), (fw, d - 2 * fw, 7))]
    screen_col = pal.pick(["black", "gray", "white"])
    parts = [
        Part("screen", screen_col, [box((0, 0, z + 14), (w, d, 1.6),
                                        {"+z": [(rect01(0.05, 0.04, 0.95, 0.96),
                                                 1.7 if screen_col == "black" else 0.9)]})], 0),
        Part("frame", fcol, frame, 1),
        Part("board", pal.pick(["green", "blue"]), [box((0, d * 0.3, z + 1), (w * 0.85, d * 0.3,
                                                                             1.5),
                                                        {"+z": [(rect01(0.1, 0.2, 0.4, 0.7),
                                                                 0.5)]})], 2),
        Part("battery", pal.pick(["black", "silver", "orange", "gray", "yellow"]),
             [box((0, -d * 0.15, z + 2.5), (w * 0.75, d * 0.5, 4.5))], 2),
        Part("cover", pal.pick(), [box((0, 0, z / 2), (w, d, z))], 3),
    ]
    return parts, rng.choice(["phone", "smartphone", "mobile phone"])


def router(rng, pal):
    w, d, h = rng.uniform(150, 220), rng.uniform(100, 150), rng.uniform(14, 24)
    n = rng.randint(2, 4)
    ch = rng.uniform(10, 18)
    leds = [(rect01(0.1 + 0.08 * k, 0.45, 0.14 + 0.08 * k, 0.6), 1.25) for k in range(4)]
    vents = [(rect01(0.1, 0.3 + 0.08 * k, 0.9, 0.34 + 0.08 * k), 0.7) for k in range(5)]
    acol = pal.pick(["black", "white", "gray"])
    parts = []
    for k in range(n):
        x = -w / 2 + w * (k + 0.5) / n
        parts.append(Part("antenna", acol, [cyl((x, d * 0.42, h + ch + 45), 3.5,
                                                rng.uniform(60, 90))], 0))
    parts += [
        Part("cover", pal.pick(), [box((0, 0, h + ch / 2), (w, d, ch), {"+z": vents})], 1),
        Part("board", pal.pick(["green", "blue"]), [box((0, 0, h - 2), (w * 0.8, d * 0.75, 2),
                                                        {"+z": [(rect01(0.3, 0.3, 0.6, 0.6),
                                                                 0.5)]})], 2),
        Part("base", pal.pick(), [box((0, 0, h / 2 - 1.5), (w, d, h - 3), {"-y": leds})], 3),
    ]
    return parts, rng.choice(["router", "wifi router", "wireless router"])


def toy_car(rng, pal):
    length, w = rng.uniform(80, 120), rng.uniform(40, 55)
    rad, tw = rng.uniform(11, 16), rng.uniform(7, 11)
    ch = rng.uniform(5, 9)
    zc = rad * 0.9
    bh, cab = rng.uniform(16, 24), rng.uniform(12, 18)
    body_z = zc + ch / 2 + 12
    windows = {"-y": [(rect01(0.1, 0.2, 0.45, 0.8), 0.6), (rect01(0.55, 0.2, 0.9, 0.8), 0.6)]}
    parts = [
        Part("body", pal.pick(["red", "blue", "yellow", "green", "orange", "purple", "pink"]), [
            box((0, 0, body_z + bh / 2), (length, w, bh)),
            box((-length * 0.08, 0, body_z + bh + cab / 2), (length * 0.5, w * 0.85, cab),
                windows)], 0),
        Part("motor", pal.pick(["silver", "gray", "black"]),
             [cyl((length * 0.15, 0, zc + ch / 2 + 6), 6, 24, "x")], 1),
    ]
    wcol = pal.pick(["black", "gray", "white"])
    hub = {k: [(circle01(0.5, 0.5, 0.25), 1.35 if wcol == "black" else 0.7)]
           for k in ("+y", "-y")}
    for sx in (1, -1):
        for sy in (-1, 1):
            parts.append(Part("wheel", wcol, [cyl((sx * length * 0.32, sy * (w / 2 + tw / 2 + 1),
                                                   rad), rad, tw, "y", hub)], 2,
                              own=(np.array([0, sy, 0.0]), 0.45)))
    parts.append(Part("chassis", pal.pick(), [box((0, 0, zc), (length, w, ch))], 2))
    return parts, rng.choice(["toy car", "toy car", "model car"])


def drawer_cabinet(rng, pal):
    w, d, h = rng.uniform(60, 100), rng.uniform(45, 70), rng.uniform(60, 120)
    n = rng.randint(2, 4)
    t = 3
    slot = (h - 2 * t) / n
    fronts = []
    parts = [Part("top", pal.pick(), [box((0, 0, h + 2.5), (w * 1.05, d * 1.05, 5))], 0)]
    dcol = pal.pick()
    for k in range(n):
        zc = h - t - slot * (k + 0.5)
        t0 = (zc - slot * 0.44) / h
        t1 = (zc + slot * 0.44) / h
        fronts.append((rect01(0.05, t0, 0.95, t1), 0.45))
        parts.append(Part("drawer", dcol, [box((0, -d * 0.02, zc), (w * 0.9, d * 0.92, slot * 0.86),
                                                {"-y": [(rect01(0.38, 0.7, 0.62, 0.8), 0.55)]})],
                          1, own=(np.array([0, -1, 0.0]), 0.6, d * 0.95)))
    parts.append(Part("frame", pal.pick(), [box((0, 0, h / 2), (w, d, h), {"-y": fronts})], 1))
    return parts, rng.choice(["drawer cabinet", "chest of drawers", "drawer unit"])


def gearbox(rng, pal):
    w, d, h = rng.uniform(90, 140), rng.uniform(60, 90), rng.uniform(30, 50)
    n = rng.randint(2, 3)
    radii = [rng.uniform(12, 26) for _ in range(n)]
    depth = rng.uniform(2, 3.2)
    xs = [0.0]
    for k in range(1, n):
        xs.append(xs[-1] + radii[k - 1] + radii[k] - 0.6 * depth)
    shift = (xs[0] - radii[0] + xs[-1] + radii[-1]) / 2
    xs = [x - shift for x in xs]
    ys = [rng.uniform(-0.15, 0.15) * d for _ in range(n)]
    gcol, scol = pal.pick(), pal.pick(["silver", "gray", "black"])
    parts = [Part("cover", pal.pick(), [box((0, 0, h + 28), (w, d, rng.uniform(4, 8)))], 0)]
    for k in range(n):
        parts.append(Part("gear", gcol, [gear((xs[k], ys[k], h + 14), radii[k],
                                              rng.uniform(5, 9), max(10, int(radii[k] * 1.1)),
                                              depth, "z",
                                              {"+z": [(circle01(0.5, 0.5, 0.18), 0.72)]})], 1))
    for k in range(n):
        parts.append(Part("shaft", scol, [cyl((xs[k], ys[k], h), rng.uniform(2.5, 4),
                                              rng.uniform(35, 55))], 2))
    parts.append(Part("housing", pal.pick(), [box((0, 0, h / 2), (w, d, h),
                                                  {"+z": [(rect01(0.06, 0.08, 0.94, 0.92),
                                                           0.7)]})], 3))
    return parts, rng.choice(["gearbox", "gear box", "gearbox"])


def toolbox(rng, pal):
    w, d, h = rng.uniform(140, 220), rng.uniform(60, 90), rng.uniform(50, 80)
    lh = rng.uniform(15, 25)
    comp = [(rect01(0.04 + 0.32 * k, 0.1, 0.32 * (k + 1), 0.9), 0.72) for k in range(3)]
    parts = [
        Part("handle", pal.pick(["black", "gray", "red", "silver"]), [
            box((0, 0, h + lh + 12), (w * 0.45, 9, 6)),
            box((-w * 0.2, 0, h + lh + 5), (6, 7, 8)), box((w * 0.2, 0, h + lh + 5), (6, 7, 8))],
             0),
        Part("lid", pal.pick(), [box((0, 0, h + lh / 2), (w, d, lh))], 1),
        Part("tray", pal.pick(), [box((0, 0, h - h * 0.15), (w * 0.94, d * 0.9, h * 0.3),
                                      {"+z": comp})], 2),
        Part("case", pal.pick(), [box((0, 0, h / 2), (w, d, h),
                                      {"-y": [(rect01(0.45, 0.82, 0.55, 0.96), 0.6)]})], 3),
    ]
    return parts, "toolbox"


def fan_unit(rng, pal):
    s = rng.uniform(80, 140)
    h = rng.uniform(18, 30)
    rings = [(circle01(0.5, 0.5, rr), k) for rr, k in ((0.48, 0.75), (0.4, 1.0), (0.32, 0.75),
                                                       (0.24, 1.0), (0.14, 0.75))]
    parts = [
        Part("grille", pal.pick(["silver", "gray", "black", "white"]),
             [cyl((0, 0, h + 30), s * 0.47, 2.5, "z", {"+z": rings})], 0),
        Part("fan", pal.pick(), [rotor((0, 0, h + 15), s * 0.42, rng.uniform(5, 9),
                                       rng.randint(3, 7))], 1),
        Part("motor", pal.pick(["silver", "gray", "black", "orange"]),
             [cyl((0, 0, h + 2), s * 0.14, rng.uniform(10, 16))], 2),
        Part("housing", pal.pick(), [box((0, 0, h / 2), (s, s, h),
                                         {"+z": [(circle01(0.5, 0.5, 0.45), 0.55)]})], 3),
    ]
    return parts, rng.choice(["fan unit", "cooling fan", "fan module"])


def table(rng, pal):
    stool = rng.random() < 0.5
    legs = []
    lcol = pal.pick()
    if stool:
        r, hl = rng.uniform(15, 25), rng.uniform(35, 60)
        n = rng.choice((3, 4))
        top = Part("seat", pal.pick(), [cyl((0, 0, hl + 2.5), r, 5)] if rng.random() < 0.6 else
                   [box((0, 0, hl + 2.5), (2 * r, 2 * r, 5))], 0)
        for k in range(n):
            a = 2 * math.pi * k / n + math.pi / 4
            legs.append(Part("leg", lcol, [cyl((0.65 * r * math.cos(a), 0.65 * r * math.sin(a),
                                                hl / 2), rng.uniform(1.8, 3), hl)], 2))
        return [top] + legs, "stool"
    w, d, hl = rng.uniform(80, 140), rng.uniform(50, 90), rng.uniform(45, 75)
    ls = rng.uniform(4, 8)
    parts = [Part("top", pal.pick(), [box((0, 0, hl + 3), (w, d, 6))], 0)]
    if rng.random() < 0.5:
        parts.append(Part("shelf", pal.pick(), [box((0, 0, hl * 0.3), (w - 2.6 * ls, d - 2.6 * ls,
                                                                     3))], 1))
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(Part("leg", lcol, [box((sx * (w / 2 - ls), sy * (d / 2 - ls), hl / 2),
                                                (ls, ls, hl))], 2))
    return parts, rng.choice(["table", "side table", "coffee table"])


PRODUCTS = {
    "pack": (battery_pack, 4, ["up", "up", "left", "right", "forward", "tilted"]),
    "cylpack": (cylinder_pack, 3, ["up", "up", "left", "forward", "tilted"]),
    "bank": (power_bank, 2, ["up", "up", "right", "forward", "tilted"]),
    "laptop": (laptop, 2, ["up", "up", "tilted"]),
    "phone": (phone, 2, ["up", "up", "tilted", "left"]),
    "router": (router, 2, ["up", "tilted", "up"]),
    "car": (toy_car, 2, ["up", "tilted"]),
    "cabinet": (drawer_cabinet, 2, ["up", "tilted"]),
    "gearbox": (gearbox, 2, ["up", "up", "tilted", "right"]),
    "toolbox": (toolbox, 2, ["up", "tilted", "forward"]),
    "fan": (fan_unit, 2, ["up", "up", "tilted", "left"]),
    "table": (table, 2, ["up", "tilted"]),
}
PROJECTIONS = {"isometric": 4, "dimetric": 3, "trimetric": 3, "cabinet": 2, "cavalier": 1,
               "front": 2, "side": 2, "perspective": 3}


def explode_vector(kind: str, rng: random.Random) -> np.ndarray:
    if kind == "tilted":
        v = np.array([rng.choice((-1, 1)) * rng.uniform(0.25, 0.6),
                      rng.choice((-1, 1)) * rng.uniform(0.0, 0.4), 1.0])
        return v / np.linalg.norm(v)
    return np.array({"up": (0, 0, 1), "left": (-1, 0, 0), "right": (1, 0, 0),
                     "forward": (0, -1, 0)}[kind], float)


def explode(parts: list[Part], d: np.ndarray, gap: float) -> None:
    """Move the groups apart along d, base (largest group) fixed, each clearing the previous."""
    for p in parts:
        if p.own is not None:
            for pr in p.prims:
                pr.center = pr.center + p.own[0] * (gap * p.own[1] + (p.own[2:] or (0,))[0])
    top, prev_s = None, 0.0
    for g in sorted({p.group for p in parts}, reverse=True):
        pts = np.concatenate([pr.mesh()[0] for p in parts if p.group == g for pr in p.prims])
        proj = pts @ d
        s = 0.0 if top is None else max(prev_s, top + gap - proj.min())
        for p in parts:
            if p.group == g:
                for pr in p.prims:
                    pr.center = pr.center + d * s
        top = proj.max() + s if top is None else max(top, proj.max() + s)
        prev_s = s


# ----------------------------------------------------------------------------- scenes


@dataclass
class Scene:
    key: str
    noun: str
    parts: list[Part]
    proj: str
    explode: str
    dvec: np.ndarray
    cam: Camera
    items: list[Item]
    order: list[int]


def weighted(rng: random.Random, table: dict):
    keys = list(table)
    weights = [table[k] if not isinstance(table[k], tuple) else table[k][1] for k in keys]
    return rng.choices(keys, weights)[0]


def visible_enough(items, order, cam, n_parts: int) -> bool:
    """Every part shows at least a third of itself and a few pixels in a small test render."""
    to_px = fit_transform(items, (0, 0, 480, 480))
    ids = np.zeros((480, 480), np.uint8)
    draw_items(None, ids, items, order, to_px, cam, None, [], [])
    seen = np.bincount(ids.ravel(), minlength=n_parts + 1)
    for pid in range(n_parts):
        solo = np.zeros_like(ids)
        own = [k for k, it in enumerate(items) if it.part == pid]
        draw_items(None, solo, items, own, to_px, cam, None, [], [])
        area = int(np.count_nonzero(solo))
        ys, xs = np.nonzero(solo)
        if area < 40 or seen[pid + 1] < max(30, 0.33 * area) or min(np.ptp(xs), np.ptp(ys)) < 6:
            return False
    return True


def build_scene(rng: random.Random, no_hidden_text=False) -> Scene:
    while True:
        key = weighted(rng, PRODUCTS)
        builder, _, dirs = PRODUCTS[key]
        sub = rng.randrange(1 << 30)
        for _ in range(8):
            parts, noun = builder(random.Random(sub), Palette(random.Random(sub + 1)))
            proj = weighted(rng, PROJECTIONS)
            kind = rng.choice(dirs)
            if (proj == "front" and kind == "forward") or (proj == "side" and kind in
                                                            ("left", "right")):
                continue
            d = explode_vector(kind, rng)
            pts = np.concatenate([pr.mesh()[0] for p in parts for pr in p.prims])
            explode(parts, d, rng.uniform(0.1, 0.4) * float(np.ptp(pts, axis=0).max()))
            pts = np.concatenate([pr.mesh()[0] for p in parts for pr in p.prims])
            center = (pts.min(0) + pts.max(0)) / 2
            cam = Camera(proj, rng, center, float(np.linalg.norm(np.ptp(pts, axis=0))) / 2)
            items = make_items(parts, cam)
            order = paint_order(items, cam, d)
            if visible_enough(items, order, cam, len(parts)):
                return Scene(key, noun, parts, proj, kind, d, cam, items, order)


# ----------------------------------------------------------------------------- text helpers


def font(family: str, size: float, bold=False) -> ImageFont.FreeTypeFont:
    name = FONT_FAMILIES[family][1 if bold else 0]
    try:
        return ImageFont.truetype(str(FONT_DIR / name), max(8, int(size)))
    except OSError:
        return ImageFont.load_default(max(8, int(size)))


def text_w(f, s: str) -> float:
    return f.getlength(s)


@dataclass
class PartType:
    name: str
    colour: str
    qty: int
    instances: list[int]


def part_types(parts: list[Part]) -> list[PartType]:
    out: dict[str, PartType] = {}
    for i, p in enumerate(parts):
        key = f"{p.name}/{p.colour}"
        if key not in out:
            out[key] = PartType(p.name, p.colour, 0, [])
        out[key].qty += 1
        out[key].instances.append(i)
    return list(out.values())


def anchor_of(ids: np.ndarray, pid: int) -> tuple[float, float] | None:
    ys, xs = np.nonzero(ids == pid + 1)
    if len(xs) == 0:
        return None
    x0, y0 = xs.min(), ys.min()
    mask = np.zeros((ys.max() - y0 + 3, xs.max() - x0 + 3), np.uint8)
    mask[ys - y0 + 1, xs - x0 + 1] = 1
    dist = cv2.distanceTransform(mask, cv2.DIST_L2, 3)
    y, x = np.unravel_index(int(np.argmax(dist)), dist.shape)
    return float(x + x0 - 1), float(y + y0 - 1)


def spread(values: list[float], lo: float, hi: float, gap: float) -> list[float]:
    """Positions near `values` (sorted) kept `gap` apart inside [lo, hi]."""
    out = []
    for v in values:
        out.append(max(v, lo, out[-1] + gap if out else lo))
    over = out[-1] - hi if out else 0
    if over > 0:
        for k in range(len(out) - 1, -1, -1):
            limit = hi if k == len(out) - 1 else out[k + 1] - gap
            out[k] = min(out[k], limit)
    return out


def display_name(name: str, case: str) -> str:
    return {"upper": name.upper(), "title": name.title(), "lower": name}[case]


def qty_text(q: int, how: str) -> str:
    if q == 1:
        return ""
    return {"off": f" ({q} off)", "x": f" x{q}", "paren": f" ({q})", "times": f" \u00d7{q}"}[how]


# ----------------------------------------------------------------------------- sheet


def light_vector(rng: random.Random) -> np.ndarray:
    v = np.array([rng.uniform(-1, 1), rng.uniform(-1, 0.3), rng.uniform(0.35, 1.0)])
    return v / np.linalg.norm(v)


def gradient(c0, c1, radial=False, size=96) -> np.ndarray:
    t = np.linspace(0, 1, size)[:, None]
    if radial:
        yy, xx = np.mgrid[0:size, 0:size] / (size - 1) - 0.5
        t = np.clip(np.hypot(xx, yy) * 1.5, 0, 1)[..., None]
        return (np.array(c0) * (1 - t) + np.array(c1) * t).astype(np.uint8)
    g = np.array(c0) * (1 - t) + np.array(c1) * t
    return np.repeat(g[:, None, :], size, 1).astype(np.uint8)


class Sheet:
    """One drawing: scene, style, layout, text; `render()` gives the image."""

    def __init__(self, rng: random.Random, style: str, w: int, h: int):
        self.rng, self.style, self.w, self.h = rng, style, w, h
        self.scene = build_scene(rng)
        self.parts = self.scene.parts
        self.types = part_types(self.parts)
        painted = {t.colour + t.name: jitter_colour(t.colour, rng) for t in self.types}
        self.colours = [painted[p.colour + p.name] for p in self.parts]
        self.names = [p.colour for p in self.parts]
        long = max(w, h)
        self.fs = max(11, long * rng.uniform(0.013, 0.019))
        self.family = rng.choice(list(FONT_FAMILIES))
        self.case = rng.choice(("upper", "title", "title", "lower"))
        self.qty_how = rng.choice(("off", "x", "paren", "times"))
        noun = self.scene.noun
        self.title = rng.choice([
            f"{noun.upper()} \u2014 EXPLODED VIEW", f"Exploded view: {noun.capitalize()}",
            f"{noun.capitalize()} assembly", f"{noun.upper()} - PARTS BREAKDOWN",
            f"Fig. {rng.randint(1, 12)}  {noun.capitalize()}, exploded",
            f"{noun.title()} Exploded Diagram"])
        self.task = f"Disassemble the {noun}"
        self.setup_look()
        self.setup_text()

    # -- look --------------------------------------------------------------------------
    def setup_look(self):
        rng, style, long = self.rng, self.style, max(self.w, self.h)
        unit = max(1.0, long / 1000)
        weight = rng.choice((0, 1, 1.5, 2, 3))
        if style in ("lineart", "blueprint", "toy", "cad") and weight == 0:
            weight = 1.5
        if style == "toy":
            weight = rng.choice((2, 2.5, 3))
        lw = min(weight * unit * rng.uniform(0.8, 1.2), long / 450)
        self.text_rgb = (30, 30, 35)
        fills = True
        line = rng.choice([(20, 20, 25), (50, 50, 55), None]) if lw else None
        if style == "manual":
            bg = np.full((8, 8, 3), rng.choice((255, 252, 248)), np.uint8)
        elif style == "paper":
            tints = [(246, 238, 218), (232, 238, 246), (236, 243, 232), (238, 236, 232),
                     (244, 240, 230)]
            c0, c1 = rng.sample(tints, 2)
            bg = gradient(c0, c1, radial=rng.random() < 0.4) if rng.random() < 0.7 else \
                np.full((8, 8, 3), c0, np.uint8)
        elif style == "lineart":
            fills = False
            bg = np.full((8, 8, 3), rng.choice((255, 250)), np.uint8)
            line = (rng.randint(0, 40),) * 3
        elif style == "blueprint":
            c0 = (rng.randint(14, 30), rng.randint(44, 70), rng.randint(105, 140))
            c1 = tuple(max(0, c - 18) for c in c0)
            bg = gradient(c0, c1, radial=True)
            line = (rng.randint(205, 235), rng.randint(220, 240), 255)
            self.text_rgb = line
            fills = rng.random() < 0.5
        elif style == "cad":
            if rng.random() < 0.7:
                bg = gradient((rng.randint(150, 200), rng.randint(170, 205), 225), (246, 247, 250))
            else:
                bg = gradient((70, 74, 84), (28, 30, 36))
            line = rng.choice([(15, 15, 20), None])
        else:  # toy
            bg = np.full((8, 8, 3), rng.choice((255, 252)), np.uint8)
            line = (15, 15, 15)
        if not fills:
            paper = tuple(int(v) for v in bg.reshape(-1, 3).mean(0))
        else:
            paper = (255, 255, 255)
        self.bg = bg
        self.look = Look(fills, paper, line, lw, light_vector(rng), rng.uniform(0.25, 0.5),
                         rng.choice((1.0, 1.0, 1.8)), rng.random() < 0.85)
        if lw == 0 and fills:  # no lines: parts must stand out from the paper
            bright = float(bg.mean())
            for p in self.parts:
                if bright > 200 and p.colour in ("white", "silver"):
                    self.look.lw = unit
                    self.look.line = None
                    break
        # touching identical parts keep a seam even without outlines
        if self.look.lw == 0:
            for p in self.parts:
                for pr in p.prims:
                    pr.profile = pr.profile * 0.985
            sc = self.scene
            sc.items = make_items(self.parts, sc.cam)
            sc.order = paint_order(sc.items, sc.cam, sc.dvec)

    # -- text and layout -------------------------------------------------------------------
    def setup_text(self):
        rng, style = self.rng, self.style
        colour_only_in_table = not self.look.fills
        modes = ["none", "table", "legend", "labels", "letters"]
        if style == "cad":
            mode = "none"
        elif style == "toy":
            mode = rng.choice(("none", "none", "table", "legend"))
        elif colour_only_in_table:
            mode = "table"
        else:
            mode = rng.choice(modes)
        self.mode = mode
        self.table_colour = colour_only_in_table or (mode == "table" and rng.random() < 0.35)
        m = 0.03 * min(self.w, self.h)
        x0, y0, x1, y1 = m, m, self.w - m, self.h - m
        self.panel = None
        self.title_pos = None
        if style == "cad":
            self.cad = {"title": self.h * 0.03, "tool": self.h * 0.055, "tree": self.w * 0.19,
                        "status": self.h * 0.03}
            x0 = self.cad["tree"] + m * 0.5
            y0 = self.cad["title"] + self.cad["tool"] + m * 0.5
            y1 = self.h - self.cad["status"] - m * 0.5
            x1 = self.w - m * 0.5
            self.viewport = (self.cad["tree"], self.cad["title"] + self.cad["tool"], self.w,
                             self.h - self.cad["status"])
            self.cube = min(self.w, self.h) * 0.11
            x1 -= self.cube * 0.6
        else:
            if rng.random() < 0.85:
                self.title_pos = (x0, y0)
                y0 += self.fs * 2.4
        if style == "toy":
            self.step_no = rng.randint(1, 9)
            cell = min(self.h * 0.17, (x1 - x0) / max(1, len(self.types)) * 0.9)
            self.box_rect = (x0, y0, x0 + cell * 1.05 * len(self.types) + cell * 0.3,
                             y0 + cell * 1.1)
            self.thumb = cell
            y0 = self.box_rect[3] + m
        # a side or bottom panel for the table / key / legend
        self.panel_lines = self.panel_text()
        if self.panel_lines:
            f = font(self.family, self.fs)
            if mode == "legend" and rng.random() < 0.5:
                self.legend_inline = True
                ph = self.fs * 2.2
                self.panel = (x0, y1 - ph, x1, y1)
                y1 -= ph + m * 0.5
            else:
                self.legend_inline = False
                pw = self.table_width(f) + self.fs
                ph = self.fs * 1.7 * (len(self.panel_lines) + 1) + self.fs
                if self.w >= self.h * 1.15 and pw < 0.42 * (x1 - x0):
                    self.panel = (x1 - pw, y1 - ph if rng.random() < 0.5 else y0, x1,
                                  y1 if True else y0 + ph)
                    if self.panel[1] == y0:
                        self.panel = (x1 - pw, y0, x1, y0 + ph)
                    x1 -= pw + m
                else:
                    self.panel = (x1 - pw if rng.random() < 0.5 else x0, y1 - ph,
                                  x1 if True else x0 + pw, y1)
                    if self.panel[0] == x0:
                        self.panel = (x0, y1 - ph, x0 + pw, y1)
                    y1 -= ph + m
        # callout columns
        self.col_w = 0.0
        if mode in ("table", "legend", "letters"):
            self.col_w = self.fs * 2.6
        elif mode == "labels":
            f = font(self.family, self.fs)
            self.col_w = max(text_w(f, self.label_of(t)) for t in self.types) + self.fs * 1.5
            self.col_w = min(self.col_w, 0.25 * (x1 - x0))
        self.draw_rect = (x0 + self.col_w, y0, x1 - self.col_w, y1)
        self.call_rect = (x0, y0, x1, y1)

    def label_of(self, t: PartType) -> str:
        return display_name(t.name, self.case) + qty_text(t.qty, self.qty_how)

    def panel_text(self) -> list[tuple]:
        if self.mode == "table":
            return [(str(k + 1), display_name(t.name, self.case), str(t.qty),
                     t.colour.upper() if self.case == "upper" else t.colour)
                    for k, t in enumerate(self.types)]
        if self.mode == "legend":
            return [(str(k + 1), self.label_of(t)) for k, t in enumerate(self.types)]
        if self.mode == "letters":
            return [("ABCDEFGHJK"[k], self.label_of(t)) for k, t in enumerate(self.types)]
        return []

    def table_width(self, f) -> float:
        if self.mode == "table":
            cols = self.table_columns(f)
            return sum(cols)
        return max(text_w(f, f"{a}   {b}") for a, b in self.panel_lines) + self.fs * 2

    def table_columns(self, f) -> list[float]:
        heads = self.table_heads()
        rows = [r if self.table_colour else r[:3] for r in self.panel_lines]
        return [max(text_w(f, str(r[c])) for r in rows + [heads]) + self.fs * 1.2
                for c in range(len(heads))]

    def table_heads(self) -> tuple:
        if not hasattr(self, "_heads"):
            heads = self.rng.choice([("ITEM", "NAME", "QTY", "COLOUR"),
                                     ("ITEM", "NAME", "QTY", "COLOUR"),
                                     ("NO.", "PART", "QTY", "COLOR"),
                                     ("Item", "Name", "Qty", "Colour")])
            self._heads = heads if self.table_colour else heads[:3]
        return self._heads

    # -- rendering -------------------------------------------------------------------------
    def render(self) -> Image.Image:
        long = max(self.w, self.h)
        ss = 2 if long <= 2400 else 1
        cv = Canvas(self.w, self.h, ss, self.bg)
        sc = self.scene
        to_px = fit_transform(sc.items, self.draw_rect, self.rng.uniform(0.86, 0.97))
        self.to_px = to_px
        sizes = []
        for p in range(len(self.parts)):
            px = to_px(np.concatenate([it.uv for it in sc.items if it.part == p]))
            sizes.append(float(np.sqrt(np.prod(np.ptp(px, axis=0) + 1))))
        self.look.lw = min(self.look.lw, 0.035 * float(np.median(sizes)))
        if self.style == "blueprint":
            step = long / self.rng.randint(18, 40)
            gc = tuple(int(v) for v in np.array(self.bg[0, 0], float) * 1.25 + 8)
            for x in np.arange(0, self.w, step):
                cv.line(np.array([(x, 0), (x, self.h)]), gc, 0.5, False)
            for y in np.arange(0, self.h, step):
                cv.line(np.array([(0, y), (self.w, y)]), gc, 0.5, False)
        if self.style == "cad":
            self.draw_floor(cv, to_px)
        if self.style in ("manual", "lineart", "blueprint", "paper") and self.rng.random() < 0.4:
            self.draw_guides(cv, to_px)
        draw_items(cv, None, sc.items, sc.order, to_px, sc.cam, self.look, self.colours,
                   self.names)
        if self.style == "toy":
            self.draw_thumbs(cv)
        if self.style == "cad":
            self.draw_cube(cv)
        img, ids = cv.final()
        self.ids = ids
        im = Image.fromarray(img)
        draw = ImageDraw.Draw(im)
        if self.style == "cad":
            self.draw_cad_chrome(im, draw)
        if self.title_pos:
            draw.text(self.title_pos, self.title, fill=self.text_rgb,
                      font=font(self.family, self.fs * 1.35, True))
        if self.style == "toy":
            self.draw_toy_text(draw)
        self.draw_callouts(draw)
        self.draw_panel(draw)
        return im

    def draw_guides(self, cv: Canvas, to_px):
        """Dashed centre lines from each exploded part back toward the base."""
        sc = self.scene
        base = max(p.group for p in self.parts)
        col = self.look.line or (90, 90, 90)
        for it in sc.items:
            if self.parts[it.part].group == base or self.parts[it.part].own is not None:
                continue
            c = it.verts.mean(0)
            a = to_px(sc.cam.project(c[None])[0])[0]
            b = to_px(sc.cam.project((c - sc.dvec * 1e3)[None])[0])[0]
            vec = b - a
            ln = np.linalg.norm(vec)
            if ln < 1e-6:
                continue
            vec /= ln
            dash = max(4.0, self.fs * 0.5)
            for k in range(0, int(min(ln, max(self.w, self.h) * 0.35) / dash), 2):
                cv.line(np.array([a + vec * dash * k, a + vec * dash * (k + 1)]), col,
                        max(0.6, self.look.lw * 0.4), False)
            break_after = self.rng.random() < 0.5
            if break_after:
                break

    def draw_floor(self, cv: Canvas, to_px):
        sc = self.scene
        pts = np.concatenate([it.verts for it in sc.items])
        lo, hi = pts.min(0), pts.max(0)
        span = float(max(hi[0] - lo[0], hi[1] - lo[1]))
        z = lo[2] - 0.01 * span
        # soft shadow of every prim's footprint
        sh = np.zeros((self.h // 4 + 1, self.w // 4 + 1), np.float32)
        for it in sc.items:
            a, b = it.verts.min(0), it.verts.max(0)
            quad = np.array([(a[0], a[1], z), (b[0], a[1], z), (b[0], b[1], z), (a[0], b[1], z)])
            uv, dep = sc.cam.project(quad)
            if not sc.cam.parallel and np.any(dep <= 0):
                continue
            p = np.round(to_px(uv) / 4 * 16).astype(np.int32)
            cv2.fillPoly(sh, [p], 1.0, cv2.LINE_8, 4)
        k = int(max(3, span and self.w / 60)) | 1
        sh = cv2.GaussianBlur(sh, (k, k), 0)
        sh = cv2.resize(sh, (cv.img.shape[1], cv.img.shape[0]))
        cv.img = (cv.img * (1 - 0.28 * sh[..., None])).astype(np.uint8)
        if abs(sc.cam.w[2]) < 0.1:
            return
        n = self.rng.randint(8, 16)
        c = (lo + hi) / 2
        half = span * 0.85
        gcol = tuple(int(v) for v in np.clip(np.array(self.bg[-1, 0], float) * 0.85, 0, 255))
        for t in np.linspace(-half, half, n + 1):
            for seg in (((c[0] + t, c[1] - half, z), (c[0] + t, c[1] + half, z)),
                        ((c[0] - half, c[1] + t, z), (c[0] + half, c[1] + t, z))):
                s3 = np.linspace(seg[0], seg[1], 12)
                uv, dep = sc.cam.project(s3)
                if not sc.cam.parallel and np.any(dep <= 0):
                    continue
                cv.line(to_px(uv), gcol, 1.0, False)

    def draw_cube(self, cv: Canvas):
        vx0, vy0, vx1, vy1 = self.viewport
        s = self.cube
        rect = (vx1 - s * 1.25, vy0 + s * 0.2, vx1 - s * 0.2, vy0 + s * 1.25)
        cube = box((0, 0, 0), (1, 1, 1))
        verts, faces = cube.mesh()
        M = self.scene.cam.view_cube_matrix()
        w = self.scene.cam.w
        uv = verts @ M.T
        lo, hi = uv.min(0), uv.max(0)
        sc = 0.9 * (rect[2] - rect[0]) / float(max(hi - lo))
        cx, cy = (rect[0] + rect[2]) / 2, (rect[1] + rect[3]) / 2
        px = np.stack([cx + sc * (uv[:, 0] - (lo[0] + hi[0]) / 2),
                       cy - sc * (uv[:, 1] - (lo[1] + hi[1]) / 2)], 1)
        self.cube_labels = []
        names = {"+z": "TOP", "-y": "FRONT", "+x": "RIGHT", "-x": "LEFT", "+y": "BACK"}
        for idx, nrm, _ in faces:
            if float(nrm @ w) <= 1e-6:
                continue
            g = int(200 + 40 * float(nrm @ w))
            cv.fill(px[idx], (min(255, g - 10), min(255, g - 4), min(255, g + 6)), None)
            cv.line(px[idx], (90, 95, 110), 1.2)
            key = face_key(nrm)
            if key in names and float(nrm @ w) > 0.25:
                self.cube_labels.append((px[idx].mean(0), names[key]))

    def draw_thumbs(self, cv: Canvas):
        x0, y0, x1, y1 = self.box_rect
        col = self.rng.choice([(228, 238, 250), (250, 240, 212), (232, 246, 232)])
        cv.fill(np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)]), col, None)
        cv.line(np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)]), (40, 40, 40), 2)
        self.thumb_labels = []
        cell = self.thumb
        for k, t in enumerate(self.types):
            part = self.parts[t.instances[0]]
            items = [it for it in self.scene.items if it.part == t.instances[0]]
            order = paint_order(items, self.scene.cam, self.scene.dvec)
            cx0 = x0 + cell * 0.2 + k * cell * 1.05
            rect = (cx0, y0 + cell * 0.08, cx0 + cell * 0.95, y0 + cell * 0.82)
            to_px = fit_transform(items, rect, 0.85)
            look = Look(self.look.fills, self.look.paper, self.look.line,
                        max(1.0, self.look.lw * 0.5), self.look.light, self.look.ambient)
            draw_items(cv, None, items, range(len(items)) if len(items) == 1 else order,
                       to_px, self.scene.cam, look, self.colours, self.names, False)
            self.thumb_labels.append(((cx0 + cell * 0.47, y0 + cell * 0.96), f"{t.qty}x"))
            del part

    # -- overlays ----------------------------------------------------------------------------
    def draw_toy_text(self, draw: ImageDraw.ImageDraw):
        f = font("sans", self.fs * 1.1, True)
        for (x, y), s in self.thumb_labels:
            draw.text((x, y), s, fill=(20, 20, 20), font=f, anchor="mm")
        x1, y0 = self.box_rect[2], self.box_rect[1]
        draw.text((x1 + self.fs * 1.5, y0), str(self.step_no), fill=(20, 20, 20),
                  font=font("sans", self.fs * 4, True))

    def draw_callouts(self, draw: ImageDraw.ImageDraw):
        if self.mode == "none":
            return
        anchors = []
        for k, t in enumerate(self.types):
            pid = self.rng.choice(t.instances)
            a = anchor_of(self.ids, pid)
            if a is not None:
                anchors.append((k, a))
        dx0, _, dx1, _ = self.draw_rect
        cx = (dx0 + dx1) / 2
        x0, y0, x1, y1 = self.call_rect
        sides = {"L": [], "R": []}
        for k, a in anchors:
            sides["L" if a[0] < cx else "R"].append((k, a))
        while abs(len(sides["L"]) - len(sides["R"])) > 2:
            big, small = ("L", "R") if len(sides["L"]) > len(sides["R"]) else ("R", "L")
            mv = min(sides[big], key=lambda e: abs(e[1][0] - cx))
            sides[big].remove(mv)
            sides[small].append(mv)
        f = font(self.family, self.fs)
        fb = font(self.family, self.fs, True)
        r = self.fs * 0.95
        col = self.text_rgb
        lw = max(1, int(round(self.fs / 14)))
        for side, entries in sides.items():
            entries.sort(key=lambda e: e[1][1])
            ys = spread([a[1] for _, a in entries], y0 + r, y1 - r, 2.4 * r)
            for (k, a), y in zip(entries, ys, strict=True):
                if self.mode == "labels":
                    s = self.label_of(self.types[k])
                    tw = text_w(f, s)
                    if side == "L":
                        tx, end = x0, x0 + tw + self.fs * 0.3
                    else:
                        tx, end = x1 - tw, x1 - tw - self.fs * 0.3
                    draw.line([(end, y), a], fill=col, width=lw)
                    draw.text((tx, y), s, fill=col, font=f, anchor="lm")
                else:
                    bx = x0 + r if side == "L" else x1 - r
                    vec = np.array(a) - (bx, y)
                    ln = max(1e-6, float(np.linalg.norm(vec)))
                    start = np.array((bx, y)) + vec / ln * r
                    draw.line([tuple(start), a], fill=col, width=lw)
                    label = str(k + 1) if self.mode != "letters" else "ABCDEFGHJK"[k]
                    if self.mode == "letters" and self.rng.random() < 0.4:
                        draw.rectangle([bx - r, y - r, bx + r, y + r], outline=col, width=lw)
                    else:
                        draw.ellipse([bx - r, y - r, bx + r, y + r], outline=col, width=lw)
                    draw.text((bx, y), label, fill=col, font=fb, anchor="mm")
                dot = max(2, self.fs * 0.18)
                draw.ellipse([a[0] - dot, a[1] - dot, a[0] + dot, a[1] + dot], fill=col)

    def draw_panel(self, draw: ImageDraw.ImageDraw):
        if not self.panel:
            return
        f, fb = font(self.family, self.fs), font(self.family, self.fs, True)
        x0, y0, x1, y1 = self.panel
        col = self.text_rgb
        lw = max(1, int(round(self.fs / 16)))
        if self.mode == "legend" and self.legend_inline:
            s = "   ".join(f"{a} {b}" for a, b in self.panel_lines)
            if text_w(f, s) > x1 - x0:
                f = font(self.family, self.fs * (x1 - x0) / text_w(f, s))
            draw.text((x0, (y0 + y1) / 2), s, fill=col, font=f, anchor="lm")
            return
        rh = self.fs * 1.7
        if self.mode == "table":
            widths = self.table_columns(f)
            rows = [self.table_heads()] + [r[:len(widths)] for r in self.panel_lines]
            tx1 = x0 + sum(widths)
            for i, row in enumerate(rows):
                ty = y0 + i * rh
                draw.rectangle([x0, ty, tx1, ty + rh], outline=col, width=lw)
                cx = x0
                for c, cell in enumerate(row):
                    draw.text((cx + self.fs * 0.6, ty + rh / 2), str(cell), fill=col,
                              font=fb if i == 0 else f, anchor="lm")
                    cx += widths[c]
                    if c < len(row) - 1:
                        draw.line([(cx, ty), (cx, ty + rh)], fill=col, width=lw)
            return
        head = {"legend": self.rng.choice(("PARTS", "Parts list", "KEY")),
                "letters": self.rng.choice(("KEY", "Key", "LEGEND"))}[self.mode]
        draw.text((x0, y0), head, fill=col, font=fb)
        for i, (a, b) in enumerate(self.panel_lines):
            ty = y0 + (i + 1) * rh + self.fs * 0.3
            draw.text((x0, ty), a, fill=col, font=fb)
            draw.text((x0 + self.fs * 2, ty), ("\u2014 " if self.rng.random() < 0.3 else "") + b,
                      fill=col, font=f)

    def draw_cad_chrome(self, im: Image.Image, draw: ImageDraw.ImageDraw):
        rng = self.rng
        c = self.cad
        dark = rng.random() < 0.4
        panel_bg = (45, 47, 52) if dark else (240, 240, 242)
        panel_fg = (220, 222, 228) if dark else (30, 30, 35)
        tb = c["title"]
        draw.rectangle([0, 0, self.w, tb], fill=(32, 34, 40) if dark else (215, 218, 225))
        app = rng.choice(["FormaCAD", "PartStudio", "MechWorks", "Modeler 3D", "SolidSketch"])
        fname = self.scene.noun.replace(" ", "_") + rng.choice((".asm", ".iam", ".step", ".f3d"))
        small = font("sans", tb * 0.55)
        draw.text((tb * 0.5, tb / 2), f"{app} - {fname}", fill=panel_fg, font=small, anchor="lm")
        ty0, ty1 = tb, tb + c["tool"]
        draw.rectangle([0, ty0, self.w, ty1], fill=panel_bg)
        draw.line([(0, ty1), (self.w, ty1)], fill=(150, 150, 155), width=1)
        isz = c["tool"] * 0.62
        x = isz * 0.5
        while x < self.w * 0.7:
            y = (ty0 + ty1) / 2
            colr = rng.choice([(200, 60, 50), (50, 130, 210), (60, 160, 80), (220, 170, 40),
                               (120, 120, 130), (150, 90, 180)])
            shape = rng.randrange(4)
            bb = [x, y - isz / 2, x + isz, y + isz / 2]
            if shape == 0:
                draw.rectangle(bb, outline=colr, width=max(1, int(isz / 10)))
            elif shape == 1:
                draw.ellipse(bb, outline=colr, width=max(1, int(isz / 10)))
            elif shape == 2:
                draw.polygon([(x, y + isz / 2), (x + isz / 2, y - isz / 2),
                              (x + isz, y + isz / 2)], fill=colr)
            else:
                for k in range(3):
                    yy = y - isz / 3 + k * isz / 3
                    draw.line([(x, yy), (x + isz, yy)], fill=colr, width=max(1, int(isz / 9)))
            x += isz * rng.choice((1.5, 1.6, 2.4))
        # model tree
        tw = c["tree"]
        draw.rectangle([0, ty1, tw, self.h], fill=panel_bg)
        draw.line([(tw, ty1), (tw, self.h)], fill=(150, 150, 155), width=1)
        rh = max(14, self.fs * 1.45)
        tf = font("sans", rh * 0.6)
        y = ty1 + rh * 0.4
        draw.text((rh * 0.4, y + rh / 2),
                  rng.choice(("Model", "Assembly", "Browser", "Feature tree")),
                  fill=panel_fg, font=font("sans", rh * 0.65, True), anchor="lm")
        y += rh * 1.2
        draw.text((rh * 0.4, y + rh / 2), "\u25be " + fname, fill=panel_fg, font=tf, anchor="lm")
        y += rh
        pattern = rng.choice(("{N}<{k}>", "{N}_{k:02d}", "{n}-{k}", "{N} ({k})"))
        self.selected = rng.randrange(len(self.parts))
        counts: dict[str, int] = {}
        for i, p in enumerate(self.parts):
            counts[p.name] = counts.get(p.name, 0) + 1
            label = pattern.format(N=p.name.capitalize(), n=p.name, k=counts[p.name])
            if y + rh > self.h - c["status"]:
                break
            if i == self.selected:
                draw.rectangle([2, y, tw - 2, y + rh], fill=(60, 110, 200) if dark else
                               (190, 215, 245))
            ix = rh * 1.1
            draw.rectangle([ix, y + rh * 0.25, ix + rh * 0.5, y + rh * 0.75],
                           outline=panel_fg, width=1)
            draw.text((ix + rh * 0.8, y + rh / 2), label, fill=panel_fg, font=tf, anchor="lm")
            y += rh
        # status bar
        sy = self.h - c["status"]
        draw.rectangle([0, sy, self.w, self.h], fill=panel_bg)
        draw.line([(0, sy), (self.w, sy)], fill=(150, 150, 155), width=1)
        status = rng.choice(["Ready", "Select entities", "Fully defined", "Editing assembly"])
        units = rng.choice(["mm", "MMGS", "inch", "mm, g, s"])
        draw.text((tb * 0.5, sy + c["status"] / 2), f"{status}    Units: {units}    "
                  f"X {rng.uniform(-200, 200):.2f}  Y {rng.uniform(-200, 200):.2f}",
                  fill=panel_fg, font=font("sans", c["status"] * 0.55), anchor="lm")
        # view cube labels
        cf = font("sans", self.cube * 0.095, True)
        for (x, y), s in getattr(self, "cube_labels", []):
            draw.text((x, y), s, fill=(40, 45, 60), font=cf, anchor="mm")
        # selection outline
        mask = (self.ids == self.selected + 1).astype(np.uint8)
        cnts, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        hl = rng.choice([(0, 150, 255), (255, 140, 0), (40, 220, 120)])
        for cnt in cnts:
            if len(cnt) > 2:
                draw.line([tuple(p[0]) for p in cnt] + [tuple(cnt[0][0])], fill=hl,
                          width=max(2, int(self.fs / 7)))


# ----------------------------------------------------------------------------- photo


def photograph(page: Image.Image, rng: random.Random, w: int, h: int) -> Image.Image:
    """A phone photo of the printed page: perspective on a desk, light falloff, blur, noise."""
    desk0 = np.array(rng.choice([(70, 52, 38), (52, 52, 56), (90, 70, 50), (38, 40, 44)]), float)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    grain = cv2.resize(np.array([[rng.uniform(0.8, 1.15) for _ in range(4)] for _ in range(3)],
                                np.float32), (w, h), interpolation=cv2.INTER_CUBIC)
    grain *= cv2.resize(np.array([[rng.uniform(0.96, 1.04) for _ in range(24)]
                                  for _ in range(18)], np.float32), (w, h))
    desk = desk0[None, None, :] * grain[..., None]
    src = np.array(page).astype(np.float32)
    ph, pw = src.shape[:2]
    sc = min(w / pw, h / ph) * rng.uniform(0.8, 0.92)
    cx, cy = w / 2 + rng.uniform(-0.04, 0.04) * w, h / 2 + rng.uniform(-0.04, 0.04) * h
    corners = np.array([(-pw / 2, -ph / 2), (pw / 2, -ph / 2), (pw / 2, ph / 2), (-pw / 2, ph / 2)])
    ang = math.radians(rng.uniform(-5, 5))
    rot = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
    dst = (corners * sc) @ rot.T + (cx, cy)
    dst += np.array([[rng.uniform(-0.035, 0.035) * w, rng.uniform(-0.035, 0.035) * h]
                     for _ in range(4)])
    srcq = np.array([(0, 0), (pw, 0), (pw, ph), (0, ph)], np.float32)
    M = cv2.getPerspectiveTransform(srcq, dst.astype(np.float32))
    warped = cv2.warpPerspective(src, M, (w, h), flags=cv2.INTER_AREA)
    mask = cv2.warpPerspective(np.ones((ph, pw), np.float32), M, (w, h))
    shadow = cv2.GaussianBlur(mask, (0, 0), max(w, h) / 120)
    shadow = np.roll(shadow, (int(h / 150), int(w / 150)), (0, 1))
    desk *= (1 - 0.45 * shadow)[..., None]
    out = desk * (1 - mask[..., None]) + warped * mask[..., None]
    gx, gy = rng.uniform(-1, 1), rng.uniform(-1, 1)
    light = 1 + 0.05 * (gx * (xx / w - 0.5) + gy * (yy / h - 0.5))
    r2 = ((xx / w - 0.5) ** 2 + (yy / h - 0.5) ** 2) / 0.5
    light *= 1 - rng.uniform(0.1, 0.22) * r2
    tint = np.array([1 + rng.uniform(-0.03, 0.03), 1.0, 1 + rng.uniform(-0.03, 0.03)])
    out = out * light[..., None] * tint
    sigma = rng.uniform(0.5, 1.3) * max(w, h) / 1600
    out = cv2.GaussianBlur(out, (0, 0), sigma)
    out += np.random.default_rng(rng.randrange(1 << 30)).normal(0, rng.uniform(2, 6), out.shape)
    return Image.fromarray(np.clip(out, 0, 255).astype(np.uint8))


# ----------------------------------------------------------------------------- main

STYLES = {"manual": 3, "lineart": 2, "blueprint": 2, "paper": 2, "photo": 2, "cad": 2, "toy": 2}


def sheet_size(rng: random.Random, style: str) -> tuple[int, int]:
    long = int(rng.choice([rng.uniform(700, 1100), rng.uniform(1100, 1800),
                           rng.uniform(1100, 1800), rng.uniform(1800, 2800),
                           rng.uniform(2800, 4000)]))
    if style == "cad":
        return long, int(long / rng.choice((1.6, 1.778, 1.5)))
    aspect = rng.choice((1.0, 1.25, 1.333, 1.414, 1.5, 1.6, 1.778))
    short = int(long / aspect)
    return (long, short) if rng.random() < 0.65 else (short, long)


def make_sheet(rng: random.Random) -> tuple[Image.Image, dict, str]:
    style = weighted(rng, STYLES)
    w, h = sheet_size(rng, style)
    if style == "photo":
        inner = rng.choice(("manual", "manual", "paper", "lineart", "toy", "blueprint"))
        pw = max(1100 if inner != "lineart" else 1700, int(max(w, h) * rng.uniform(0.75, 1.0)))
        w, h = max(w, h, pw), min(w, h)
        landscape = rng.random() < 0.5
        page_wh = (pw, int(pw / 1.414)) if landscape else (int(pw / 1.414), pw)
        w, h = max(w, h), int(max(w, h) / 1.333)
        w, h = (w, h) if landscape else (h, w)
        sheet = Sheet(rng, inner, *page_wh)
        im = photograph(sheet.render(), rng, w, h)
    else:
        sheet = Sheet(rng, style, w, h)
        im = sheet.render()
    sc = sheet.scene
    meta = {"title": sheet.title, "task": sheet.task, "view": f"{sc.proj}/{sc.explode}",
            "style": style, "components": [p.name for p in sc.parts],
            "colors": [p.colour for p in sc.parts]}
    big = max(im.size) > 2000
    ext = "jpg" if style == "photo" or rng.random() < (0.8 if big else 0.35) else "png"
    return im, meta, ext, sc.key


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default=str(HERE))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--count", type=int, default=30)
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for i in range(args.count):
        rng = random.Random(args.seed * 100003 + i)
        im, meta, ext, key = make_sheet(rng)
        stem = f"s{args.seed}_{i:02d}_{key}_{meta['style']}"
        if ext == "jpg":
            im.convert("RGB").save(out / f"{stem}.jpg", quality=rng.randint(60, 92))
        else:
            im.save(out / f"{stem}.png", optimize=True)
        (out / f"{stem}.json").write_text(json.dumps(meta, indent=2) + "\n")
        print(stem, im.size, len(meta["components"]))


if __name__ == "__main__":
    main()
