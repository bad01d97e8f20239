"""Exploded-view drawings of a product spec, and the ground truth a decoder should read from them.

Pure numpy/OpenCV/Pillow (no pybullet). Every part is a box placed at its product-frame position,
then the assembly is pulled apart: parts at the same stacking level are pushed sideways along the
screen's horizontal axis until their outlines no longer touch, and each level is lifted along z
until it clears everything below it with a visible gap. The layout is computed in projected
(screen) units, so the gaps hold in every view. The brightest visible face of a box is painted in
the part's exact `COLOR_RGB` (so a decoder naming that face gets the part's colour name); the other
faces are darker shades of the same hue.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, ImageColor, ImageDraw, ImageFont

from app.sim.products import PartSpec, ProductSpec, get_product
from app.vision.colors import COLOR_RGB

VIEWS = ("isometric", "front", "perspective")
OUTLINE = (35, 35, 42)
OUTLINE_ON_DARK = (120, 120, 128)  # edges of near-black parts stay visible
GUIDE = (110, 110, 125)
TEXT = (40, 40, 50)
GRADIENT_DEFAULT = ((250, 251, 255), (200, 210, 228))
# Shade per face axis, brightest first: top (z), then the y face, then the x face.
FACE_SHADES = (1.0, 0.8, 0.62)
_SUBPIX = 4  # cv2 drawing with 4 fractional bits for smooth edges
_PERSPECTIVE_DISTANCE = 3.0  # camera distance in scene radii: a mild, natural perspective

# Box faces as (axis, sign, corner indices in winding order); corner i has bits (x, y, z).
_FACES = (
    (2, 1, (1, 3, 7, 5)), (2, -1, (0, 4, 6, 2)),
    (1, -1, (0, 1, 5, 4)), (1, 1, (2, 6, 7, 3)),
    (0, 1, (4, 5, 7, 6)), (0, -1, (0, 2, 3, 1)),
)
_CORNER_SIGNS = np.array([[(i >> 2) & 1, (i >> 1) & 1, i & 1] for i in range(8)], float) - 0.5


@dataclass(frozen=True)
class _Camera:
    """A view direction with its screen axes; `toward` points from the scene to the camera."""

    toward: np.ndarray
    right: np.ndarray
    up: np.ndarray
    perspective: bool

    @property
    def forward(self) -> np.ndarray:
        return -self.toward


def _camera(view: str) -> _Camera:
    """Screen axes for a named view; z always projects to screen-up."""
    if view == "front":
        toward = np.array([0.0, -1.0, 0.0])
    elif view in ("isometric", "perspective"):
        toward = np.array([1.0, -1.0, 1.0]) / np.sqrt(3.0)
    else:
        raise ValueError(f"unknown view {view!r}; expected one of {VIEWS}")
    forward = -toward
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return _Camera(toward, right, up, perspective=view == "perspective")


def _corners(centre: np.ndarray, size: np.ndarray) -> np.ndarray:
    """The 8 corners of an axis-aligned box, indexed by (x, y, z) bits."""
    return centre + _CORNER_SIGNS * size


def _ortho(cam: _Camera, pts: np.ndarray) -> np.ndarray:
    """Orthographic screen coordinates (u right, v up) in metres."""
    return np.stack([pts @ cam.right, pts @ cam.up], axis=-1)


def _levels(product: ProductSpec) -> dict[str, int]:
    """Stacking level of each part: 0 for the base, 1 + the highest support otherwise."""
    memo: dict[str, int] = {}

    def level(p: PartSpec) -> int:
        if p.id not in memo:
            memo[p.id] = 1 + max((level(product.part(s)) for s in p.rests_on), default=-1)
        return memo[p.id]

    for p in product.parts:
        level(p)
    return memo


def _separated(a: np.ndarray, b: np.ndarray, margin: float) -> bool:
    """Separating-axis test of two convex 2-D point sets, with a required gap."""
    for poly in (a, b):
        hull = cv2.convexHull(poly.astype(np.float32)).reshape(-1, 2).astype(float)
        edges = np.roll(hull, -1, axis=0) - hull
        for ex, ey in edges:
            n = np.array([-ey, ex])
            norm = np.linalg.norm(n)
            if norm < 1e-12:
                continue
            pa, pb = a @ (n / norm), b @ (n / norm)
            if pa.max() + margin <= pb.min() or pb.max() + margin <= pa.min():
                return True
    return False


def _explode(product: ProductSpec, cam: _Camera) -> dict[str, np.ndarray]:
    """Exploded centre of every part: same-level parts spread sideways, levels lifted apart."""
    levels = _levels(product)
    centre = {p.id: np.array(p.position, float) for p in product.parts}
    size = {p.id: np.array(p.size, float) for p in product.parts}
    extent = max(max(p.size[0], p.size[1]) for p in product.parts)
    margin = 0.08 * extent

    def screen(pid: str) -> np.ndarray:
        return _ortho(cam, _corners(centre[pid], size[pid]))

    by_level: dict[int, list[str]] = {}
    for p in product.parts:
        by_level.setdefault(levels[p.id], []).append(p.id)

    # Sideways: push along screen-right until each part clears the ones placed before it.
    for ids in by_level.values():
        if len(ids) < 2:
            continue
        ids.sort(key=lambda i: (float(centre[i] @ cam.right), float(centre[i] @ cam.forward)))
        before = np.mean([centre[i] for i in ids], axis=0)
        for k, pid in enumerate(ids):
            for _ in range(400):
                if all(_separated(screen(pid), screen(q), margin) for q in ids[:k]):
                    break
                centre[pid] = centre[pid] + cam.right * (margin / 2)
        drift = np.mean([centre[i] for i in ids], axis=0) - before
        drift[2] = 0.0  # recentre the level over its supports, but only sideways
        for pid in ids:
            centre[pid] = centre[pid] - drift

    # Upwards: lift each level (and everything above it) until it clears all lower levels.
    up_per_z = float(cam.up[2])
    for lv in sorted(by_level)[1:]:
        below = np.concatenate([screen(i) for j, ids in by_level.items() if j < lv for i in ids])
        here = np.concatenate([screen(i) for i in by_level[lv]])
        need = below[:, 1].max() + 2.5 * margin - here[:, 1].min()
        if need > 0:
            for j, ids in by_level.items():
                if j >= lv:
                    for pid in ids:
                        centre[pid] = centre[pid] + np.array([0.0, 0.0, need / up_per_z])
    return centre


def _shade(rgb: tuple[int, int, int], factor: float) -> tuple[int, int, int]:
    """A face tone; near-black colours are lifted a little so their faces stay distinguishable."""
    base = np.array(rgb, float)
    if base.max() < 50:
        base = base * (48.0 / max(base.max(), 1.0))
    return tuple(int(round(c)) for c in np.clip(base * factor, 0, 255))


def _background(spec: str, width: int, height: int) -> np.ndarray:
    """A plain colour (any PIL colour string) or 'gradient[:top,bottom]' as an RGB array."""
    if spec.startswith("gradient"):
        _, _, colours = spec.partition(":")
        top, bottom = ([ImageColor.getrgb(c.strip()) for c in colours.split(",")]
                       if colours else GRADIENT_DEFAULT)
        t = np.linspace(0.0, 1.0, height)[:, None, None]
        rows = (1 - t) * np.array(top[:3], float) + t * np.array(bottom[:3], float)
        return np.repeat(rows, width, axis=1).round().astype(np.uint8)
    rgb = ImageColor.getrgb(spec)[:3]
    return np.full((height, width, 3), rgb, np.uint8)


def _dashed(img: np.ndarray, p0: np.ndarray, p1: np.ndarray, dash: float = 9.0,
            gap: float = 6.0) -> None:
    """A thin dashed line from p0 to p1 (pixels)."""
    length = float(np.linalg.norm(p1 - p0))
    if length < 1:
        return
    step = (p1 - p0) / length
    s = 0.0
    while s < length:
        a, b = p0 + step * s, p0 + step * min(s + dash, length)
        cv2.line(img, _fix(a), _fix(b), GUIDE, 1, cv2.LINE_AA, _SUBPIX)
        s += dash + gap


def _fix(p: np.ndarray) -> tuple[int, int]:
    """A point in cv2's fixed-point pixel coordinates."""
    return int(round(p[0] * (1 << _SUBPIX))), int(round(p[1] * (1 << _SUBPIX)))


