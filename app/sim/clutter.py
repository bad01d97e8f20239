"""Distractors on a randomised cell's table: what they are, where the cell allows them, and
their seeded placement (the occluder in front of the product, the rest clear of the product,
the deposit, the marker and the arm's paths, all inside the work camera's image)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from app.sim.appearance import tint_within
from app.vision.colors import COLOR_RGB

# Everyday things found on a workbench, as boxes (full extents x, y, z in metres).
CLUTTER_KINDS: dict[str, tuple[float, float, float]] = {
    "mug": (0.08, 0.08, 0.09), "phone": (0.075, 0.15, 0.012), "screwdriver": (0.025, 0.19, 0.025),
    "tape": (0.09, 0.09, 0.045), "carton": (0.12, 0.08, 0.06), "block": (0.05, 0.05, 0.05),
}
FOOTPRINT_MARGIN = 0.07  # m between a distractor and the product's footprint
OCCLUDER_GAP = 0.01  # m between the occluder and the product's front
OCCLUDER_RISE = 0.05  # m the occluder stands above the product's top


@dataclass(frozen=True)
class ClutterItem:
    """A static distractor box: what it is, its size, centre, yaw and colour."""

    name: str
    size: tuple[float, float, float]
    position: tuple[float, float, float]
    yaw: float
    rgb: tuple[int, int, int]
    role: str = "distractor"  # or "target_colour", "occluder"


@dataclass(frozen=True)
class ClutterZone:
    """Where the cell allows distractors: the product's footprint to keep clear of (and to
    stand in front of), circles and corridors to keep out of, and what the camera sees."""

    product_xy: tuple[float, float]
    product_half: tuple[float, float]  # footprint half extents in the product frame
    product_yaw: float
    product_top: float  # z of the product's highest top face
    camera_xy: tuple[float, float]
    visible: Callable[[tuple[float, float, float]], bool]  # a world point is in the image
    keep_out: list[tuple[tuple[float, float], float]] = field(default_factory=list)
    corridors: list[tuple[tuple[float, float], tuple[float, float], float]] = \
        field(default_factory=list)  # segment ends and half width: the arm's reach paths
    target_colours: list[str] = field(default_factory=list)  # colours of removable parts
    product_colours: list[str] = field(default_factory=list)


def footprint_distance(xy: np.ndarray, centre: tuple[float, float],
                       half: tuple[float, float], yaw: float) -> float:
    """Distance (m) from a point to a footprint rectangle (centre, half extents, yaw); 0 inside."""
    c, s = math.cos(yaw), math.sin(yaw)
    d = np.asarray(xy, float)[:2] - np.asarray(centre, float)
    local = np.abs([c * d[0] + s * d[1], -s * d[0] + c * d[1]]) - np.asarray(half, float)
    return float(np.linalg.norm(np.maximum(local, 0.0)))


def _segment_distance(xy: np.ndarray, a: tuple[float, float], b: tuple[float, float]) -> float:
    a_, b_ = np.asarray(a, float), np.asarray(b, float)
    ab = b_ - a_
    t = 0.0 if not ab.any() else float(np.clip(np.dot(xy - a_, ab) / np.dot(ab, ab), 0.0, 1.0))
    return float(np.linalg.norm(xy - (a_ + t * ab)))


def _corners(xy: np.ndarray, size: tuple[float, float, float],
             yaw: float) -> list[tuple[float, float, float]]:
    """The eight corners of a box standing on the table."""
    c, s = math.cos(yaw), math.sin(yaw)
    out = []
    for dx, dy in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        x, y = dx * size[0] / 2, dy * size[1] / 2
        out += [(float(xy[0] + c * x - s * y), float(xy[1] + s * x + c * y), z)
                for z in (0.0, size[2])]
    return out


def _occluder(zone: ClutterZone, side_sign: float, offset: float,
              rgb: tuple[int, int, int]) -> ClutterItem:
    """A tall box just in front of the product (towards the camera), `offset` of its half
    width off the centre line to one side, so it hides a front corner of the product while
    the top centres stay clear for the cup."""
    towards = np.subtract(zone.camera_xy, zone.product_xy)
    towards /= max(float(np.linalg.norm(towards)), 1e-9)
    side = np.array([-towards[1], towards[0]])
    c, s = math.cos(zone.product_yaw), math.sin(zone.product_yaw)
    axes = (np.array([c, s]), np.array([-s, c]))
    reach = sum(abs(float(np.dot(towards, ax))) * h for ax, h in zip(axes, zone.product_half,
                                                                      strict=True))
    width = sum(abs(float(np.dot(side, ax))) * h for ax, h in zip(axes, zone.product_half,
                                                                     strict=True))
    size = (0.06, 0.06, zone.product_top + OCCLUDER_RISE)
    lateral = side_sign * offset * width
    xy = np.asarray(zone.product_xy) + towards * (reach + OCCLUDER_GAP + size[1] / 2) \
        + side * lateral
    yaw = math.atan2(towards[1], towards[0]) - math.pi / 2  # square on to the camera
    return ClutterItem("occluder_bottle", size, (float(xy[0]), float(xy[1]), size[2] / 2), yaw,
                       rgb, role="occluder")


def _place_occluder(zone: ClutterZone, draw: np.random.Generator,
                    rgb: tuple[int, int, int]) -> ClutterItem | None:
    """The occluder at a front corner of the product that is free and in view, or None."""
    side = float(draw.choice([-1.0, 1.0]))
    for flip in (side, -side):  # the other front corner if the first is not free
        item = _occluder(zone, flip, float(draw.uniform(0.45, 0.75)), rgb)
        if (not any(math.dist(item.position[:2], c) < r + 0.05 for c, r in zone.keep_out)
                and all(zone.visible(x) for x in _corners(np.asarray(item.position[:2]),
                                                          item.size, item.yaw))):
            return item
    return None


def _is_free(zone: ClutterZone, items: list[ClutterItem], xy: np.ndarray,
             size: tuple[float, float, float], yaw: float) -> bool:
    """Whether a box there keeps clear of the product, the keep-out circles, the arm's
    corridors and the items placed so far, and stands wholly in the camera's view."""
    radius = math.hypot(size[0], size[1]) / 2
    gap = footprint_distance(xy, zone.product_xy, zone.product_half, zone.product_yaw)
    if gap < FOOTPRINT_MARGIN + radius:
        return False
    if any(math.dist(xy, c) < r + radius for c, r in zone.keep_out):
        return False
    if any(_segment_distance(xy, a, b) < hw + radius for a, b, hw in zone.corridors):
        return False
    if any(math.dist(xy, it.position[:2]) < radius + math.hypot(*it.size[:2]) / 2 + 0.03
           for it in items):
        return False
    return all(zone.visible(corner) for corner in _corners(xy, size, yaw))


