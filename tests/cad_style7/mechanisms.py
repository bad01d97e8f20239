"""Mechanical products and furniture, each listed in disassembly order (outermost first)."""

from __future__ import annotations

import numpy as np
from devices import Palette, dot, rect
from solids import FRONT, TOP, Part, blade_profile, circle_profile, gear_profile


def gearbox(rng, g: float) -> list[Part]:
    """Cover, 1-3 meshing gears, one shaft per gear and an open housing."""
    pal = Palette(rng)
    k = int(rng.integers(1, 4))
    same = rng.random() < 0.5
    radii = [rng.uniform(14, 24)] * k if same else list(rng.uniform(12, 26, k))
    depth, xs = 3.0, [0.0]
    for a, b in zip(radii, radii[1:], strict=False):
        xs.append(xs[-1] + a + b - depth * 0.9)
    xs = np.array(xs) - (xs[-1] + radii[-1] - radii[0]) / 2
    w = xs[-1] - xs[0] + radii[0] + radii[-1] + 16
    d = 2 * max(radii) + 16
    housing = Part("housing", pal(["gray", "silver", "blue", "black", "green", "orange"]))
    housing.tray((w, 26, d), (0, 13, 0), 2.5)
    shaft_col = pal(["silver", "gray", "black"])
    gear_col = pal(["silver", "yellow", "orange", "brown", "gray", "red", "blue", "white"])
    shafts, gears = [], []
    ys = 26 + g + 18
    yg = ys + 18 + g + 4
    for x, r in zip(xs, radii, strict=True):
        shaft = Part("shaft", shaft_col)
        shaft.cyl(3.0, 36, (x, ys, 0), n=24)
        shafts.append(shaft)
        gear = Part("gear", gear_col)
        gear.solid(gear_profile(r, max(10, int(round(r * 1.1))), depth), 8, (x, yg, 0),
                   bore=circle_profile(3.3, 24))
        gears.append(gear)
    cover = Part("cover", pal(["gray", "silver", "blue", "black", "white", "red"]))
    yc = yg + 4 + g + 2
    cover.box((w, 4, d), (0, yc, 0), r=3)
    for sx in (-1, 1):
        for sz in (-1, 1):
            cover.decal(dot(sx * (w / 2 - 5), sz * (d / 2 - 5), 1.8), (0, yc + 2, 0), *TOP,
                        rgb=(25, 25, 25))
    return [cover, *gears, *shafts, housing]


def toy_car(rng, g: float) -> list[Part]:
    """Body, four wheels pulled out sideways, optional axles and the chassis."""
    pal = Palette(rng)
    length, width, r = rng.uniform(90, 130), rng.uniform(44, 60), rng.uniform(11, 15)
    chassis = Part("chassis", pal(["gray", "black", "silver", "blue", "green"]))
    chassis.box((length, 5, width), (0, 2.5, 0))
    ya = 5 + g * 0.6 + 2
    axles = []
    if rng.random() < 0.5:
        col = pal(["silver", "gray"])
        for x in (-length * 0.32, length * 0.32):
            axle = Part("shaft", col)
            axle.cyl(2.0, width + 6, (x, ya, 0), axis="z", n=20)
            axles.append(axle)
    tyre, hub, wheels = pal(["black", "black", "gray"]), rng.choice([0.0, 1.0]), []
    for x in (-length * 0.32, length * 0.32):
        for side in (1, -1):
            wheel = Part("wheel", tyre)
            z = side * (width * 0.8 + g + 4.5)
            wheel.cyl(r, 9, (x, ya, z), axis="z", n=40)
            u, v = FRONT if side > 0 else ((-1, 0, 0), (0, 1, 0))
            shade = (190, 190, 195) if hub else None
            wheel.decal(dot(0, 0, r * 0.45), (x, ya, z + side * 4.5), u, v, rgb=shade,
                        shade=1.8)
            wheels.append(wheel)
    body = Part("body", pal(["red", "blue", "yellow", "green", "orange", "purple",
                                   "pink", "white"]))
    yb = ya + r + 1.8 * g + 10
    body.box((length, 18, width), (0, yb, 0), r=6)
    body.box((length * 0.5, 12, width * 0.86), (-length * 0.05, yb + 15, 0), r=4)
    body.decal(rect(-length * 0.05, 0, length * 0.4, 8), (0, yb + 15, width * 0.43), *FRONT,
               rgb=(40, 50, 70))
    return [body, *wheels, *axles, chassis]


