"""Second-style drawing set: flat line art with balloons, leader lines, borders and title blocks.

Deliberately separate from app.sim.cad (no shared code): other projections (cabinet oblique,
dimetric from either side), other palettes and paper colours, thick outlines, numbered callout
balloons with leader lines, a parts list, a title block and a drawing frame, grid paper, and
products that are not batteries (a toy, a gearbox, a stool, a phone, a router, a power bank).

`python tests/cad_style2/generate.py` rewrites the PNGs and their ground-truth JSON here.
Ground truth names each part by its shape class, top first, base last.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

HERE = Path(__file__).resolve().parent

# A palette unlike the simulator's: (truth colour name, fill RGB).
PALETTE = {
    "red": (214, 69, 65), "yellow": (244, 200, 66), "blue": (52, 101, 164),
    "brown": (133, 94, 66), "orange": (242, 142, 43), "gray": (120, 124, 130),
    "green": (60, 150, 80), "silver": (190, 192, 198), "black": (34, 34, 38),
    "white": (250, 250, 250), "cyan": (70, 180, 190), "purple": (117, 80, 160),
}


@dataclass
class Box:
    name: str  # shape-class name, the ground truth
    color: str  # a PALETTE key
    size: tuple[float, float, float]
    pos: tuple[float, float, float]  # centre, assembled
    level: int  # explosion level, 0 for the base


@dataclass
class Sheet:
    stem: str
    title: str
    task: str
    boxes: list[Box]
    view: str  # "cabinet", "dimetric_right", "dimetric_left"
    paper: tuple[int, int, int]
    size: tuple[int, int]
    grid: bool = False
    gap: float = 0.10


def _level_stack(base: tuple[str, str, tuple], layers: list[list[tuple]]) -> list[Box]:
    """Boxes from a base and layers of (name, colour, size, (x, y)); z from the layers below."""
    name, colour, size = base
    boxes = [Box(name, colour, size, (0.0, 0.0, size[2] / 2), 0)]
    z = size[2]
    for i, layer in enumerate(layers, start=1):
        h = max(s[2] for _, _, s, _ in layer)
        for n, c, s, (x, y) in layer:
            boxes.append(Box(n, c, s, (x, y, z + s[2] / 2), i))
        z += h
    return boxes


def _products() -> dict[str, tuple[str, str, list[Box]]]:
    toy = _level_stack(("base", "brown", (0.32, 0.32, 0.05)), [
        [("block", "red", (0.22, 0.22, 0.08), (0, 0))],
        [("block", "yellow", (0.17, 0.17, 0.08), (0, 0))],
        [("block", "blue", (0.12, 0.12, 0.08), (0, 0))]])
    gearbox = _level_stack(("case", "gray", (0.40, 0.22, 0.12)), [
        [("block", "orange", (0.13, 0.14, 0.07), (-0.11, 0)),
         ("block", "orange", (0.13, 0.14, 0.07), (0.11, 0))],
        [("lid", "blue", (0.38, 0.20, 0.018), (0, 0))]])
    stool = _level_stack(("base", "brown", (0.50, 0.50, 0.05)), [
        [("leg", "gray", (0.04, 0.04, 0.30), (sx * 0.18, sy * 0.18))
         for sx, sy in ((-1, -1), (1, -1), (-1, 1), (1, 1))],
        [("seat", "red", (0.42, 0.42, 0.03), (0, 0))]])
    phone = _level_stack(("case", "black", (0.30, 0.16, 0.03)), [
        [("board", "green", (0.26, 0.13, 0.012), (0, 0))],
        [("battery", "silver", (0.14, 0.09, 0.035), (0, 0))],
        [("lid", "white", (0.30, 0.16, 0.012), (0, 0))]])
    router = _level_stack(("case", "white", (0.34, 0.24, 0.05)), [
        [("board", "green", (0.28, 0.19, 0.012), (0, 0))],
        [("lid", "black", (0.34, 0.24, 0.015), (0, 0))]])
    bank = _level_stack(("case", "purple", (0.40, 0.20, 0.05)), [
        [("cell", "cyan", (0.08, 0.15, 0.06), (x, 0)) for x in (-0.14, 0.0, 0.14)],
        [("lid", "white", (0.40, 0.20, 0.015), (0, 0))]])
    return {
        "toy": ("Stacking toy tower", "Take apart the toy tower", toy),
        "gearbox": ("Gearbox housing assembly", "Disassemble the gearbox housing", gearbox),
        "stool": ("Shop stool on pallet", "Disassemble the stool", stool),
        "phone": ("Handset, exploded", "Disassemble the phone", phone),
        "router": ("Wi-Fi router", "Disassemble the router device", router),
        "bank": ("Power bank", "Disassemble the power bank battery", bank),
    }


SHEETS = [
    ("toy_cabinet", "toy", "cabinet", (252, 248, 236), (1200, 900), False),
    ("toy_dimetric_grid", "toy", "dimetric_left", (255, 255, 255), (1000, 800), True),
    ("gearbox_cabinet", "gearbox", "cabinet", (255, 255, 255), (1400, 1000), False),
    ("gearbox_dimetric", "gearbox", "dimetric_right", (232, 240, 250), (1100, 850), False),
    ("stool_cabinet", "stool", "cabinet", (255, 255, 255), (1000, 1000), False),
    ("phone_cabinet", "phone", "cabinet", (255, 255, 255), (1200, 900), False),
    ("phone_dimetric", "phone", "dimetric_left", (250, 246, 232), (1000, 800), False),
    ("router_dimetric_grid", "router", "dimetric_right", (244, 244, 244), (1200, 900), True),
    ("bank_cabinet", "bank", "cabinet", (238, 244, 236), (1300, 900), False),
]


def _axes(view: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Screen u and v (up) per world axis, and the direction towards the viewer."""
    if view == "cabinet":  # front face true shape, depth receding at 45 degrees, half scale
        k = 0.5 * math.cos(math.radians(45))
        u, v = np.array([1.0, k, 0.0]), np.array([0.0, k, 1.0])
        toward = np.array([k, -1.0, k])
    else:
        yaw = math.radians(25 if view == "dimetric_right" else -25)
        tilt = math.radians(28)
        right = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        back = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
        u = right
        v = np.array([0, 0, math.cos(tilt)]) + back * math.sin(tilt)
        toward = -back * math.cos(tilt) + np.array([0, 0, math.sin(tilt)])
    return u, v, toward


