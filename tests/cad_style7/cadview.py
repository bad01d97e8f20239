"""The CAD-program screenshot look: toolbar, model tree, viewport, floor grid, view cube."""

from __future__ import annotations

import cv2
import numpy as np
import render
from looks import Look, gradient, img_of
from panels import FAMILIES, font
from PIL import Image, ImageDraw
from solids import Part

SANS = [FAMILIES[i] for i in (0, 1, 4, 5)]


def _toolbar(d: ImageDraw.ImageDraw, box, rng, chrome, dark) -> None:
    """A strip of icon buttons with simple coloured glyphs and separators."""
    x0, y0, x1, y1 = box
    s = (y1 - y0) * 0.72
    x = x0 + s * 0.4
    tones = [(60, 110, 200), (90, 90, 95), (230, 140, 40), (60, 160, 80), (200, 60, 60)]
    while x + s < x1 - s:
        if rng.random() < 0.12:
            d.line((x, y0 + s * 0.2, x, y1 - s * 0.2), fill=(150, 150, 155), width=1)
            x += s * 0.5
            continue
        b = (x, (y0 + y1 - s) / 2, x + s, (y0 + y1 + s) / 2)
        d.rounded_rectangle(b, int(s * 0.15), fill=tuple(int(c * 0.93) for c in chrome))
        tone = tones[int(rng.integers(len(tones)))]
        g = (b[0] + s * 0.22, b[1] + s * 0.22, b[2] - s * 0.22, b[3] - s * 0.22)
        kind = rng.integers(4)
        if kind == 0:
            d.ellipse(g, outline=tone, width=max(1, int(s / 12)))
        elif kind == 1:
            d.rectangle(g, fill=tone)
        elif kind == 2:
            d.polygon([(g[0], g[3]), ((g[0] + g[2]) / 2, g[1]), (g[2], g[3])], fill=tone)
        else:
            for k in range(3):
                yy = g[1] + k * (g[3] - g[1]) / 2
                d.line((g[0], yy, g[2], yy), fill=(200, 200, 205) if dark else (70, 70, 75),
                       width=max(1, int(s / 14)))
        x += s * 1.18


def _tree(d: ImageDraw.ImageDraw, box, rng, names: list, title: str, fam, fs, ink) -> None:
    """The model tree: an assembly node with one entry per part instance."""
    x0, y0, x1, y1 = box
    d.text((x0 + fs * 0.6, y0 + fs * 0.5), str(rng.choice(["Model", "Assembly", "Browser"])),
           font=font(fam[1], fs), fill=ink)
    d.line((x0, y0 + fs * 2, x1, y0 + fs * 2), fill=(160, 160, 165), width=1)
    root = "".join(w.title() for w in title.split()) + str(rng.choice(["_ASM", "_Assembly",
                                                                       ".iam", "-01"]))
    lines = [(0, root)]
    if rng.random() < 0.4:
        lines += [(1, "Origin"), (1, "Annotations")]
    style = rng.choice(["<{k}>", " ({k})", ":{k}", "_{k}"])
    seen: dict = {}
    for n in names:
        seen[n] = seen.get(n, 0) + 1
        total = names.count(n)
        suffix = style.format(k=seen[n]) if total > 1 or rng.random() < 0.5 else ""
        lines.append((1, n.title() + suffix))
    y = y0 + fs * 2.8
    for level, text in lines:
        if y > y1 - fs * 1.5:
            break
        x = x0 + fs * (0.8 + 1.4 * level)
        icon = (230, 190, 70) if level else (120, 150, 210)
        d.rectangle((x, y + fs * 0.15, x + fs * 0.8, y + fs * 0.95), fill=icon,
                    outline=(90, 90, 90))
        d.text((x + fs * 1.2, y + fs * 0.55), text, font=font(fam[0], fs), fill=ink,
               anchor="lm")
        y += fs * 1.55


def screenshot(size, rng, title: str, names: list) -> Look:
    """An empty CAD window: menu, toolbar, model tree, status bar and a gradient viewport."""
    w, h = size
    dark = rng.random() < 0.3
    chrome = (52, 54, 58) if dark else (236, 236, 239)
    ink = (220, 220, 225) if dark else (30, 30, 35)
    fam = SANS[int(rng.integers(len(SANS)))]
    mb, tb, sb = int(h * 0.032), int(h * rng.uniform(0.05, 0.07)), int(h * 0.03)
    pw = int(w * rng.uniform(0.16, 0.23))
    img = Image.new("RGB", (w, h), chrome)
    d = ImageDraw.Draw(img)
    fs = max(11, int(w * rng.uniform(0.0085, 0.012)))
    x = fs
    for word in ["File", "Edit", "View", "Insert", "Tools", "Window", "Help"]:
        d.text((x, mb / 2), word, font=font(fam[0], fs), fill=ink, anchor="lm")
        x += font(fam[0], fs).getlength(word) + fs * 1.3
    d.line((0, mb, w, mb), fill=(150, 150, 155), width=1)
    _toolbar(d, (0, mb, w, mb + tb), rng, chrome, dark)
    top, bottom = mb + tb, h - sb
    d.rectangle((0, top, pw, bottom), fill=tuple(int(c * 1.03) if not dark else c + 8
                                                 for c in chrome), outline=(150, 150, 155))
    _tree(d, (0, top, pw, bottom), rng, names, title, fam, fs, ink)
    d.text((fs, (bottom + h) / 2), str(rng.choice(["Ready", "Editing Assembly", "Fully defined"])),
           font=font(fam[0], int(fs * 0.9)), fill=ink, anchor="lm")
    if dark:
        vp = gradient((w - pw, bottom - top), (70, 74, 82), (125, 128, 136))
    else:
        top_c = rng.choice([(168, 182, 200), (200, 205, 212), (222, 226, 233)])
        vp = gradient((w - pw, bottom - top), top_c, (246, 247, 249))
    img.paste(img_of(vp), (pw + 1, top + 1))
    view = (pw + 1, top + 1, w, bottom)
    m = 0.04 * (w - pw)
    look = Look("cad-screenshot", img, (pw + m, top + m, w - m, bottom - m),
                line=float(rng.choice([0.0, 0.8, 1.2])) * w / 1000, line_rgb=(30, 30, 34),
                ink=ink, fill=None)
    look.extras = {"view": view, "select": tuple(int(c) for c in rng.choice(
        [(255, 140, 0), (30, 130, 255)])), "dark": dark, "fam": fam}
    return look


