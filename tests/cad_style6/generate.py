"""Sixth drawing set: exploded views of boxes and cylinders in random looks, seen at random.

Written for issue 28 without reading the other generators or the decoder; only the rubric's
ground-truth format (app/sim/cad_eval.py) and the colour names of app/vision/colors.py were
used. Every sheet draws a product (a battery pack, a router, a toolbox, a drawer cabinet, a fan
unit, a gearbox) as a stack of axis-aligned boxes and cylinders along a random explode axis (up,
sideways or forward), projected orthographically at a random azimuth and elevation, obliquely,
or through a pinhole camera; identical copies sit touching side by side. Looks: paper, dark (a
night background, light outlines), gradient (a graded backdrop of any brightness), flat (no
shading, heavy outlines), lineart (white faces, colours only in the parts list) and photo (the
page warped onto a desk, blurred, noisy, JPEG). Text: none, balloons with a parts list (item,
name, quantity, colour), or name labels on leaders.

    python tests/cad_style6/generate.py [OUT_DIR] [--seed N] [--count K]
"""

from __future__ import annotations

import argparse
import json
import random
import sys
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, ImageDraw, ImageFont

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))
sys.path.insert(0, str(HERE))
from shapes import box_faces, camera, cyl_faces, product, solids  # noqa: E402

from app.vision.colors import COLOR_RGB  # noqa: E402

FONTS = [Path("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"),
         Path("/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf"),
         Path("/usr/share/fonts/truetype/dejavu/DejaVuSansCondensed-Bold.ttf")]
LOOKS = ["paper", "dark", "gradient", "flat", "lineart", "photo"]
TEXTS = ["none", "list", "labels"]
EXPLODES = ["up", "up", "side", "forward"]


def colour_layers(rng: random.Random, layers: list[dict], avoid: set[str]) -> None:
    """Give each layer its own colour name (copies share theirs), none of `avoid`."""
    names = [c for c in COLOR_RGB if c not in avoid]
    for layer, colour in zip(layers, rng.sample(names, len(layers)), strict=False):
        layer["colour"] = colour


# ------------------------------------------------------------------------------- drawing


def shade(rgb, normal, light, look) -> tuple[int, int, int]:
    """The face colour: the brightest face is the colour itself, others darker."""
    if look in ("flat", "lineart"):
        return (255, 255, 255) if look == "lineart" else rgb
    k = 0.55 + 0.45 * max(0.0, float(normal @ light))
    return tuple(int(c * k) for c in rgb)


def draw_solids(img, solid_list, project, view, look, style) -> dict[int, list]:
    """Paint the solids far first; returns each solid's projected points (for leaders)."""
    light = style["light"]
    order = sorted(range(len(solid_list)),
                   key=lambda i: -project((solid_list[i]["lo"] + solid_list[i]["hi"]) / 2)[0, 2])
    where = {}
    style["ids"] = np.zeros(img.shape[:2], np.int32)  # which solid each pixel shows (1-based)
    for i in order:
        s = solid_list[i]
        rgb = COLOR_RGB[s["colour"]]
        faces = box_faces(s["lo"], s["hi"]) if s["kind"] == "box" else \
            cyl_faces(s["lo"], s["hi"], s["axis"])
        pts_all = []
        for face in faces:
            quad, normal = face[0], face[1]
            if normal @ view <= 1e-6:
                continue
            pts = style["xy"](project(quad))
            pts_all.append(pts)
            fill = shade(rgb, normal, light, look)
            cv2.fillPoly(img, [pts], fill, cv2.LINE_AA)
            cv2.fillPoly(style["ids"], [pts], i + 1)
            if s["kind"] == "box" or face[2]:
                cv2.polylines(img, [pts], True, style["line"], style["weight"], cv2.LINE_AA)
        if s["kind"] == "cyl" and pts_all:
            hull = cv2.convexHull(np.concatenate(pts_all))
            cv2.polylines(img, [hull], True, style["line"], style["weight"], cv2.LINE_AA)
        where[i] = np.concatenate(pts_all)
    return where


def backdrop(rng: random.Random, look: str, w: int, h: int) -> tuple[np.ndarray, tuple, tuple]:
    """The page (HxWx3 uint8), its outline colour and its text colour."""
    if look == "dark":
        base = np.array([rng.randint(15, 45), rng.randint(20, 50), rng.randint(35, 75)])
        img = np.tile(base, (h, w, 1))
        line = tuple(rng.randint(200, 240) for _ in range(3))
        return img.astype(np.uint8), line, line
    if look == "gradient":
        a = np.array([rng.randint(180, 250) for _ in range(3)], float)
        b = np.array([rng.randint(60, 170) for _ in range(3)], float)
        t = np.linspace(0, 1, h)[:, None, None] if rng.random() < 0.5 else \
            np.linspace(0, 1, w)[None, :, None]
        img = np.broadcast_to(a + (b - a) * t, (h, w, 3))
        return np.ascontiguousarray(img).astype(np.uint8), (20, 20, 25), (15, 15, 20)
    tone = rng.randint(236, 255)
    img = np.full((h, w, 3), tone, np.uint8)
    img[..., 2] = max(0, tone - rng.randint(0, 10))
    return img, (20, 20, 20), (10, 10, 10)


