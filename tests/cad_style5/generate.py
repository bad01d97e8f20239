"""Fifth drawing set, held out: exploded views seen through a pinhole camera.

Written for the leader round without reading the other generators; only the rubric's ground
truth format and the colour names of app.vision.colors were used. What is new here: true
perspective (a camera a few product-widths away, so far edges shrink and parallel edges meet),
Liberation fonts, and three looks:

- night: a dark slate page, light hairline outlines, light text and leaders;
- flat: a white page, flat unshaded fills and one-pixel outlines (thin line art with fills);
- shaded: an off-white page, Lambert-shaded faces and medium outlines.

Text is one of: numbered balloons with arrowhead leaders and a parts list (NO. / DESCRIPTION /
QTY, no rules), name labels with arrowhead leaders, or nothing. Products are battery packs,
routers, phones, toolboxes and gearboxes, exploded upwards or sideways.

    python tests/cad_style5/generate.py [OUT_DIR] [--seed N] [--count K]

writes X.png or X.jpg and X.json (components first removed first, the base last; colours).
The committed set is seed 5, twelve sheets.
"""

from __future__ import annotations

import argparse
import json
import math
import random
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, ImageDraw, ImageFont

HERE = Path(__file__).resolve().parent
FONTS = Path("/usr/share/fonts/truetype/liberation")
RGB = {"red": (200, 40, 40), "orange": (235, 130, 30), "yellow": (230, 210, 40),
       "green": (40, 170, 60), "cyan": (40, 190, 200), "blue": (40, 80, 200),
       "purple": (130, 60, 180), "pink": (230, 120, 170), "brown": (120, 75, 40),
       "black": (25, 25, 25), "gray": (110, 110, 115), "silver": (180, 180, 185),
       "white": (240, 240, 240)}
LOOKS = {"night": {"paper": (28, 34, 46), "ink": (225, 230, 235), "line": 1, "shade": True},
         "flat": {"paper": (255, 255, 255), "ink": (20, 20, 20), "line": 1, "shade": False},
         "shaded": {"paper": (246, 244, 238), "ink": (30, 30, 30), "line": 2, "shade": True}}


def _box(name, colour, x, y, z, sx, sy, sz):
    """A part: an axis-aligned box, corner (x, y, z), sizes (sx, sy, sz)."""
    return {"name": name, "colour": colour, "kind": "box", "at": (x, y, z), "size": (sx, sy, sz)}


def _cyl(name, colour, x, y, z, r, h):
    """A part: an upright cylinder, base centre (x, y, z)."""
    return {"name": name, "colour": colour, "kind": "cyl", "at": (x, y, z), "size": (r, r, h)}


def product(rng: random.Random) -> tuple[str, str, list[list[dict]]]:
    """A product's title, task and its layers bottom (the base) first; a layer's parts are
    removed together, one after another."""
    colours = rng.sample([c for c in RGB], 6)
    kind = rng.choice(["pack", "router", "phone", "toolbox", "gearbox"])
    w, d = rng.uniform(8, 12), rng.uniform(5, 8)
    if kind == "pack":
        n = rng.randint(2, 5)
        r = min(w / (2 * n), d / 2) * 0.9
        cells = [_cyl("cell", colours[1], -w / 2 + (2 * k + 1) * w / (2 * n), 0, 0, r, 2.5 * r)
                 for k in range(n)]
        return "BATTERY PACK", "Disassemble the battery pack", [
            [_box("case", colours[0], -w / 2, -d / 2, 0, w, d, 3)], cells,
            [_box("lid", colours[2], -w / 2, -d / 2, 0, w, d, 0.6)]]
    if kind == "router":
        n = rng.randint(2, 4)
        ants = [_box("antenna", colours[3], -w / 2 + 0.6 + k * (w - 1.6) / max(n - 1, 1),
                     d / 2 - 1.2, 0, 0.6, 0.6, 4.5) for k in range(n)]
        return "WI-FI ROUTER", "Disassemble the router", [
            [_box("base", colours[0], -w / 2, -d / 2, 0, w, d, 1.2)],
            [_box("board", colours[1], -w / 2 + 1, -d / 2 + 1, 0, w - 2, d - 2, 0.3)],
            [_box("cover", colours[2], -w / 2, -d / 2, 0, w, d, 1.6)], ants]
    if kind == "phone":
        return "SMARTPHONE", "Take the phone apart", [
            [_box("cover", colours[0], -w / 2, -d / 2, 0, w, d, 0.5)],
            [_box("battery", colours[1], -w / 3, -d / 3, 0, w / 2, 2 * d / 3, 0.6)],
            [_box("board", colours[2], -w / 2 + 0.5, -d / 2 + 0.5, 0, w - 1, d - 1, 0.25)],
            [_box("screen", colours[3], -w / 2, -d / 2, 0, w, d, 0.35)]]
    if kind == "toolbox":
        return "TOOLBOX", "Disassemble the toolbox", [
            [_box("case", colours[0], -w / 2, -d / 2, 0, w, d, 4)],
            [_box("tray", colours[1], -w / 2 + 0.4, -d / 2 + 0.4, 0, w - 0.8, d - 0.8, 1.2)],
            [_box("lid", colours[2], -w / 2, -d / 2, 0, w, d, 0.8)],
            [_box("handle", colours[3], -w / 4, -0.4, 0, w / 2, 0.8, 0.8)]]
    n = rng.randint(2, 3)
    gears = [_cyl("gear", colours[1], -w / 2 + (2 * k + 1) * w / (2 * n), 0, 0,
                  0.8 * w / (2 * n), 0.8) for k in range(n)]
    return "GEARBOX", "Disassemble the gearbox", [
        [_box("housing", colours[0], -w / 2, -d / 2, 0, w, d, 3.5)], gears,
        [_box("cover", colours[2], -w / 2, -d / 2, 0, w, d, 0.6)]]