def _font(px: int) -> ImageFont.ImageFont:
    for name in ("DejaVuSans-Bold.ttf", "DejaVuSans.ttf"):
        try:
            return ImageFont.truetype(name, px)
        except OSError:
            continue
    return ImageFont.load_default()


def _faces(box: Box, centre: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """(normal, 4 corners) of the six faces."""
    h = np.array(box.size) / 2
    out = []
    for axis in range(3):
        for sign in (-1, 1):
            n = np.zeros(3)
            n[axis] = sign
            a, b = [i for i in range(3) if i != axis]
            quad = []
            for sa, sb in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                c = centre.copy()
                c[axis] += sign * h[axis]
                c[a] += sa * h[a]
                c[b] += sb * h[b]
                quad.append(c)
            out.append((n, np.array(quad)))
    return out


def render(sheet: Sheet) -> Image.Image:
    """Draw one sheet."""
    w, h = sheet.size
    img = Image.new("RGB", (w, h), sheet.paper)
    draw = ImageDraw.Draw(img)
    if sheet.grid:  # grid paper: thin lines the decoder must ignore
        for x in range(0, w, 25):
            draw.line([(x, 0), (x, h)], fill=(205, 215, 228), width=1)
        for y in range(0, h, 25):
            draw.line([(0, y), (w, y)], fill=(205, 215, 228), width=1)
    u_ax, v_ax, toward = _axes(sheet.view)
    centres = {i: np.array(b.pos) + [0, 0, b.level * sheet.gap]
               for i, b in enumerate(sheet.boxes)}
    pts = np.concatenate([q for i, b in enumerate(sheet.boxes) for _, q in _faces(b, centres[i])])
    su, sv = pts @ u_ax, pts @ v_ax
    m = int(0.04 * min(w, h))
    area = (m + 40, m + 60, w - m - 200, h - m - 150)  # room for callouts and the title block
    scale = min((area[2] - area[0]) / np.ptp(su), (area[3] - area[1]) / np.ptp(sv))
    ox = (area[0] + area[2]) / 2 - scale * (su.min() + su.max()) / 2
    oy = (area[1] + area[3]) / 2 + scale * (sv.min() + sv.max()) / 2

    def px(p: np.ndarray) -> tuple[float, float]:
        return (ox + scale * float(p @ u_ax), oy - scale * float(p @ v_ax))

    # Centre line of the explosion axis (dash-dot) behind everything.
    top, bottom = max(pts @ v_ax), min(pts @ v_ax)
    axis_top = np.array([0, 0, 0.0]) + v_ax * 0
    a0 = px(np.array([0, 0, bottom / max(v_ax[2], 1e-6)]))
    a1 = px(np.array([0, 0, top / max(v_ax[2], 1e-6)]))
    y = a1[1] - 20
    while y < a0[1] + 20:
        draw.line([(a0[0], y), (a0[0], min(y + 18, a0[1] + 20))], fill=(90, 90, 90), width=1)
        draw.line([(a0[0], y + 23), (a0[0], y + 25)], fill=(90, 90, 90), width=1)
        y += 30
    del axis_top

    order = sorted(range(len(sheet.boxes)), key=lambda i: float(centres[i] @ toward))
    shades = (1.0, 0.82, 0.66)
    anchors: dict[int, tuple[float, float]] = {}
    for i in order:
        box = sheet.boxes[i]
        rgb = np.array(PALETTE[box.color], float)
        visible = [(n, q) for n, q in _faces(box, centres[i]) if float(n @ toward) > 1e-6]
        visible.sort(key=lambda f: -abs(f[0][2]))  # top first: it gets the true colour
        for rank, (_, quad) in enumerate(visible):
            fill = tuple(int(c) for c in np.clip(rgb * shades[min(rank, 2)], 0, 255))
            if box.color == "black":
                fill = tuple(int(c) for c in rgb - 10 * rank)  # darker sides, top true
            draw.polygon([px(q) for q in quad], fill=fill)
        edge = (150, 150, 156) if box.color == "black" else (20, 20, 24)
        for _, quad in visible:
            poly = [px(q) for q in quad]
            draw.line(poly + [poly[0]], fill=edge, width=3, joint="curve")
        anchors[i] = px(visible[0][1].mean(axis=0))

    # Balloons with leader lines, numbered top first, placed in a column right of the drawing.
    font = _font(max(13, h // 50))
    numbered = sorted(range(len(sheet.boxes)), key=lambda i: -centres[i][2])
    col_x = w - m - 150
    last = -1e9
    for k, i in enumerate(numbered, start=1):
        ax, ay = anchors[i]
        by = min(max(ay, m + 30, last + 40), h - m - 170)
        last = by
        draw.line([(ax, ay), (col_x - 16, by)], fill=(30, 30, 30), width=1)
        draw.ellipse([ax - 3, ay - 3, ax + 3, ay + 3], fill=(30, 30, 30))
        draw.ellipse([col_x - 16, by - 16, col_x + 16, by + 16], outline=(30, 30, 30), width=2,
                     fill=sheet.paper)
        draw.text((col_x, by), str(k), fill=(30, 30, 30), font=font, anchor="mm")

    # Frame, parts list and title block.
    draw.rectangle([m // 2, m // 2, w - m // 2, h - m // 2], outline=(20, 20, 20), width=3)
    draw.rectangle([m // 2 + 6, m // 2 + 6, w - m // 2 - 6, h - m // 2 - 6],
                   outline=(20, 20, 20), width=1)
    tb = (w - m // 2 - 360, h - m // 2 - 110, w - m // 2 - 6, h - m // 2 - 6)
    draw.rectangle(tb, outline=(20, 20, 20), width=2)
    draw.line([(tb[0], tb[1] + 40), (tb[2], tb[1] + 40)], fill=(20, 20, 20), width=1)
    draw.line([(tb[0] + 180, tb[1] + 40), (tb[0] + 180, tb[3])], fill=(20, 20, 20), width=1)
    draw.text((tb[0] + 10, tb[1] + 20), sheet.title.upper(), fill=(20, 20, 20), font=font,
              anchor="lm")
    small = _font(max(11, h // 70))
    number = 1000 + sum(map(ord, sheet.stem)) * 37 % 9000
    draw.text((tb[0] + 10, tb[1] + 70), f"DWG A-{number}", fill=(20, 20, 20), font=small,
              anchor="lm")
    draw.text((tb[0] + 190, tb[1] + 70), "SCALE 1:5  SHEET 1/1", fill=(20, 20, 20), font=small,
              anchor="lm")
    rows = [f"{k}  {sheet.boxes[i].name.upper()}" for k, i in enumerate(numbered, start=1)]
    for r, text in enumerate(rows):
        draw.text((m, m + 14 + 18 * r), text, fill=(20, 20, 20), font=small, anchor="lm")
    return img


def truth(sheet: Sheet) -> dict:
    """Names and colours top first (a higher level comes off first), base last."""
    order = sorted(sheet.boxes, key=lambda b: (-b.level, b.pos[0], b.pos[1]))
    return {"title": sheet.title, "task": sheet.task, "view": sheet.view,
            "components": [b.name for b in order], "colors": [b.color for b in order]}


def sheets() -> list[Sheet]:
    """The nine sheets of the set."""
    products = _products()
    out = []
    for stem, key, view, paper, size, grid in SHEETS:
        title, task, boxes = products[key]
        out.append(Sheet(stem, title, task, boxes, view, paper, size, grid))
    return out


def main() -> None:
    for sheet in sheets():
        render(sheet).save(HERE / f"{sheet.stem}.png", optimize=True)
        (HERE / f"{sheet.stem}.json").write_text(json.dumps(truth(sheet), indent=2) + "\n")
        print(sheet.stem)


if __name__ == "__main__":
    main()
