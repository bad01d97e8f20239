"""Random exploded products for the segmenter's training sheets: prisms (boxes, cylinders, gears)
stacked along an explode axis, drawn through a random projection with each part's pixels
recorded in an instance map.

Every solid is a prism: a polygon in its own plane extruded along its axis, so a box, a
cylinder and a gear are drawn by one routine. Parts are painted far first, faces of one part
too, so the instance map holds what is seen, as the page does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

PALETTE = [(200, 30, 30), (30, 90, 200), (40, 160, 60), (240, 200, 30), (240, 130, 20),
           (130, 60, 170), (20, 20, 20), (150, 150, 150), (235, 235, 235), (190, 195, 205),
           (120, 80, 40), (30, 180, 190), (230, 100, 160), (90, 60, 30), (60, 60, 70)]


@dataclass
class Solid:
    """One part: a polygon (in the plane across its axis) extruded `height` along its axis."""

    outline: np.ndarray  # (n, 2) in the two world axes across `axis`
    base: np.ndarray  # world point of the outline's origin at the low end of the axis
    height: float
    axis: int  # 0, 1 or 2: the world axis it is extruded along
    rgb: tuple[int, int, int]
    round: bool  # many-sided (a cylinder, a gear): outline only its rims and silhouette
    part: int  # instance id, 1-based

    def corners(self) -> tuple[np.ndarray, np.ndarray]:
        """World points of the low and the high polygon."""
        across = [a for a in range(3) if a != self.axis]
        low = np.tile(self.base, (len(self.outline), 1)).astype(np.float64)
        low[:, across[0]] += self.outline[:, 0]
        low[:, across[1]] += self.outline[:, 1]
        high = low.copy()
        high[:, self.axis] += self.height
        return low, high


def _polygon(kind: str, w: float, d: float, rng: np.random.Generator) -> tuple[np.ndarray, bool]:
    """A box's rectangle, a cylinder's many-gon or a gear's toothed ring, centred on 0."""
    if kind == "box":
        return np.array([[-w, -d], [w, -d], [w, d], [-w, d]]) / 2, False
    n = 28
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = np.ones(n)
    if kind == "gear":
        teeth = int(rng.integers(8, 16))
        n = teeth * 4
        t = np.linspace(0, 2 * np.pi, n, endpoint=False)
        r = np.where((np.arange(n) // 2) % 2 == 0, 1.0, 0.82)
    return np.stack([np.cos(t) * r * w / 2, np.sin(t) * r * d / 2], 1), True


def random_product(rng: np.random.Generator, outlined: bool = True) -> list[Solid]:
    """An exploded product: an optional base, then 1-5 layers above it along the explode axis,
    some of them a row or grid of identical copies touching, some a pair beside each other.
    Copies touch only when `outlined`: drawn without outlines, touching copies would be one
    region nobody could split, so they get a visible gap."""
    up = int(rng.choice([2, 2, 2, 0, 1]))
    across = [a for a in range(3) if a != up]
    solids: list[Solid] = []
    width, depth = rng.uniform(0.7, 1.5), rng.uniform(0.5, 1.2)
    level = 0.0

    def add(kind, w, d, h, cx, cy, rgb):
        outline, rnd = _polygon(kind, w, d, rng)
        base = np.zeros(3)
        base[across[0]], base[across[1]], base[up] = cx, cy, level
        solids.append(Solid(outline, base, h, up, rgb, rnd, len(solids) + 1))

    def colour():
        r, g, b = PALETTE[int(rng.integers(len(PALETTE)))]
        return tuple(int(np.clip(c + rng.normal(0, 14), 0, 255)) for c in (r, g, b))

    if rng.random() < 0.85:
        h = rng.uniform(0.15, 0.7)
        add("cyl" if rng.random() < 0.15 else "box", width, depth, h, 0, 0, colour())
        level += h
    for _ in range(int(rng.integers(1, 6))):
        level += rng.uniform(0.12, 0.6) * (0.3 + width)
        shape = rng.random()
        _layer(rng, add, shape, colour(), width, depth, outlined)
        level += solids[-1].height
    return solids


def _layer(rng: np.random.Generator, add, shape: float, rgb, width: float, depth: float,
           outlined: bool) -> None:
    """One layer of a product, by `shape`: copies, corner posts, a pair, or one part."""
    if shape < 0.4:  # a row or grid of copies, touching or nearly
        kind = rng.choice(["box", "box", "cyl", "gear"])
        nx, ny = int(rng.integers(1, 7)), int(rng.choice([1, 1, 1, 2, 3]))
        nx = max(nx, 2 if ny == 1 else 1)
        gap = 0.0 if rng.random() < 0.7 and outlined else rng.uniform(0.02, 0.06)
        cw, cd = width * rng.uniform(0.6, 1.0) / nx, depth * rng.uniform(0.6, 1.0) / ny
        if kind != "box":
            cw = cd = min(cw, cd)
        h = rng.uniform(0.08, 0.7)
        for i in range(nx):
            for j in range(ny):
                add(kind, cw - gap, cd - gap, h, (i - (nx - 1) / 2) * cw,
                    (j - (ny - 1) / 2) * cd, rgb)
    elif shape < 0.48:  # posts at the corners (legs), overlapping in most views
        kind = rng.choice(["box", "cyl"])
        s, h = rng.uniform(0.05, 0.15) * width, rng.uniform(0.3, 1.0)
        for sx, sy in ((-1, -1), (1, -1), (-1, 1), (1, 1)):
            add(kind, s, s, h, sx * (width - s) / 2, sy * (depth - s) / 2, rgb)
    elif shape < 0.6:  # two small parts side by side (antennas, shafts, brushes)
        kind = rng.choice(["box", "cyl"])
        s, h = rng.uniform(0.05, 0.25) * width, rng.uniform(0.1, 0.8)
        off = rng.uniform(0.15, 0.45) * width
        for sign in (-1, 1):
            add(kind, s, s, h, sign * off, rng.uniform(-0.2, 0.2) * depth, rgb)
    else:  # one part: a lid, board, plate, cap, gear or block
        kind = rng.choice(["box", "box", "box", "cyl", "gear"])
        f = rng.uniform(0.3, 1.05)
        w, d = width * f, depth * rng.uniform(0.3, 1.05)
        if kind != "box":
            w = d = min(w, d)
        h = rng.uniform(0.02, 0.5) * (0.5 + width)
        add(kind, w, d, h, rng.uniform(-0.2, 0.2) * width, rng.uniform(-0.2, 0.2) * depth,
            rgb)


@dataclass
class View:
    """A projection: affine (orthographic, oblique) or a pinhole at a distance."""

    matrix: np.ndarray  # 3x3: rows u, v and the viewing direction (depth grows away)
    distance: float | None  # pinhole distance along the viewing direction, None for affine

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Image-plane (u, v up) and depth of world points."""
        cam = points @ self.matrix.T
        uv, depth = cam[:, :2], cam[:, 2]
        if self.distance is not None:
            uv = uv * (self.distance / np.maximum(depth + self.distance, 1e-3))[:, None]
        return uv, depth

    def faces_viewer(self, normal: np.ndarray, point: np.ndarray) -> bool:
        """Whether a face with this outward normal through this point is seen."""
        if self.distance is None:
            return float(normal @ self.matrix[2]) < -1e-9
        return float(normal @ (point - self._eye())) < -1e-9

    def _eye(self) -> np.ndarray:
        """The pinhole's world position."""
        return np.linalg.solve(self.matrix, np.array([0.0, 0.0, -self.distance]))


def random_view(rng: np.random.Generator) -> View:
    """Isometric-like, dimetric, side-on, oblique or pinhole, looking down at world z: a
    product exploded along x or y is drawn exploded sideways or towards the viewer."""
    kind = rng.choice(["ortho", "ortho", "ortho", "oblique", "pinhole", "side"])
    az = rng.uniform(0, 2 * np.pi)
    el = rng.uniform(0.25, 0.75) if kind != "side" else rng.uniform(0.0, 0.12)
    if kind == "side":
        az = rng.choice([0.0, np.pi / 2, np.pi, 1.5 * np.pi]) + rng.normal(0, 0.05)
    # Look along -y of a frame turned by az about z, tilted down by el; up is world z.
    ca, sa, ce, se = math.cos(az), math.sin(az), math.cos(el), math.sin(el)
    right = np.array([ca, sa, 0.0])
    forward = np.array([-sa * ce, ca * ce, -se])  # viewing direction, into the scene
    upv = np.cross(right, forward)
    m = np.stack([right, upv, forward])
    if kind == "oblique":  # front faces true shape, depth drawn at an angle
        k, a = rng.uniform(0.35, 0.8), rng.uniform(0.4, 1.1) * rng.choice([-1, 1])
        m = np.array([[1.0, k * math.cos(a), 0.0], [0.0, k * math.sin(a), 1.0],
                      [0.0, 1.0, 0.0]])
        m[1, 1] = abs(m[1, 1])
        # The null direction of the 2x3 part is where depth is measured.
        null = np.cross(m[0], m[1])
        m[2] = null if null[1] > 0 else -null
    return View(m, rng.uniform(3.0, 8.0) if kind == "pinhole" else None)


@dataclass
class Look:
    """How faces are filled and outlined."""

    fill: str  # lambert, flat, tones (by face direction), white (line art), gradient
    line_width: int  # px at the drawing's scale; 0 for none
    line_rgb: tuple[int, int, int] | None  # None: a darker tone of the face
    paper_rgb: tuple[int, int, int]
    light: np.ndarray  # unit vector towards the light


def _faces(solid: Solid) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """The prism's faces: (world polygon, outward normal, 'cap' or 'side')."""
    low, high = solid.corners()
    axis = np.zeros(3)
    axis[solid.axis] = 1.0
    faces = [(low[::-1], -axis, "cap"), (high, axis, "cap")]
    centre = low.mean(0)
    for i in range(len(low)):
        j = (i + 1) % len(low)
        quad = np.stack([low[i], low[j], high[j], high[i]])
        edge = low[j] - low[i]
        normal = np.cross(edge, axis)
        if normal @ (low[i] - centre) < 0:
            normal = -normal
        faces.append((quad, normal / max(np.linalg.norm(normal), 1e-9), "side"))
    return faces


def _tone(look: Look, rgb: tuple[int, int, int], normal: np.ndarray, kind: str) -> np.ndarray:
    """The colour a face is filled with."""
    base = np.array(rgb, np.float32)
    if look.fill == "white":
        return np.array(look.paper_rgb, np.float32)
    if look.fill == "flat":
        return base
    if look.fill == "tones":
        return base * (1.0 if kind == "cap" and normal[2] > 0 else 0.8 if abs(normal[0]) > 0.5
                       else 0.65)
    lam = 0.45 + 0.55 * max(0.0, float(normal @ look.light))
    return np.clip(base * lam, 0, 255)


def draw_solids(page: np.ndarray, ids: np.ndarray, solids: list[Solid], view: View,
                look: Look, box: tuple[int, int, int, int],
                rng: np.random.Generator) -> None:
    """Paint the solids into `page` (H x W x 3 uint8) and their ids into `ids`, fitted to `box`
    (x0, y0, x1, y1) of the page."""
    points = np.concatenate([np.concatenate(s.corners()) for s in solids])
    uv, _ = view.project(points)
    lo, hi = uv.min(0), uv.max(0)
    scale = min((box[2] - box[0]) / max(hi[0] - lo[0], 1e-6),
                (box[3] - box[1]) / max(hi[1] - lo[1], 1e-6))
    centre = np.array([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2])

    def to_px(world: np.ndarray) -> np.ndarray:
        p, _ = view.project(world)
        p = (p - (lo + hi) / 2) * scale
        return np.stack([centre[0] + p[:, 0], centre[1] - p[:, 1]], 1)

    def depth_of(world: np.ndarray) -> float:
        return float(view.project(world)[1].mean())

    order = sorted(solids, key=lambda s: -depth_of(np.concatenate(s.corners())))
    for solid in order:
        seen = [(poly, n, k) for poly, n, k in _faces(solid)
                if view.faces_viewer(n, poly.mean(0))]
        seen.sort(key=lambda f: -depth_of(f[0]))
        outlines = []
        for poly, normal, kind in seen:
            px = np.round(to_px(poly) * 4).astype(np.int32)
            colour = _tone(look, solid.rgb, normal, kind)
            if look.fill == "gradient":
                _fill_gradient(page, px, colour, rng)
            else:
                cv2.fillPoly(page, [px], colour.tolist(), cv2.LINE_AA, shift=2)
            cv2.fillPoly(ids, [px], int(solid.part), cv2.LINE_8, shift=2)
            if kind == "cap" or not solid.round:
                outlines.append((px, colour))
        if solid.round and look.line_width:
            hull = cv2.convexHull(np.round(to_px(np.concatenate(solid.corners())) * 4)
                                  .astype(np.int32))
            outlines.append((hull, np.array(solid.rgb, np.float32)))
        for px, colour in outlines:
            if look.line_width:
                line = look.line_rgb if look.line_rgb is not None else (colour * 0.35).tolist()
                cv2.polylines(page, [px], True, line, look.line_width, cv2.LINE_AA, shift=2)
        top = [f for f in seen if f[2] == "cap" and f[1][2] > 0.5]
        if top and rng.random() < 0.3:
            _decorate(page, np.round(to_px(top[0][0])).astype(np.int32), solid.rgb, rng)


def _fill_gradient(page: np.ndarray, px: np.ndarray, colour: np.ndarray,
                   rng: np.random.Generator) -> None:
    """A face shaded from one end to the other, as renderers and some manuals draw them."""
    x, y, w, h = cv2.boundingRect(px // 4)
    if w < 2 or h < 2:
        cv2.fillPoly(page, [px], colour.tolist(), cv2.LINE_AA, shift=2)
        return
    x1, y1 = min(x + w, page.shape[1]), min(y + h, page.shape[0])
    x, y = max(x, 0), max(y, 0)
    if x1 <= x or y1 <= y:
        return
    mask = np.zeros((y1 - y, x1 - x), np.uint8)
    cv2.fillPoly(mask, [px - np.array([x * 4, y * 4])], 1, cv2.LINE_8, shift=2)
    ramp = np.linspace(rng.uniform(0.7, 1.0), rng.uniform(1.0, 1.3), y1 - y)[:, None, None]
    region = page[y:y1, x:x1]
    ys = np.nonzero(mask)[0]
    region[mask > 0] = np.clip(colour * ramp[ys, 0], 0, 255).astype(np.uint8)


def _decorate(page: np.ndarray, top: np.ndarray, rgb: tuple[int, int, int],
              rng: np.random.Generator) -> None:
    """Details drawn on a top face, part of the same part: holes, ribs, a label, a + sign."""
    x, y, w, h = cv2.boundingRect(top)
    if w < 12 or h < 8:
        return
    dark = (np.array(rgb, np.float32) * rng.uniform(0.2, 0.6)).tolist()
    cx, cy = x + w // 2, y + h // 2
    kind = rng.integers(4)
    if kind == 0:
        for _ in range(int(rng.integers(1, 5))):
            px, py = int(x + rng.uniform(0.25, 0.75) * w), int(y + rng.uniform(0.3, 0.7) * h)
            cv2.ellipse(page, (px, py), (max(1, w // 14), max(1, h // 14)), 0, 0, 360, dark, -1)
    elif kind == 1:
        for i in range(int(rng.integers(3, 8))):
            f = 0.25 + 0.5 * i / 7
            cv2.line(page, (int(x + f * w), int(y + 0.35 * h)), (int(x + f * w + 0.1 * w),
                     int(y + 0.65 * h)), dark, 1, cv2.LINE_AA)
    elif kind == 2:
        cv2.rectangle(page, (cx - w // 6, cy - h // 8), (cx + w // 6, cy + h // 8),
                      (245, 245, 240), -1)
        cv2.putText(page, "LiIon", (cx - w // 7, cy + h // 16), cv2.FONT_HERSHEY_PLAIN,
                    max(0.5, w / 150), dark, 1, cv2.LINE_AA)
    else:
        s = max(2, min(w, h) // 6)
        cv2.line(page, (cx - s, cy), (cx + s, cy), dark, max(1, s // 3), cv2.LINE_AA)
        cv2.line(page, (cx, cy - s), (cx, cy + s), dark, max(1, s // 3), cv2.LINE_AA)
