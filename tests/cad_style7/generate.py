"""Write style-7 exploded-view sheets and their ground truth.

Usage: python tests/cad_style7/generate.py OUT_DIR [--seed N] [--count K]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np
from PIL import ImageDraw

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import annotate  # noqa: E402
import cadview  # noqa: E402
import looks  # noqa: E402
import panels  # noqa: E402
import photo  # noqa: E402
import products  # noqa: E402
import render  # noqa: E402

TEXT_KINDS = ["callouts-table", "labels", "letters-legend", "parts-box", "title-block", "none"]
COLOUR_TEXT = ["callouts-table", "labels", "letters-legend"]
CAMERAS = {"iso": 0.24, "dimetric": 0.26, "oblique": 0.16, "side": 0.1, "perspective": 0.24}
TITLES = ["{p} - exploded view", "Exploded view: {p}", "{p} assembly", "{p}, disassembly",
          "{p} parts breakdown"]


def choose_scene(product, rng, prefer: str, tries: int = 16):
    """Build the product and pick a camera (the preferred kind first) until all parts show."""
    # Besides visibility, a non-side camera must look along the explode axis at 12-80 degrees
    # so parts are neither stacked behind each other nor seen edge-on; a side view must look
    # across the explode axis.
    best = None
    for attempt in range(tries):
        mode = str(rng.choice(product.explodes))
        weights = np.array([CAMERAS[v] for v in product.views])
        kind = str(rng.choice(product.views, p=weights / weights.sum()))
        if attempt < 6 and prefer in product.views:
            kind = prefer
        elif attempt >= tries - 4:
            kind = "iso"
        parts, axis = products.build(product, rng, mode)
        centre, radius = products.bounds(parts)
        cam = render.make_camera(kind, rng, centre, radius, axis)
        angle = np.degrees(np.arccos(min(1.0, abs(float(cam.toward() @ axis)))))
        tf = render.fit(cam, parts, (8, 8, 392, 392))
        share = render.visible_share(render.render(parts, cam, tf, (400, 400), line=0,
                                                   ss=1)).min()
        if not (angle >= 80 if kind == "side" else 12 <= angle <= 80):
            share -= 0.5
        if best is None or share > best[0]:
            best = (share, parts, cam, mode)
        if share >= (0.5 if attempt < tries // 2 else 0.35):
            break
    return best[1], best[2], best[3]


def make_look(name: str, size, rng, title: str, names: list) -> looks.Look:
    """The named look's empty sheet with its drawing area and model settings."""
    if name == "blueprint":
        return looks.blueprint(size, rng)
    if name == "service-manual":
        return looks.manual(size, rng, title)
    if name == "cad-screenshot":
        return cadview.screenshot(size, rng, title, names)
    if name == "phone-photo":
        inner = str(rng.choice(["clean-lambert", "clean-flat", "line-art", "service-manual"]))
        page = make_look(inner, size, rng, title, names)
        page.name, page.inner = "phone-photo", inner
        return page
    return looks.paper(size, rng, name)


def sheet_size(look_name: str, rng) -> tuple:
    """Sheet width and height: landscape mostly, portrait for some pages."""
    w = int(rng.integers(900, 2401))
    portrait = look_name in ("service-manual", "phone-photo") and rng.random() < 0.6
    aspect = rng.uniform(1.25, 1.42) if portrait else rng.uniform(0.6, 0.92)
    if look_name == "phone-photo":
        w = int(w / 1.2)
    return w, int(w * aspect)


def thumbnail(part, cam, size: int, look: looks.Look):
    """A small picture of one part for a parts box (parallel view, same turn as the sheet)."""
    kind = "oblique" if cam.kind == "oblique" else "iso"
    c = render.Camera(kind, cam.view, np.zeros(3), shear=cam.shear)
    tf = render.fit(c, [part], (3, 3, size - 3, size - 3))
    img = render.render([part], c, tf, (size, size), shading=look.shading,
                        line=max(look.line, 1.0), line_rgb=look.line_rgb)
    return img.rgb, img.alpha


def is_wide(cam, parts, area) -> bool:
    """Whether the projected model is clearly wider, for its height, than the drawing area."""
    pts = cam.project(np.vstack([p.points() for p in parts]))[:, :2]
    w, h = np.ptp(pts, axis=0)
    return w / max(h, 1e-6) > 1.25 * (area[2] - area[0]) / (area[3] - area[1])


def heading(look: looks.Look, ink: panels.Ink, title: str) -> None:
    """A bold title line at the top of the drawing area, which then starts below it."""
    x0, y0, x1, y1 = look.area
    ImageDraw.Draw(look.canvas).text((x0, y0), ink.word(title), font=ink.f(1.5, bold=True),
                                     fill=look.ink)
    look.area = (x0, y0 + ink.size * 2.6, x1, y1)