def _place_distractor(zone: ClutterZone, draw: np.random.Generator, items: list[ClutterItem],
                      k: int, role: str, rgb: tuple[int, int, int]) -> ClutterItem | None:
    """The k-th distractor at the first free spot of up to 300 draws, or None."""
    kind = ("carton" if role == "target_colour"
            else str(draw.choice([n for n in CLUTTER_KINDS if n != "carton"])))
    size = CLUTTER_KINDS[kind]
    for _ in range(300):
        xy = np.asarray(zone.product_xy) + draw.uniform([-0.65, -0.45], [0.65, 0.45])
        yaw = float(draw.uniform(-math.pi, math.pi))
        if _is_free(zone, items, xy, size, yaw):
            return ClutterItem(f"{kind}_{k}", size, (float(xy[0]), float(xy[1]), size[2] / 2),
                               yaw, rgb, role)
    return None


def plan_clutter(zone: ClutterZone, rng: np.random.Generator, count: int, *,
                 target_colour: bool, occluder: bool, tint: float) -> list[ClutterItem]:
    """Up to `count` distractors in places the zone allows (fewer if the table is full)."""
    spare = [n for n in COLOR_RGB if n not in zone.product_colours] or list(COLOR_RGB)
    # The occluder and the target-coloured one count among `count` (made even if it is 0).
    roles = ["occluder"] * occluder
    roles += ["target_colour"] * (target_colour and bool(zone.target_colours))
    roles += ["distractor"] * max(0, count - len(roles))
    items: list[ClutterItem] = []
    for k, role in enumerate(roles):
        draw = np.random.default_rng(rng.integers(2**63))  # one sub-stream per item
        colour = (str(draw.choice(zone.target_colours)) if role == "target_colour"
                  else str(draw.choice(spare)))
        rgb = tint_within(colour, draw, tint)
        item = (_place_occluder(zone, draw, rgb) if role == "occluder"
                else _place_distractor(zone, draw, items, k, role, rgb))
        if item is not None:
            items.append(item)
    return items