def font(rng: random.Random, size: int) -> ImageFont.FreeTypeFont:
    """A random font of the given size."""
    return ImageFont.truetype(str(rng.choice(FONTS)), size)


def items(layers: list[dict]) -> list[tuple[int, dict]]:
    """Parts-list items, the first part off first: (item number, layer)."""
    return list(enumerate(reversed(layers), start=1))


def visible_point(ids: np.ndarray, members: list[int]) -> np.ndarray:
    """The pixel deepest inside what can be seen of one of the parts (a leader ends there)."""
    seen = np.isin(ids, [m + 1 for m in members]).astype(np.uint8)
    dist = cv2.distanceTransform(np.pad(seen, 1), cv2.DIST_L2, 3)[1:-1, 1:-1]
    y, x = np.unravel_index(int(np.argmax(dist)), dist.shape)
    return np.array([x, y])


def annotate(rng, img, layers, solid_list, where, mode, ink, look, ids) -> np.ndarray:
    """Balloons with a parts list, or name labels, with leaders to each part."""
    if mode == "none":
        return img
    h, w = img.shape[:2]
    pil = Image.fromarray(img)
    pen = ImageDraw.Draw(pil)
    size = max(14, h // 45)
    face = font(rng, size)
    xs = np.concatenate(list(where.values()))[:, 0]
    left, right = int(xs.min()), int(xs.max())
    taken: dict[bool, list[int]] = {True: [], False: []}  # label rows used, left and right
    for number, layer in items(layers):
        index = len(layers) - number
        members = [i for i, s in enumerate(solid_list) if s["layer"] == index]
        tip = visible_point(ids, members)
        on_left = tip[0] < (left + right) / 2 if rng.random() < 0.8 else rng.random() < 0.5
        x = max(size * 2, left - size * 5) if on_left else min(right + size * 3, w - size * 9)
        y = int(np.clip(tip[1] + rng.randint(-size, size), size * 2, h - size * 2))
        while any(abs(y - other) < 2.2 * size for other in taken[on_left]):  # no overprint
            y += int(2.2 * size) if y < h - 4 * size else -int(6 * size)
        taken[on_left].append(y)
        if mode == "list":
            r = int(size * 0.9)
            pen.line([(x, y), tuple(tip)], fill=ink, width=1)
            pen.ellipse([x - r, y - r, x + r, y + r], outline=ink, width=2,
                        fill=tuple(int(c) for c in img[y, x]))
            pen.text((x, y), str(number), fill=ink, font=face, anchor="mm")
        else:
            text = layer["name"].upper() if rng.random() < 0.5 else layer["name"].title()
            if layer["copies"] > 1 and rng.random() < 0.5:
                text += f" ({layer['copies']}x)"
            box = pen.textbbox((x, y), text, font=face, anchor="rm" if on_left else "lm")
            shift = max(0, 6 - box[0]) - max(0, box[2] - (w - 6))  # the whole label on the page
            x, box = x + shift, (box[0] + shift, box[1], box[2] + shift, box[3])
            pen.line([(box[2] + 3 if on_left else box[0] - 3, y), tuple(tip)], fill=ink, width=1)
            pen.text((x, y), text, fill=ink, font=face, anchor="rm" if on_left else "lm")
        pen.ellipse([tip[0] - 3, tip[1] - 3, tip[0] + 3, tip[1] + 3], fill=ink)
    if mode == "list" or look == "lineart":
        parts_list(rng, pen, layers, ink, (int(w * 0.7), int(h * 0.08)), size)
    return np.array(pil)


def parts_list(rng, pen, layers, ink, at, size) -> None:
    """A parts list: ITEM, NAME, QTY and COLOUR columns, ruled or not."""
    face = font(rng, int(size * 0.85))
    cols = [0, int(size * 2.6), int(size * 8.5), int(size * 10.8)]
    rows = [("ITEM", "PART", "QTY", "COLOUR")] + [
        (str(n), layer["name"].upper(), str(layer["copies"]), layer["colour"].upper())
        for n, layer in items(layers)]
    x0, y0 = at
    step = int(size * 1.5)
    ruled = rng.random() < 0.5
    for r, row in enumerate(rows):
        for c, cell in zip(cols, row, strict=True):
            pen.text((x0 + c + 4, y0 + r * step + step // 2), cell, fill=ink, font=face,
                     anchor="lm")
        if ruled:
            pen.line([(x0, y0 + r * step), (x0 + cols[-1] + size * 5, y0 + r * step)],
                     fill=ink, width=1)
    if ruled:
        bottom = y0 + len(rows) * step
        pen.line([(x0, bottom), (x0 + cols[-1] + size * 5, bottom)], fill=ink, width=1)
        for c in [*cols, cols[-1] + size * 5]:
            pen.line([(x0 + c, y0), (x0 + c, bottom)], fill=ink, width=1)


def photographed(rng: random.Random, img: np.ndarray) -> np.ndarray:
    """The page as a phone photo: on a desk, in perspective, unevenly lit, blurred, noisy."""
    h, w = img.shape[:2]
    pad = int(0.12 * w)
    desk = np.array([rng.randint(60, 140), rng.randint(45, 110), rng.randint(30, 90)], np.uint8)
    canvas_w, canvas_h = w + 2 * pad, h + 2 * pad
    src = np.float32([[0, 0], [w, 0], [w, h], [0, h]])
    dst = np.float32([[x + rng.uniform(-0.6, 0.6) * pad, y + rng.uniform(-0.6, 0.6) * pad]
                      for x, y in src + pad])
    warp = cv2.getPerspectiveTransform(src, dst)
    out = cv2.warpPerspective(img, warp, (canvas_w, canvas_h), borderMode=cv2.BORDER_CONSTANT,
                              borderValue=tuple(int(c) for c in desk))
    yy, xx = np.mgrid[0:canvas_h, 0:canvas_w].astype(np.float32)
    cx, cy = rng.uniform(0.2, 0.8) * canvas_w, rng.uniform(0.2, 0.8) * canvas_h
    light = 1.0 - rng.uniform(0.1, 0.3) * ((xx - cx) ** 2 + (yy - cy) ** 2) / (canvas_w ** 2)
    out = out.astype(np.float32) * light[..., None]
    out = cv2.GaussianBlur(out, (0, 0), rng.uniform(0.7, 1.6))
    out += np.random.default_rng(rng.randint(0, 10 ** 6)).normal(0, rng.uniform(2, 6), out.shape)
    return np.clip(out, 0, 255).astype(np.uint8)


def sheet(rng: random.Random) -> tuple[np.ndarray, dict]:
    """One drawing and its ground truth."""
    title, task, layers = product(rng)
    look, mode = rng.choice(LOOKS), rng.choice(TEXTS)
    explode = rng.choice(EXPLODES)
    if look == "lineart":
        mode = rng.choice(["list", "labels"])
    w = rng.randint(1200, 1800)
    h = int(w * rng.uniform(0.65, 0.8))
    img, line, ink = backdrop(rng, look, w, h)
    colour_layers(rng, layers, {"white"} if look != "dark" else {"black"})
    solid_list = solids(layers, explode, rng.uniform(0.5, 1.2))
    for s in solid_list:
        s["colour"] = layers[s["layer"]]["colour"]
    project, view, kind = camera(rng, explode)
    corners = np.concatenate([project(np.array([s["lo"], s["hi"], [s["lo"][0], s["hi"][1],
                                                s["lo"][2]], [s["hi"][0], s["lo"][1],
                                                s["hi"][2]]])) for s in solid_list])
    lo, hi = corners[:, :2].min(0), corners[:, :2].max(0)
    room = np.array([w * (0.55 if mode != "none" else 0.75), h * 0.72])
    scale = float(min(room / (hi - lo)))
    ox = (w * (0.38 if mode != "none" else 0.5)) - scale * (lo[0] + hi[0]) / 2
    oy = h * 0.55 + scale * (lo[1] + hi[1]) / 2
    light = np.array([rng.uniform(-0.6, 0.6), rng.uniform(-0.8, -0.2), 1.0])
    style = {"xy": lambda p: np.stack([ox + scale * p[:, 0], oy - scale * p[:, 1]], 1)
             .round().astype(np.int32),
             "line": line, "weight": rng.choice([1, 2, 2, 3]) if look != "flat" else 3,
             "light": light / np.linalg.norm(light)}
    where = draw_solids(img, solid_list, project, view, look, style)
    img = annotate(rng, img, layers, solid_list, where, mode, ink, look, style["ids"])
    pil = Image.fromarray(img)
    ImageDraw.Draw(pil).text((w // 2, h // 25 + 10), f"{title} - EXPLODED VIEW", fill=ink,
                             font=font(rng, max(18, h // 30)), anchor="mm")
    img = np.array(pil)
    if look == "photo":
        img = photographed(rng, img)
    off = [layer for layer in reversed(layers) for _ in range(layer["copies"])]
    truth = {"title": title, "task": task, "look": look, "text": mode, "explode": explode,
             "projection": kind, "components": [x["name"] for x in off],
             "colors": [x["colour"] for x in off]}
    return img, truth


def main() -> None:
    """Write --count sheets (X.png or X.jpg and X.json) into OUT_DIR."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default=str(HERE))
    ap.add_argument("--seed", type=int, default=6)
    ap.add_argument("--count", type=int, default=16)
    args = ap.parse_args()
    rng = random.Random(args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for k in range(args.count):
        img, truth = sheet(rng)
        stem = f"u{k:02d}_{truth['look']}_{truth['text']}_{truth['explode']}"
        jpeg = truth["look"] == "photo" or rng.random() < 0.25
        path = out / (stem + (".jpg" if jpeg else ".png"))
        Image.fromarray(img).save(path, **({"quality": rng.randint(70, 92)} if jpeg else {}))
        (out / f"{stem}.json").write_text(json.dumps(truth, indent=1) + "\n")
        print(f"wrote {path.name}")


if __name__ == "__main__":
    main()