def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """Pillow's bundled font, so rendering does not depend on system fonts."""
    return ImageFont.load_default(size=size)


@dataclass(frozen=True)
class _Screen:
    """Where the drawing's points land on the canvas: the projection (orthographic, or in
    perspective from `eye`) to screen units, then the fit of [lo, hi] at `scale` from
    `origin` (pixels, v down)."""

    cam: _Camera
    eye: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    scale: float
    origin: np.ndarray

    def to_px(self, pts: np.ndarray) -> np.ndarray:
        """Pixel coordinates of world points."""
        q = _project(self.cam, self.eye, pts)
        return np.stack([self.origin[0] + (q[..., 0] - self.lo[0]) * self.scale,
                         self.origin[1] + (self.hi[1] - q[..., 1]) * self.scale], axis=-1)

    def depth(self, centre: np.ndarray) -> float:
        """How far a point is from the viewer (the painter's order: farthest first)."""
        if self.cam.perspective:
            return float(np.linalg.norm(centre - self.eye))
        return float(centre @ self.cam.forward)


def _project(cam: _Camera, eye: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Screen units (v up); perspective uses a camera at `eye` on the same view direction."""
    if not cam.perspective:
        return _ortho(cam, pts)
    rel = pts - eye
    depth = (rel @ cam.forward)[..., None]
    return np.stack([rel @ cam.right, rel @ cam.up], axis=-1) / depth


def _fit(cam: _Camera, everything: np.ndarray, width: int, height: int, title_h: int,
         label_w: int) -> _Screen:
    """The screen that fits every point into the canvas below the title, leaving label_w
    pixels on the right for labels."""
    target = (everything.min(0) + everything.max(0)) / 2
    eye = target + cam.toward * _PERSPECTIVE_DISTANCE * np.linalg.norm(np.ptp(everything, 0))
    pad = max(16, min(width, height) // 24)
    uv = _project(cam, eye, everything)
    lo, hi = uv.min(0), uv.max(0)
    span = np.maximum(hi - lo, 1e-9)
    avail = np.array([width - 2 * pad - label_w, height - title_h - 2 * pad], float)
    scale = float(min(avail / span))
    origin = np.array([pad + (avail[0] - span[0] * scale) / 2,
                       title_h + pad + (avail[1] - span[1] * scale) / 2])
    return _Screen(cam, eye, lo, hi, scale, origin)


def _draw_guides(img: np.ndarray, product: ProductSpec, centres: dict[str, np.ndarray],
                 to_px) -> None:
    """Dashed lines from each part down to its first support (drawn first, so the parts hide
    them and they show only in the gaps)."""
    for p in product.parts:
        for sid in p.rests_on[:1]:
            s = product.part(sid)
            a = centres[p.id] - [0, 0, p.size[2] / 2]
            b = centres[sid] + [0, 0, s.size[2] / 2]
            _dashed(img, to_px(a), to_px(b))


def _png(img: np.ndarray) -> bytes:
    """An RGB image as PNG bytes."""
    out = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    ok, png = cv2.imencode(".png", out, [cv2.IMWRITE_PNG_COMPRESSION, 3])
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return png.tobytes()


def render_exploded(product: ProductSpec, *, width: int = 1024, height: int = 768,
                    view: str = "isometric", background: str = "white",
                    labels: bool = True) -> bytes:
    """The product's exploded-view drawing as PNG bytes."""
    cam = _camera(view)
    centres = _explode(product, cam)
    parts = list(product.parts)
    corners = {p.id: _corners(centres[p.id], np.array(p.size, float)) for p in parts}
    title_h = max(40, height // 12)
    screen = _fit(cam, np.concatenate(list(corners.values())), width, height, title_h,
                  int(width * 0.14) if labels else 0)
    img = np.ascontiguousarray(_background(background, width, height))
    _draw_guides(img, product, centres, screen.to_px)
    for p in sorted(parts, key=lambda p: screen.depth(centres[p.id]), reverse=True):
        _draw_box(img, p, centres[p.id], corners[p.id], cam, screen.eye, screen.to_px)
    pil = Image.fromarray(img)
    draw = ImageDraw.Draw(pil)
    if labels:
        _draw_labels(draw, product, _levels(product), corners, screen.to_px, width, height)
    font = _font(max(14, height // 28))
    draw.text((width / 2, title_h / 2 + 4), product.title, fill=TEXT, font=font, anchor="mm")
    return _png(np.asarray(pil))


def _draw_box(img: np.ndarray, part: PartSpec, centre: np.ndarray, corners: np.ndarray,
              cam: _Camera, eye: np.ndarray, to_px) -> None:
    """Fill the visible faces of one box in its shades and outline them."""
    rgb = COLOR_RGB[part.color]
    outline = OUTLINE_ON_DARK if max(rgb) < 60 else OUTLINE
    size = np.array(part.size, float)
    visible = []
    for axis, sign, idx in _FACES:
        normal = np.zeros(3)
        normal[axis] = sign
        face_centre = centre + normal * size / 2
        look = (eye - face_centre) if cam.perspective else cam.toward
        if float(look @ normal) > 1e-6:
            visible.append((axis, idx))
    # The brightest visible face gets the exact colour: z faces first, then y, then x.
    visible.sort(key=lambda f: (2, 1, 0).index(f[0]))
    polys = []
    for rank, (_, idx) in enumerate(visible):
        poly = np.array([_fix(q) for q in to_px(corners[list(idx)])], np.int32)
        cv2.fillPoly(img, [poly], _shade(rgb, FACE_SHADES[min(rank, 2)]), cv2.LINE_AA, _SUBPIX)
        polys.append(poly)
    cv2.polylines(img, polys, True, outline, 2, cv2.LINE_AA, _SUBPIX)


def _draw_labels(draw: ImageDraw.ImageDraw, product: ProductSpec, levels: dict[str, int],
                 corners: dict[str, np.ndarray], to_px, width: int, height: int) -> None:
    """One label per stacking level ('cell x2'), right of the level, with a leader line."""
    font = _font(max(12, height // 42))
    for lv in sorted(set(levels.values())):
        ids = [p.id for p in product.parts if levels[p.id] == lv]
        px = {i: to_px(corners[i]) for i in ids}
        names: dict[str, int] = {}
        for i in ids:
            names[product.part(i).name] = names.get(product.part(i).name, 0) + 1
        text = ", ".join(n if k == 1 else f"{n} x{k}" for n, k in names.items())
        right_id = max(ids, key=lambda i: px[i][:, 0].max())
        pts = px[right_id]
        anchor = pts[pts[:, 0] >= pts[:, 0].max() - 1].mean(axis=0)  # mid of a vertical edge
        x = min(max(p[:, 0].max() for p in px.values()) + 24, width - 8)
        draw.line([tuple(anchor + [4, 0]), (x - 4, anchor[1])], fill=GUIDE, width=1)
        draw.text((x, anchor[1]), text, fill=TEXT, font=font, anchor="lm")


def cad_ground_truth(product: ProductSpec) -> dict:
    """What a correct decoder reads from the drawing: names and colours top first, base last."""
    order = product.removal_order()
    ids = [*order, product.base.id]
    return {
        "product": product.name,
        "title": product.title,
        "task": product.task,
        "components": [product.part(i).name for i in ids],
        "colors": [product.part(i).color for i in ids],
        "ids": ids,
        "order": order,
        "base": product.base.id,
    }


def write_drawing(product: ProductSpec, out_dir: str | Path, *, stem: str | None = None,
                  **render_kw) -> tuple[Path, Path]:
    """Write `<stem>.png` (the drawing) and `<stem>.json` (its ground truth) into out_dir;
    the stem defaults to the product's name."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = stem or product.name
    png_path, json_path = out / f"{stem}.png", out / f"{stem}.json"
    png_path.write_bytes(render_exploded(product, **render_kw))
    truth = {**cad_ground_truth(product), "render": render_kw}
    json_path.write_text(json.dumps(truth, indent=2) + "\n")
    return png_path, json_path


if __name__ == "__main__":  # python -m app.sim.cad SB out/ [view]
    name, target_dir = sys.argv[1], sys.argv[2]
    kw = {"view": sys.argv[3]} if len(sys.argv) > 3 else {}
    for path in write_drawing(get_product(name), target_dir, **kw):
        print(path)
