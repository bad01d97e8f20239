"""Geometry of the sixth drawing set's generator (generate.py): the products as stacks of
boxes and cylinders, the stack turned to its explode axis, the camera, and the faces of a box
and of a cylinder."""

from __future__ import annotations

import math
import random

import numpy as np

# ------------------------------------------------------------------------------ products


def _layer(name, kind, size, copies=1):
    """One layer of a stack: `copies` identical parts side by side (touching)."""
    return {"name": name, "kind": kind, "size": size, "copies": copies}


def product(rng: random.Random) -> tuple[str, str, list[dict]]:
    """A random product: (title, task, layers from the base up)."""
    kind = rng.choice(["pack", "router", "toolbox", "cabinet", "fan", "gearbox"])
    w, d = rng.uniform(3.0, 5.0), rng.uniform(2.0, 3.5)
    if kind == "pack":
        n = rng.randint(2, 6)
        cell = rng.choice(["box", "cyl"])
        cw = w / n
        layers = [_layer("case", "box", (w, d, rng.uniform(0.8, 1.4))),
                  _layer("cell", cell, (cw, min(d * 0.8, cw) if cell == "cyl" else d * 0.8,
                                        rng.uniform(1.0, 1.8)), n)]
        if rng.random() < 0.5:
            layers.append(_layer("plate", "box", (w * 0.9, d * 0.8, 0.15)))
        layers.append(_layer("lid", "box", (w, d, 0.3)))
        return "BATTERY PACK", "Disassemble the battery pack", layers
    if kind == "router":
        n = rng.randint(1, 4)
        return "WI-FI ROUTER", "Disassemble the router", [
            _layer("base", "box", (w, d, 0.5)), _layer("board", "box", (w * 0.8, d * 0.8, 0.15)),
            _layer("cover", "box", (w, d, 0.6)), _layer("antenna", "cyl", (0.25, 0.25, 1.8), n)]
    if kind == "toolbox":
        return "TOOL BOX", "Disassemble the toolbox", [
            _layer("case", "box", (w, d, 1.6)), _layer("tray", "box", (w * 0.9, d * 0.9, 0.5)),
            _layer("lid", "box", (w, d, 0.3)), _layer("handle", "box", (w * 0.5, 0.3, 0.3))]
    if kind == "cabinet":
        n = rng.randint(2, 4)
        return "DRAWER CABINET", "Disassemble the cabinet", [
            _layer("frame", "box", (w, d, 0.4)), _layer("drawer", "box", (w / n, d * 0.9, 0.9), n),
            _layer("top", "box", (w * 1.05, d * 1.05, 0.25))]
    if kind == "fan":
        return "FAN UNIT", "Disassemble the fan unit", [
            _layer("housing", "box", (w, w, 0.9)), _layer("motor", "cyl", (1.2, 1.2, 0.9)),
            _layer("fan", "cyl", (w * 0.8, w * 0.8, 0.2)), _layer("grille", "box", (w, w, 0.12))]
    n = rng.randint(2, 3)
    return "GEARBOX", "Disassemble the gearbox", [
        _layer("housing", "box", (w, d, 1.3)), _layer("gear", "cyl", (w / n, w / n, 0.35), n),
        _layer("cover", "box", (w, d, 0.3))]


def solids(layers: list[dict], axis: str, gap: float) -> list[dict]:
    """World solids {kind, lo, hi, axis, layer}: the stack built along local z, then turned so
    that the stack runs along `axis` (up: z, side: x, forward: -y)."""
    out, z = [], 0.0
    for index, layer in enumerate(layers):
        sx, sy, sz = layer["size"]
        n = layer["copies"]
        for k in range(n):
            x0 = -sx * n / 2 + k * sx
            lo, hi = np.array([x0, -sy / 2, z]), np.array([x0 + sx, sy / 2, z + sz])
            out.append({"kind": layer["kind"], "lo": lo, "hi": hi, "layer": index})
        z += sz + gap
    turn = {"up": [0, 1, 2], "side": [2, 1, 0], "forward": [0, 2, 1]}[axis]
    for s in out:
        lo, hi = s["lo"][turn], s["hi"][turn]
        if axis == "forward":  # the stack comes towards the viewer (world -y)
            lo, hi = lo * [1, -1, 1], hi * [1, -1, 1]
        s["lo"], s["hi"] = np.minimum(lo, hi), np.maximum(lo, hi)
        s["axis"] = {"up": 2, "side": 0, "forward": 1}[axis]
    return out


