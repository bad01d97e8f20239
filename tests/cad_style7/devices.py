"""Electronic products, each built exploded along +y with its top part first in the list."""

from __future__ import annotations

import numpy as np
from solids import FRONT, TOP, Part, circle_profile, rect_profile


class Palette:
    """Colour picker for one product that avoids repeating a colour when it can."""

    def __init__(self, rng):
        """Start with no colours used."""
        self.rng, self.used = rng, set()

    def __call__(self, options: list[str]) -> str:
        """One colour name from the options, usually one not used yet."""
        fresh = [c for c in options if c not in self.used]
        pool = fresh if fresh and self.rng.random() < 0.85 else options
        colour = str(self.rng.choice(pool))
        self.used.add(colour)
        return colour


def rect(cx: float, cz: float, sx: float, sz: float) -> np.ndarray:
    """A rectangle polygon centred on (cx, cz) in face coordinates."""
    return rect_profile(sx, sz) + [cx, cz]


def dot(cx: float, cz: float, r: float) -> np.ndarray:
    """A small circle polygon in face coordinates."""
    return circle_profile(r, 20) + [cx, cz]


def chips(board: Part, rng, top: float, sx: float, sz: float) -> None:
    """Black chips and dark mounting holes on the top face of a board."""
    u, v = TOP
    for _ in range(int(rng.integers(2, 5))):
        w, d = rng.uniform(0.12, 0.28) * sx, rng.uniform(0.15, 0.3) * sz
        cx, cz = rng.uniform(-0.3, 0.3) * sx, rng.uniform(-0.25, 0.25) * sz
        board.decal(rect(cx, cz, w, d), (0, top, 0), u, v, rgb=(25, 25, 28))
    for sxn in (-1, 1):
        for szn in (-1, 1):
            board.decal(dot(sxn * (sx / 2 - 4), szn * (sz / 2 - 4), 1.6), (0, top, 0), u, v,
                        rgb=(200, 190, 120))


def keys(part: Part, top: float, size: tuple, grid: tuple, cz: float = 0.0) -> None:
    """A rows x cols grid of key caps drawn as lighter or darker marks on a top face."""
    shade = {"black": 1.45, "gray": 1.45, "white": 0.88, "silver": 0.88}.get(part.color, 0.72)
    (sx, sz), (rows, cols) = size, grid
    kw, kd = sx / cols, sz / rows
    for i in range(rows):
        for j in range(cols):
            x, z = -sx / 2 + (j + 0.5) * kw, cz - sz / 2 + (i + 0.5) * kd
            part.decal(rect(x, -z, kw * 0.78, kd * 0.74), (0, top, 0), *TOP, shade=shade)


def power_bank(rng, g: float) -> list[Part]:
    """Lid, 1-6 cells lying side by side, a board and an open case."""
    pal = Palette(rng)
    n, r, length = int(rng.integers(1, 7)), rng.uniform(7, 10), rng.uniform(50, 75)
    gap = float(rng.choice([0.0, 0.0, 0.5, 1.5, 3.0]))
    span = n * 2 * r + (n - 1) * gap
    w, d, hc = span + 10, length + 10, 2 * r + 6
    case = Part("case", pal(["black", "gray", "white", "silver", "blue", "red"]))
    case.tray((w, hc, d), (0, hc / 2, 0), 2.0)
    board = Part("board", pal(["green", "green", "blue", "red"]))
    yb = hc + g + 1
    board.box((w - 6, 2, d - 6), (0, yb, 0))
    chips(board, rng, yb + 1, w - 6, d - 6)
    yc, colour = yb + 1 + g + r, pal(["blue", "green", "red", "yellow", "cyan", "orange",
                                            "purple", "silver"])
    cells = []
    for i in range(n):
        cell = Part("cell", colour)
        x = -span / 2 + r + i * (2 * r + gap)
        cell.cyl(r, length, (x, yc, 0), axis="z", n=40)
        cell.decal(dot(0, 0, r * 0.35), (x, yc, length / 2), *FRONT, rgb=(190, 190, 195))
        cells.append(cell)
    lid = Part("lid", pal(["black", "gray", "white", "silver", "blue", "red", "pink"]))
    yl = yc + r + g + 2
    lid.box((w, 4, d), (0, yl, 0), r=4)
    for k in range(4):
        lid.decal(dot(-w / 2 + 8 + 4 * k, -d / 2 + 6, 1.1), (0, yl + 2, 0), *TOP,
                  rgb=(60, 200, 90))
    return [lid, *cells, board, case]


