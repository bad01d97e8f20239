"""The work a template's cell asks of its arm, as a perfect perception would see it: each pick
point and the approach point above it, and each product's footprint (world frame), for the
products and placements the robot is offered in a cell with its product origin."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from app.sim.primitives import APPROACH_HEIGHT
from app.sim.products import ProductSpec
from app.sim.robot import RobotTemplate
from app.sim.world import PRODUCT_ORIGIN, Placement, footprint, product_frame


def pick_point(product: ProductSpec, part_id: str, placement: dict[str, float],
                template: RobotTemplate, origin: tuple[float, float, float]) -> np.ndarray:
    """Where a perfect perception would put the pick: above the part's top centre (world)."""
    part = product.part(part_id)
    (x, y, z), yaw = product_frame_at(placement, origin)
    c, s = math.cos(yaw), math.sin(yaw)
    px, py, pz = part.position
    top = z + pz + part.size[2] / 2
    return np.array([x + c * px - s * py, y + s * px + c * py, top + template.marker_to_base[2]])


def product_frame_at(placement: dict[str, float], origin: tuple[float, float, float]
                     ) -> tuple[tuple[float, float, float], float]:
    """The product frame of a placement in a cell whose product origin is `origin`."""
    built = Placement.from_dict(placement)
    (x, y, z), yaw = product_frame(built)
    shift = np.asarray(origin) - np.asarray(PRODUCT_ORIGIN)
    return (x + shift[0], y + shift[1], z + shift[2]), yaw


def work_points(template: RobotTemplate, products: tuple[ProductSpec, ...],
                placements: list[dict[str, float]]) -> list[dict[str, Any]]:
    """Every pick point of the work and the approach point above it (world frame), per product,
    placement and part: where a perfect perception would send the cup."""
    origin = template.product_origin or PRODUCT_ORIGIN
    out = []
    for product in products:
        for placement in placements:
            for part_id in product.removal_order():
                pick = pick_point(product, part_id, placement, template, origin)
                out.append({"product": product.name, "placement": placement, "part": part_id,
                            "pick": pick, "above": pick + np.array([0.0, 0.0, APPROACH_HEIGHT])})
    return out


def footprints_of(template: RobotTemplate, products: tuple[ProductSpec, ...],
                  placements: list[dict[str, float]]) -> list:
    """Each product's footprint at each placement (world frame): what a moved base must keep
    clear of (app.sim.workspace.base_clear_of)."""
    origin = np.asarray(template.product_origin or PRODUCT_ORIGIN) - np.asarray(PRODUCT_ORIGIN)
    out = []
    for product in products:
        top = max(pt.position[2] + pt.size[2] / 2 for pt in product.parts)
        for placement in placements:
            built = Placement.from_dict(placement)
            centre, half = footprint(product, built)
            out.append(((float(centre[0] + origin[0]), float(centre[1] + origin[1])),
                        (float(half[0]), float(half[1])), built.yaw,
                        float(built.z + origin[2] + top)))
    return out


__all__ = ["footprints_of", "pick_point", "product_frame_at", "work_points"]