def _extent(p: dict, axis: int) -> tuple[float, float]:
    """A part's extent along a world axis (0 = x, 2 = z)."""
    at, size = p["at"][axis], p["size"]
    if p["kind"] == "cyl" and axis == 0:
        return at - size[0], at + size[0]
    return at, at + size[axis]


def explode(layers: list[list[dict]], sideways: bool, gap: float) -> list[dict]:
    """Parts placed: each layer moved clear of the one before it, up (+z) or sideways (+x)."""
    axis = 0 if sideways else 2
    placed, level = [], None
    for layer in layers:
        lo = min(_extent(p, axis)[0] for p in layer)
        hi = max(_extent(p, axis)[1] for p in layer)
        shift = 0.0 if level is None else level - lo
        for p in layer:
            q = dict(p)
            at = list(p["at"])
            at[axis] += shift
            q["at"] = tuple(at)
            placed.append(q)
        level = hi + shift + gap
    return placed


class Camera:
    """A pinhole camera looking at `target` from azimuth/elevation at `dist`."""

    def __init__(self, target, az, el, dist, focal):
        self.eye = np.array(target) + dist * np.array(
            [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        f = np.array(target) - self.eye
        self.fwd = f / np.linalg.norm(f)
        self.right = np.cross(self.fwd, [0, 0, 1.0])
        self.right /= np.linalg.norm(self.right)
        self.up = np.cross(self.right, self.fwd)
        self.focal = focal

    def project(self, pts: np.ndarray) -> np.ndarray:
        """Image-plane points (y down) of world points."""
        rel = pts - self.eye
        z = rel @ self.fwd
        return np.stack([self.focal * (rel @ self.right) / z,
                         -self.focal * (rel @ self.up) / z], axis=1)


def faces(p: dict) -> list[tuple[np.ndarray, np.ndarray]]:
    """A part's faces as (world polygon, outward normal)."""
    x, y, z = p["at"]
    if p["kind"] == "box":
        sx, sy, sz = p["size"]
        c = np.array([[x + i * sx, y + j * sy, z + k * sz] for i in (0, 1) for j in (0, 1)
                      for k in (0, 1)])
        quads = [((0, 2, 6, 4), (0, 0, -1)), ((1, 5, 7, 3), (0, 0, 1)), ((0, 1, 3, 2), (-1, 0, 0)),
                 ((4, 6, 7, 5), (1, 0, 0)), ((0, 4, 5, 1), (0, -1, 0)), ((2, 3, 7, 6), (0, 1, 0))]
        return [(c[list(q)], np.array(n, float)) for q, n in quads]
    r, _, h = p["size"]
    t = np.linspace(0, 2 * math.pi, 40, endpoint=False)
    ring = np.stack([x + r * np.cos(t), y + r * np.sin(t), np.full_like(t, z)], axis=1)
    out = [(ring + [0, 0, h], np.array([0, 0, 1.0])), (ring[::-1], np.array([0, 0, -1.0]))]
    for k in range(len(t)):
        a, b = ring[k], ring[(k + 1) % len(t)]
        quad = np.array([a, b, b + [0, 0, h], a + [0, 0, h]])
        out.append((quad, np.array([math.cos(t[k] + math.pi / 40), math.sin(t[k] + math.pi / 40),
                                    0.0])))
    return out


def render(parts, cam, look, size, scale, rng):
    """The figure drawn at `scale` x the sheet size; where each part's top shows (sheet px)."""
    w, h = size
    img = Image.new("RGB", (w * scale, h * scale), look["paper"])
    draw = ImageDraw.Draw(img)
    every = np.concatenate([f[0] for p in parts for f in faces(p)])
    flat = cam.project(every)
    lo, hi = flat.min(axis=0), flat.max(axis=0)
    k = min(0.62 * w / (hi[0] - lo[0]), 0.72 * h / (hi[1] - lo[1])) * scale
    off = np.array([w * scale * 0.5, h * scale * 0.53]) - k * (lo + hi) / 2
    light = np.array([rng.uniform(-0.6, 0.6), rng.uniform(-0.8, -0.2), 1.0])
    light /= np.linalg.norm(light)
    tops = []
    order = sorted(parts, key=lambda p: -np.linalg.norm(_centre(p) - cam.eye))
    for p in order:
        base = np.array(RGB[p["colour"]], float)
        shown = [(poly, n) for poly, n in faces(p) if np.dot(n, poly.mean(axis=0) - cam.eye) < 0]
        if p["kind"] == "cyl":  # the side first, its silhouette, then the cap over it
            shown.sort(key=lambda f: abs(f[1][2]))
        for j, (poly, normal) in enumerate(shown):
            tone = 0.72 + 0.33 * max(0.0, float(normal @ light)) if look["shade"] else 1.0
            fill = tuple(int(v) for v in np.clip(base * tone, 0, 255))
            pts = [tuple(v) for v in cam.project(poly) * k + off]
            side = p["kind"] == "cyl" and abs(normal[2]) < 0.5
            if p["kind"] == "cyl" and not side and j and abs(shown[j - 1][1][2]) < 0.5:
                rim = cam.project(np.concatenate([q for q, _ in faces(p)[:2]])) * k + off
                hull = cv2.convexHull(rim.astype(np.float32)).reshape(-1, 2)
                draw.polygon([tuple(v) for v in hull], outline=look["ink"],
                             width=look["line"] * scale)
            draw.polygon(pts, fill=fill, outline=None if side else look["ink"],
                         width=look["line"] * scale)
        top = faces(p)[1 if p["kind"] == "box" else 0][0].mean(axis=0)
        tops.append((p, cam.project(top[None])[0] * k / scale + off / scale))
    return img, tops


def _centre(p: dict) -> np.ndarray:
    """A part's 3D centre."""
    x, y, z = p["at"]
    sx, sy, sz = p["size"]
    return np.array([x, y, z + sz / 2]) if p["kind"] == "cyl" else \
        np.array([x + sx / 2, y + sy / 2, z + sz / 2])


def _arrow(draw, start, end, ink, width):
    """A leader from start to end with a filled arrowhead at the end."""
    draw.line([start, end], fill=ink, width=width)
    v = np.array(end, float) - np.array(start, float)
    v /= max(np.linalg.norm(v), 1e-6)
    n = np.array([-v[1], v[0]])
    size = 5 * width + 4
    tip = np.array(end, float)
    draw.polygon([tuple(tip), tuple(tip - size * v + 0.4 * size * n),
                  tuple(tip - size * v - 0.4 * size * n)], fill=ink)


def annotate(img, tops, look, mode, title, scale, rng):
    """Title, balloons or labels with leaders, and a parts list."""
    draw = ImageDraw.Draw(img)
    w, h = img.size
    ink = look["ink"]
    px = max(12, w // 70)
    font = ImageFont.truetype(str(FONTS / "LiberationSans-Regular.ttf"), px)
    bold = ImageFont.truetype(str(FONTS / "LiberationSans-Bold.ttf"), int(px * 1.4))
    draw.text((0.04 * w, 0.03 * h), f"{title} - EXPLODED VIEW", fill=ink, font=bold)
    if mode == "none":
        return
    kinds = list(dict.fromkeys(p["name"] for p, _ in tops))
    first = {}
    for p, at in tops:  # one callout per kind of part, on its first copy
        first.setdefault(p["name"], at * scale)
    used = {"left": [], "right": []}
    for kind in kinds:
        at = first[kind]
        side = "left" if at[0] < w / 2 else "right"
        y = float(at[1])
        while any(abs(y - o) < 2.6 * px for o in used[side]):
            y += 2.6 * px
        used[side].append(y)
        x = 0.06 * w if side == "left" else 0.94 * w
        label = str(kinds.index(kind) + 1) if mode == "balloons" else kind.capitalize()
        tw = draw.textlength(label, font=font)
        if mode == "balloons":
            r = 0.9 * px
            draw.ellipse([x - r, y - r, x + r, y + r], outline=ink, width=max(1, scale))
            draw.text((x - tw / 2, y - 0.6 * px), label, fill=ink, font=font)
            start = (x + r if side == "left" else x - r, y)
        else:
            tx = x if side == "left" else x - tw
            draw.text((tx, y - 0.6 * px), label, fill=ink, font=font)
            start = (tx + tw + 0.4 * px if side == "left" else tx - 0.4 * px, y)
        _arrow(draw, start, tuple(at), ink, max(1, scale))
    if mode == "balloons":
        count = {k: sum(p["name"] == k for p, _ in tops) for k in kinds}
        x0, y0 = (0.06 if rng.random() < 0.5 else 0.66) * w, 0.86 * h - 1.5 * px * len(kinds)
        for j, head in enumerate(("NO.", "DESCRIPTION", "QTY")):
            draw.text((x0 + [0, 3, 12][j] * px, y0), head, fill=ink, font=font)
        for i, kind in enumerate(kinds):
            y = y0 + 1.5 * px * (i + 1)
            for j, cell in enumerate((str(i + 1), kind.upper(), str(count[kind]))):
                draw.text((x0 + [0, 3, 12][j] * px, y), cell, fill=ink, font=font)


def sheet(rng: random.Random, index: int, out: Path) -> None:
    """One drawing and its ground truth."""
    title, task, layers = product(rng)
    look_name = rng.choice(list(LOOKS))
    look = LOOKS[look_name]
    if look_name == "night":  # a black part on a dark page: pick another colour
        for layer in layers:
            for p in layer:
                if p["colour"] in ("black", "gray"):
                    p["colour"] = "yellow" if all(q["colour"] != "yellow" for lay in layers
                                                  for q in lay) else "white"
    sideways = rng.random() < 0.3
    parts = explode(layers, sideways, gap=rng.uniform(2.0, 3.5))
    centre = np.mean([_centre(p) for p in parts], axis=0)
    span = float(np.ptp([_centre(p) for p in parts], axis=0).max()) + 10
    cam = Camera(centre, math.radians(rng.uniform(-70, -20)), math.radians(rng.uniform(20, 38)),
                 dist=span * rng.uniform(1.3, 2.0), focal=1.0)
    w = rng.choice([900, 1200, 1600, 2400])
    size = (w, int(w * rng.choice([0.75, 1.0, 1.3])))
    scale = 2
    img, tops = render(parts, cam, look, size, scale, rng)
    mode = rng.choice(["balloons", "labels", "none"])
    annotate(img, tops, look, mode, title, scale, rng)
    img = img.resize(size, Image.LANCZOS)
    removal = [p for layer in reversed(layers[1:]) for p in layer] + layers[0]
    stem = f"t{index:02d}_{look_name}_{mode}_{'side' if sideways else 'up'}"
    truth = {"title": title, "task": task, "style": look_name, "text": mode,
             "components": [p["name"] for p in removal],
             "colors": [p["colour"] for p in removal]}
    if rng.random() < 0.4:
        img.save(out / f"{stem}.jpg", quality=rng.choice([80, 90]))
    else:
        img.save(out / f"{stem}.png")
    (out / f"{stem}.json").write_text(json.dumps(truth, indent=1) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default=str(HERE))
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--count", type=int, default=12)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rng = random.Random(args.seed)
    for i in range(args.count):
        sheet(rng, i, out)


if __name__ == "__main__":
    main()