def floor_grid(look: Look, cam, tf, parts, origin) -> None:
    """Faint floor-grid lines under the model, drawn inside the viewport only."""
    pts = np.vstack([p.points() for p in parts])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = float(np.max(hi - lo))
    y = lo[1] - 0.03 * span
    cx, cz = (lo[0] + hi[0]) / 2, (lo[2] + hi[2]) / 2
    ticks = np.arange(-1.0, 1.0001, 0.125) * span * 0.8
    vx0, vy0, vx1, vy1 = look.extras["view"]
    crop = look.canvas.crop((vx0, vy0, vx1, vy1))
    tone = (30, 30, 30) if not look.extras["dark"] else (200, 200, 210)
    layer = Image.new("RGB", crop.size, tone)
    mask = Image.new("L", crop.size, 0)
    md = ImageDraw.Draw(mask)
    for t in ticks:
        for a, b in (((cx + t, y, cz - span * 0.8), (cx + t, y, cz + span * 0.8)),
                     ((cx - span * 0.8, y, cz + t), (cx + span * 0.8, y, cz + t))):
            if cam.kind == "perspective":
                v = (np.array([a, b]) - cam.centre) @ cam.view.T
                if np.any(cam.dist - v[:, 2] < 0.25 * cam.dist):
                    continue
            q = render.to_px(cam, np.array([a, b]), tf)[:, :2] + [origin[0] - vx0, origin[1] - vy0]
            md.line([tuple(q[0]), tuple(q[1])], fill=40, width=1)
    crop = Image.composite(layer, crop, mask)
    look.canvas.paste(crop, (vx0, vy0))


def view_cube(look: Look, cam, rng) -> None:
    """A small labelled cube in a viewport corner, turned like the model."""
    vx0, vy0, vx1, vy1 = look.extras["view"]
    s = int(min(vx1 - vx0, vy1 - vy0) * rng.uniform(0.1, 0.14))
    cube = Part("cube", "silver", rgb=np.array([226.0, 229, 236]))
    cube.box((1, 1, 1), (0, 0, 0))
    kind = "oblique" if cam.kind == "oblique" else "iso"
    c = render.Camera(kind, cam.view, np.zeros(3), shear=cam.shear)
    tf = render.fit(c, [cube], (s * 0.1, s * 0.1, s * 0.9, s * 0.9))
    img = render.render([cube], c, tf, (s, s), shading="flat", line=1.2, line_rgb=(90, 90, 100))
    x, y = vx1 - s - int(s * 0.25), vy0 + int(s * 0.25)
    arr = np.asarray(look.canvas, float).copy()
    a = img.alpha[..., None]
    arr[y:y + s, x:x + s] = arr[y:y + s, x:x + s] * (1 - a) + img.rgb * a
    look.canvas = img_of(arr)
    d = ImageDraw.Draw(look.canvas)
    f = font(FAMILIES[5][1], max(8, int(s * 0.095)))
    for label, n in (("TOP", (0, 1, 0)), ("FRONT", (0, 0, 1)), ("RIGHT", (1, 0, 0)),
                     ("LEFT", (-1, 0, 0)), ("BACK", (0, 0, -1))):
        n = np.array(n, float)
        if float(n @ c.toward()) > 0.3:
            p = render.to_px(c, (n * 0.5)[None], tf)[0]
            d.text((x + p[0], y + p[1]), label, font=f, fill=(70, 70, 80), anchor="mm")


def select(look: Look, model, origin, index: int) -> None:
    """An orange or blue selection outline around one part."""
    mask = (model.part == index).astype(np.uint8)
    k = max(3, int(model.part.shape[1] / 300))
    ring = cv2.dilate(mask, np.ones((k, k), np.uint8)) - cv2.erode(mask, np.ones((2, 2), np.uint8))
    arr = np.asarray(look.canvas).copy()
    h, w = mask.shape
    x, y = int(origin[0]), int(origin[1])
    sub = arr[y:y + h, x:x + w]
    sub[ring > 0] = look.extras["select"]
    look.canvas = Image.fromarray(arr)