def drawer_cabinet(rng, g: float) -> list[Part]:
    """2-5 drawers pulled forward out of a frame (drawers top to bottom, then the frame)."""
    pal = Palette(rng)
    n, w, hd, d, t = int(rng.integers(2, 6)), rng.uniform(80, 120), rng.uniform(22, 32), \
        rng.uniform(70, 100), 3.0
    height = n * hd + 2 * t
    frame = Part("frame", pal(["brown", "white", "gray", "black", "silver"]))
    frame.box((w, t, d), (0, height - t / 2, 0))
    frame.box((w, t, d), (0, t / 2, 0))
    frame.box((t, height - 2 * t, d), (-w / 2 + t / 2, height / 2, 0))
    frame.box((t, height - 2 * t, d), (w / 2 - t / 2, height / 2, 0))
    frame.box((w - 2 * t, height - 2 * t, t), (0, height / 2, -d / 2 + t / 2))
    colours = [pal(["white", "brown", "gray", "blue", "red", "yellow", "green"])] * n
    if rng.random() < 0.3:
        colours = list(rng.choice(["red", "yellow", "blue", "green", "orange", "pink"], n))
    pulls = np.full(n, rng.uniform(0.4, 0.8)) if rng.random() < 0.5 else \
        rng.uniform(0.25, 0.9, n)
    drawers = []
    for i in range(n):
        dr = Part("drawer", str(colours[i]))
        yc = height - t - hd * (i + 0.5)
        z = pulls[i] * d + g * 0.3
        dr.tray((w - 2 * t - 2, hd - 4, d - t - 4), (0, yc - 0.5, z - 1), 2.0)
        dr.box((w - 2 * t - 1, hd - 1.5, 3), (0, yc, z + d / 2 - 1.5))
        dr.box((w * 0.3, 3, 3), (0, yc, z + d / 2 + 1.5), r=1.2, rgb=dr.rgb * 0.75)
        drawers.append(dr)
    return [*drawers, frame]


def lamp(rng, g: float) -> list[Part]:
    """Shade, optional bulb and shaft, and the base of a desk lamp."""
    pal = Palette(rng)
    big, parts = rng.uniform(28, 38), []
    base = Part("base", pal(["black", "gray", "silver", "white", "brown", "blue"]))
    if rng.random() < 0.5:
        base.cyl(big * 0.9, 7, (0, 3.5, 0), n=56)
    else:
        base.box((big * 1.8, 7, big * 1.3), (0, 3.5, 0), r=6)
    y = 7 + g
    if rng.random() < 0.75:
        shaft = Part("shaft", pal(["silver", "gray", "black", "brown"]))
        h = rng.uniform(55, 90)
        shaft.cyl(3.0, h, (0, y + h / 2, 0), n=24)
        parts.append(shaft)
        y += h + g
    if rng.random() < 0.6:
        bulb = Part("bulb", pal(["white", "yellow"]))
        bulb.cyl(7, 14, (0, y + 7, 0), n=32)
        bulb.cyl(4, 5, (0, y - 2.5, 0), n=24, rgb=(180, 180, 185))
        parts.append(bulb)
        y += 14 + g
    shade = Part("shade", pal(["red", "green", "white", "yellow", "blue", "orange",
                                     "pink", "cyan"]))
    shade.cyl(big, big * 0.9, (0, y + big * 0.45, 0), bore=big * 0.92, taper=0.6, n=56)
    return [shade, *reversed(parts), base]


def desk_fan(rng, g: float) -> list[Part]:
    """Front cover, rotor, motor, rear housing and an optional bracket."""
    pal = Palette(rng)
    r = rng.uniform(40, 60)
    parts = []
    if rng.random() < 0.5:
        bracket = Part("bracket", pal(["gray", "black", "silver", "white"]))
        bracket.box((r * 0.7, 5, r * 1.4), (0, 2.5, r * 0.3), r=3)
        parts.append(bracket)
    y = 5 + g if parts else 0.0
    housing = Part("housing", pal(["white", "gray", "blue", "black", "cyan", "silver"]))
    hh = r * 0.35
    housing.cyl(r * 0.72, hh, (0, y + hh / 2, 0), taper=1.02 / 0.72, n=60)
    y += hh + g
    motor = Part("motor", pal(["silver", "gray", "black", "orange"]))
    mh = r * 0.4
    motor.cyl(r * 0.3, mh, (0, y + mh / 2, 0), n=40)
    y += mh + g
    fan = Part("fan", pal(["blue", "white", "cyan", "gray", "green", "red", "yellow"]))
    fan.solid(blade_profile(r * 0.92, r * 0.2, int(rng.integers(3, 6))), 4, (0, y + 2, 0))
    fan.decal(dot(0, 0, r * 0.14), (0, y + 4, 0), *TOP, shade=0.75)
    y += 4 + g
    cover = Part("cover", pal(["white", "gray", "silver", "black", "blue"]))
    cover.cyl(r, 3, (0, y + 1.5, 0), n=64)
    for k in np.linspace(0.3, 0.9, 5):
        cover.decal(circle_profile(r * k, 56), (0, y + 3, 0), *TOP,
                    holes=[circle_profile(r * (k - 0.035), 56)], shade=0.62)
    return [cover, fan, motor, housing, *parts]