def laptop(rng, g: float) -> list[Part]:
    """Screen, keyboard, one or two batteries and the base."""
    pal = Palette(rng)
    w = rng.uniform(140, 190)
    d = w * rng.uniform(0.62, 0.72)
    base = Part("base", pal(["silver", "gray", "black", "blue", "white"]))
    base.box((w, 8, d), (0, 4, 0), r=5)
    base.decal(rect(0, d * 0.3, w * 0.3, d * 0.22), (0, 8, 0), *TOP, shade=0.8)
    k = int(rng.integers(1, 3))
    bw = w * 0.72 / k
    colour, batteries = pal(["black", "gray", "blue", "green", "silver"]), []
    y = 8 + g + 3
    for i in range(k):
        bat = Part("battery", colour)
        bat.box((bw - 1, 6, d * 0.3), (-w * 0.36 + bw * (i + 0.5), y, -d * 0.1), r=1)
        batteries.append(bat)
    kb = Part("keyboard", pal(["black", "gray", "silver", "white"]))
    yk = y + 3 + g + 1
    kb.box((w - 12, 2, d * 0.5), (0, yk, -d * 0.1))
    keys(kb, yk + 1, (w - 16, d * 0.46), (5, int(rng.integers(10, 14))), -d * 0.1)
    screen = Part("screen", pal(["black", "gray"]))
    ys = yk + 1 + g + 1.5
    screen.box((w, 3, d), (0, ys, 0), r=4)
    screen.decal(rect(0, 0, w - 16, d - 16), (0, ys + 1.5, 0), *TOP, shade=0.72)
    return [screen, kb, *batteries, base]


def radio(rng, g: float) -> list[Part]:
    """Antenna, front cover, keypad, board, 1-2 batteries and the housing of a handheld radio."""
    pal = Palette(rng)
    w = rng.uniform(45, 60)
    length = w * rng.uniform(1.8, 2.4)
    housing = Part("housing", pal(["black", "gray", "yellow", "orange", "green", "blue"]))
    housing.tray((w, 12, length), (0, 6, 0), 2.0)
    k = int(rng.integers(1, 3))
    colour, bats = pal(["blue", "gray", "black", "green", "silver", "red"]), []
    y = 12 + g + 3
    for i in range(k):
        bat = Part("battery", colour)
        bw = (w - 8) / k
        bat.box((bw - 0.6, 6, length * 0.38), (-(w - 8) / 2 + bw * (i + 0.5), y, length * 0.2))
        bats.append(bat)
    board = Part("board", pal(["green", "blue"]))
    yb = y + 3 + g + 1
    board.box((w - 6, 2, length - 8), (0, yb, 0))
    chips(board, rng, yb + 1, w - 6, length - 8)
    pad = Part("keypad", pal(["black", "gray", "white", "silver", "orange"]))
    yp = yb + 1 + g + 1.5
    pad.box((w - 10, 3, length * 0.42), (0, yp, length * 0.2), r=3)
    keys(pad, yp + 1.5, (w - 16, length * 0.36), (4, 3), length * 0.2)
    cover = Part("cover", pal(["black", "gray", "blue", "red", "yellow", "white"]))
    yv = yp + 1.5 + g + 2
    cover.box((w, 4, length), (0, yv, 0), r=5)
    for i in range(5):
        cover.decal(rect(0, -length * 0.3 + i * 3.2, w * 0.5, 1.3), (0, yv + 2, 0), *TOP,
                    rgb=(20, 20, 22))
    ant = Part("antenna", pal(["black", "gray", "silver"]))
    al = length * rng.uniform(0.35, 0.5)
    ant.cyl(2.6, al, (w * 0.28, 6, -length / 2 - g - al / 2), axis="z", n=24)
    return [ant, cover, pad, board, *bats, housing]


def speaker(rng, g: float) -> list[Part]:
    """Grille cover, 1-3 drivers in a row, a board and the housing."""
    pal = Palette(rng)
    k, r = int(rng.integers(1, 4)), rng.uniform(16, 26)
    gap = float(rng.choice([0.0, 1.0, 4.0, 8.0]))
    span = k * 2 * r + (k - 1) * gap
    w, d = span + 16, 2 * r + 16
    housing = Part("housing", pal(["black", "brown", "gray", "white", "blue", "red"]))
    housing.tray((w, 22, d), (0, 11, 0), 2.5)
    board = Part("board", pal(["green", "blue"]))
    yb = 22 + g + 1
    board.box((w * 0.5, 2, d * 0.45), (0, yb, 0))
    chips(board, rng, yb + 1, w * 0.5, d * 0.45)
    colour, drivers = pal(["black", "gray", "silver", "yellow", "orange", "white"]), []
    h = r * 0.55
    yd = yb + 1 + g + h / 2
    for i in range(k):
        drv = Part("speaker", colour)
        x = -span / 2 + r + i * (2 * r + gap)
        drv.cyl(r * 0.55, h, (x, yd, 0), taper=1 / 0.55)
        for ring in (0.92, 0.62):
            drv.decal(circle_profile(r * ring, 40) + [x, 0], (0, yd + h / 2, 0), *TOP,
                      holes=[circle_profile(r * (ring - 0.08), 40) + [x, 0]], shade=0.7)
        drv.decal(dot(x, 0, r * 0.22), (0, yd + h / 2, 0), *TOP, shade=0.8)
        drivers.append(drv)
    cover = Part("cover", pal(["black", "gray", "silver", "blue", "white", "red"]))
    yc = yd + h / 2 + g + 1.5
    cover.box((w, 3, d), (0, yc, 0), r=4)
    for i in range(int(w // 9)):
        for j in range(int(d // 9)):
            cover.decal(dot(-w / 2 + 6 + i * 9, -d / 2 + 6 + j * 9, 1.3), (0, yc + 1.5, 0),
                        *TOP, rgb=(22, 22, 24))
    return [cover, *drivers, board, housing]