# ---------------------------------------------------------------------------- projection


def camera(rng: random.Random, explode: str):
    """A projection world -> (u, v, depth) and the unit vector towards the viewer (who looks
    from the front, -y): orthographic at a random azimuth and elevation, oblique or pinhole."""
    # Parts pulled towards the viewer hide each other unless seen well from the side.
    az = math.radians(rng.choice([-1, 1]) * rng.uniform(*((45, 70) if explode == "forward"
                                                           else (20, 70))))
    el = math.radians(rng.uniform(15, 45))
    kind = rng.choice(["ortho", "pinhole"] + (["ortho", "oblique"] if explode != "forward"
                                              else []))
    right = np.array([math.cos(az), math.sin(az), 0.0])
    back = np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)])
    up = np.cross(back, right)
    slant = rng.uniform(0.35, 0.6) * np.array([math.cos(0.6), math.sin(0.6)])
    if kind == "oblique":  # a receding y drawn up and to the right: this direction projects to 0
        back = np.array([slant[0], -1.0, slant[1]])
        back /= np.linalg.norm(back)
    dist = rng.uniform(14, 24)

    def project(p: np.ndarray) -> np.ndarray:
        p = np.atleast_2d(p)
        depth = -(p @ back)
        if kind == "oblique":  # the front face drawn true, depth at a slant
            return np.stack([p[:, 0] + slant[0] * p[:, 1], p[:, 2] + slant[1] * p[:, 1],
                             depth], 1)
        u, v = p @ right, p @ up
        if kind == "pinhole":
            f = dist / (dist + depth)
            u, v = u * f, v * f
        return np.stack([u, v, depth], 1)

    return project, back, kind


def box_faces(lo: np.ndarray, hi: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The six faces of a box as (corners 4x3, outward normal)."""
    faces = []
    for ax in range(3):
        for sign, val in ((-1, lo[ax]), (1, hi[ax])):
            o1, o2 = [a for a in range(3) if a != ax]
            quad = []
            for a, b in ((0, 0), (1, 0), (1, 1), (0, 1)):
                p = np.zeros(3)
                p[ax], p[o1], p[o2] = val, (lo, hi)[a][o1], (lo, hi)[b][o2]
                quad.append(p)
            n = np.zeros(3)
            n[ax] = sign
            faces.append((np.array(quad), n))
    return faces


def cyl_faces(lo: np.ndarray, hi: np.ndarray, ax: int, sides: int = 40):
    """A cylinder inside the box lo-hi with its axis along world axis `ax`: caps and sides."""
    o1, o2 = [a for a in range(3) if a != ax]
    c = (lo + hi) / 2
    r1, r2 = (hi[o1] - lo[o1]) / 2, (hi[o2] - lo[o2]) / 2
    ring = []
    for k in range(sides):
        t = 2 * math.pi * k / sides
        p = np.array(c)
        p[o1] += r1 * math.cos(t)
        p[o2] += r2 * math.sin(t)
        ring.append(p)
    ring = np.array(ring)
    bottom, top = ring.copy(), ring.copy()
    bottom[:, ax], top[:, ax] = lo[ax], hi[ax]
    n = np.zeros(3)
    n[ax] = 1
    faces = [(top, n, True), (bottom, -n, True)]
    for k in range(sides):
        j = (k + 1) % sides
        normal = (ring[k] + ring[j]) / 2 - c
        normal[ax] = 0
        faces.append((np.array([bottom[k], bottom[j], top[j], top[k]]),
                      normal / np.linalg.norm(normal), False))
    return faces
