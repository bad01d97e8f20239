"""The product catalogue and the explode directions applied to a built product."""

from __future__ import annotations

from dataclasses import dataclass

import devices
import mechanisms
import numpy as np
from solids import Part, rot_x, rot_z


@dataclass(frozen=True)
class Product:
    """A kind of product: its display name, builder and the explode directions that suit it."""

    key: str
    name: str
    build: object
    explodes: tuple
    gap: float
    views: tuple = ("iso", "dimetric", "oblique", "side", "perspective")


FACE_ON = ("iso", "dimetric", "oblique", "perspective")  # flat stacks: no edge-on side view
CATALOGUE = [
    Product("power_bank", "power bank", devices.power_bank,
            ("up", "up", "sideways", "towards", "tilted"), 14),
    Product("laptop", "laptop", devices.laptop, ("up", "up", "tilted", "sideways"), 22,
            FACE_ON),
    Product("radio", "handheld radio", devices.radio, ("up", "towards", "tilted", "sideways"),
            15, FACE_ON),
    Product("speaker", "speaker", devices.speaker, ("towards", "up", "sideways", "tilted"), 20),
    Product("gearbox", "gearbox", mechanisms.gearbox, ("up", "up", "tilted", "sideways"), 15),
    Product("toy_car", "toy car", mechanisms.toy_car, ("up", "up", "tilted"), 11),
    Product("drawer_cabinet", "drawer cabinet", mechanisms.drawer_cabinet, ("native",), 10),
    Product("lamp", "desk lamp", mechanisms.lamp, ("up", "up", "sideways", "tilted"), 12),
    Product("desk_fan", "desk fan", mechanisms.desk_fan, ("towards", "sideways", "tilted"), 26),
]


def explode_rotation(mode: str, rng) -> np.ndarray:
    """The rotation taking the builders' +y explode axis to the chosen direction."""
    if mode == "sideways":
        return rot_z(float(rng.choice([-90, 90])))
    if mode == "towards":
        return rot_x(90)
    if mode == "tilted":
        return rot_x(rng.uniform(-15, 15)) @ rot_z(float(rng.choice([-1, 1]) * rng.uniform(22, 45)))
    return np.eye(3)


def build(product: Product, rng, mode: str) -> tuple[list[Part], np.ndarray]:
    """The product's parts exploded with a random gap and turned, and the unit explode axis."""
    parts = product.build(rng, product.gap * float(rng.uniform(0.8, 2.0)))
    rot = explode_rotation(mode, rng)
    for p in parts:
        p.move(rot)
    return parts, rot @ (np.array([0.0, 0.0, 1.0]) if mode == "native" else np.array([0.0, 1, 0]))


def bounds(parts: list[Part]) -> tuple[np.ndarray, float]:
    """Centre and radius of the scene's bounding box."""
    pts = np.vstack([p.points() for p in parts])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return (lo + hi) / 2, float(np.linalg.norm(hi - lo) / 2)