def place_model(look, plan, parts, cam, rng):
    """Render the model into the plan's rectangle and lay it on the sheet."""
    x0, y0, x1, y1 = [int(round(v)) for v in plan.model]
    w, h = max(x1 - x0, 80), max(y1 - y0, 80)
    tf = render.fit(cam, parts, (2, 2, w - 2, h - 2))
    model = render.render(parts, cam, tf, (w, h), shading=look.shading, line=look.line,
                          line_rgb=look.line_rgb)
    cad = look.name == "cad-screenshot"
    if cad:
        cadview.floor_grid(look, cam, tf, parts, (x0, y0))
    look.canvas = looks.composite(look.canvas, model, (x0, y0), shadow=0.32 if cad else 0.0)
    if cad:
        cadview.view_cube(look, cam, rng)
        cadview.select(look, model, (x0, y0), int(rng.integers(len(parts))))
    ys, xs = np.nonzero(model.alpha > 0.5)
    bbox = (x0 + xs.min(), y0 + ys.min(), x0 + xs.max(), y0 + ys.max())
    return annotate.anchors(model.part, (x0, y0), len(parts)), bbox


def make_sheet(seed: int, idx: int, product, look_name: str, wanted: tuple):
    """One sheet: the final PIL image, its file extension and its ground truth."""
    rng = np.random.default_rng([seed, idx])
    size = sheet_size(look_name, rng)
    wanted_text, wanted_camera = wanted
    parts, cam, mode = choose_scene(product, rng, wanted_camera)
    names, colors = [p.name for p in parts], [p.color for p in parts]
    title = str(rng.choice(TITLES)).format(p=product.name.capitalize())
    look = make_look(look_name, size, rng, title, names)
    if "white" in colors:
        looks.keep_white_visible(look, rng)
    text = wanted_text
    if look.name == "cad-screenshot":
        text = "model-tree"
    elif look.colourless and text not in COLOUR_TEXT:
        text = str(rng.choice(COLOUR_TEXT))
    fam = panels.FAMILIES[int(rng.integers(len(panels.FAMILIES)))]
    low, span = (0.014, 18) if look.inner else (0.010, 12)
    fs = int(np.clip(size[0] * rng.uniform(low, 0.022), span, 44))
    ink = panels.Ink(fam, fs, look.ink, str(rng.choice(["upper", "title", "lower", "upper"])))
    if text not in ("none", "model-tree", "title-block") and look.name in (
            "clean-flat", "clean-lambert", "clean-no-outline", "blueprint", "line-art") \
            and rng.random() < 0.4:
        heading(look, ink, title)
    types = annotate.types_of(names, colors)
    plan = annotate.reserve(text, look.area, ink, types, rng, not look.colourless, title,
                            len(types), wide=is_wide(cam, parts, look.area))
    points, bbox = place_model(look, plan, parts, cam, rng)
    thumbs = None
    if text == "parts-box":
        thumbs = [thumbnail(parts[t["idx"][0]], cam, plan.opts["thumb"], look) for t in types]
    annotate.draw(plan, look.canvas, ink, types, points, bbox, look.area, rng, thumbs, look.fill)
    image = photo.photograph(look.canvas, rng) if look.name == "phone-photo" else look.canvas
    ext = "jpg" if look.name == "phone-photo" or rng.random() < 0.15 else "png"
    truth = {"title": title, "task": f"Disassemble the {product.name}", "style": look.name,
             "text": text, "components": names, "colors": colors}
    meta = {"camera": cam.kind, "explode": mode, "inner": look.inner}
    return image, ext, truth, meta, rng


def main(argv=None) -> None:
    """Parse the command line and write the sheets."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_dir")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--count", type=int, default=16)
    args = ap.parse_args(argv)
    os.makedirs(args.out_dir, exist_ok=True)
    order = np.random.default_rng(args.seed)
    prods = order.permutation(len(products.CATALOGUE))
    look_order = order.permutation(len(looks.LOOKS))
    text_order = order.permutation(len(TEXT_KINDS))
    cam_order = order.permutation(list(CAMERAS))
    start = time.time()
    for i in range(args.count):
        product = products.CATALOGUE[prods[i % len(prods)]]
        look_name = looks.LOOKS[look_order[i % len(look_order)]]
        wanted = (TEXT_KINDS[text_order[i % len(TEXT_KINDS)]], str(cam_order[i % len(CAMERAS)]))
        image, ext, truth, meta, rng = make_sheet(args.seed, i, product, look_name, wanted)
        name = f"sheet{i:02d}"
        path = os.path.join(args.out_dir, f"{name}.{ext}")
        if ext == "jpg":
            image.save(path, quality=int(rng.integers(55, 86) if truth["style"] == "phone-photo"
                                         else rng.integers(85, 96)))
        else:
            image.save(path)
        with open(os.path.join(args.out_dir, f"{name}.json"), "w") as fh:
            json.dump(truth, fh, indent=1)
            fh.write("\n")
        print(f"{name}.{ext} {image.size[0]}x{image.size[1]} {truth['style']:17s} "
              f"{truth['text']:15s} {meta['camera']:11s} {meta['explode']:9s} "
              f"{' '.join(truth['components'])}")
    print(f"{args.count} sheets in {time.time() - start:.1f} s")


if __name__ == "__main__":
    main()
