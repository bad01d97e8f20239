"""A cell of its own, derived: where the product stands for an arm whose tool-down workspace
does not hold the standard cell's product (`product_origin: suggested`).

The candidates lie on the table in front of the base, along the direction from the base to
the standard product (or, when none serves there, another side of the base), at radii of the
tool-down workspace (app.sim.workspace); one is kept when every pick point of every product
offered at every corner of the envelope lies inside the workspace, the footprints lie on the
table with a margin, inside the work camera's image and clear of the robot's standing part,
and the solver, run again, reaches every pick point with the cup down and every approach
point in a posture clear of the cell.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pybullet as p

from app.sim.collision import CLEARANCE
from app.sim.products import ProductSpec
from app.sim.reach_checks import beside_product, reachable_after
from app.sim.work_points import footprints_of, work_points
from app.sim.workspace import fmt, locate, turned_workspace
from app.sim.world import PRODUCT_ORIGIN, TABLE_CENTRE_XY, TABLE_SIZE

ORIGIN_STEP = 0.02  # m between the radii tried
TABLE_MARGIN = 0.05  # m a footprint keeps inside the table's edge
IMAGE_MARGIN = 15  # px a footprint's corner keeps inside the work camera's image
MAX_VERIFIED = 6  # candidates the solver checks, the best radius first
TURNS = (180.0, 90.0, -90.0)  # degrees about the base's vertical axis, tried in turn


def _corners(footprint: tuple) -> list[tuple[float, float]]:
    (cx, cy), (hx, hy), yaw, _ = footprint
    c, s = math.cos(yaw), math.sin(yaw)
    return [(cx + c * dx - s * dy, cy + s * dx + c * dy)
            for dx in (-hx, hx) for dy in (-hy, hy)]


def _fits(cell: Any, footprints: list[tuple]) -> bool:
    """Whether every footprint's corners lie on the table with a margin and inside the work
    camera's image (the product on its top)."""
    (tx, ty), half = TABLE_CENTRE_XY, (TABLE_SIZE[0] / 2 - TABLE_MARGIN,
                                      TABLE_SIZE[1] / 2 - TABLE_MARGIN)
    spec = cell.camera.spec
    for fp in footprints:
        for x, y in _corners(fp):
            if abs(x - tx) > half[0] or abs(y - ty) > half[1]:
                return False
            uv = cell.camera.project((x, y, fp[3]))
            if uv is None or not (IMAGE_MARGIN <= uv[0] <= spec.width - IMAGE_MARGIN
                                  and IMAGE_MARGIN <= uv[1] <= spec.height - IMAGE_MARGIN):
                return False
    return True


def _clear_of_base(cell: Any, footprints: list[tuple]) -> bool:
    """Whether each footprint's bounding box keeps CLEARANCE from the bounding box of every
    link of the robot's standing part (the base and the links before the first arm joint)
    that spans some of the product's height: boxes, not the disc a moved base is checked with
    (app.sim.reach_checks.base_clear_of), since the product here comes to a base that stays."""
    arm = cell.arm
    boxes = [p.getAABB(arm.body, k, physicsClientId=cell.cid)
             for k in (-1, *range(0, arm.joints[0]))]
    for fp in footprints:
        xs, ys = zip(*_corners(fp), strict=True)
        for lo, hi in boxes:
            if beside_product(lo, hi, fp[3]) and (
                    min(xs) - CLEARANCE < hi[0] and lo[0] < max(xs) + CLEARANCE
                    and min(ys) - CLEARANCE < hi[1] and lo[1] < max(ys) + CLEARANCE):
                return False
    return True


def _candidates(cell: Any, workspace: dict[str, Any], products: tuple[ProductSpec, ...],
                placements: list[dict[str, float]]) -> list[tuple[float, np.ndarray, list]]:
    """Each radius whose shift of the product puts all its work inside the workspace, with
    that shift (world) and the footprints moved so, the radius nearest the middle of those
    that fit first."""
    t = cell.template.model_copy(update={"product_origin": None})
    points = work_points(t, products, placements)
    prints = footprints_of(t, products, placements)
    centre = np.mean([fp[0] for fp in prints], axis=0)
    a = math.radians(workspace["azimuth_deg"])
    r_lo, r_hi = workspace["radius_band"]
    fitting = []
    for r in np.arange(r_lo, r_hi + 1e-9, ORIGIN_STEP):
        target = cell.template.to_world((r * math.cos(a), r * math.sin(a), 0.0))
        shift = np.array([target[0] - centre[0], target[1] - centre[1], 0.0])
        moved = [((fp[0][0] + shift[0], fp[0][1] + shift[1]), *fp[1:]) for fp in prints]
        # The pick points against the grid; the approach points above them, where the grid's
        # rows narrow, are left to the solver.
        inside = all(locate(workspace, cell.template.to_base(w["pick"] + shift))["cause"]
                     is None for w in points)
        if inside and _fits(cell, moved):
            fitting.append((float(r), shift, moved))
    if not fitting:
        return []
    middle = (fitting[0][0] + fitting[-1][0]) / 2
    return sorted(fitting, key=lambda x: abs(x[0] - middle))


def suggest_product_origin(cell: Any, workspace: dict[str, Any],
                           products: tuple[ProductSpec, ...],
                           placements: list[dict[str, float]]) -> dict[str, Any] | None:
    """A product origin (world frame) on the table in front of the base at which the arm does
    all the work of `products` at `placements`, checked by the solver: {"product_origin",
    "radius_m", "detail"}, or None when no radius of the workspace serves."""
    t = cell.template.model_copy(update={"product_origin": None})
    points = work_points(t, products, placements)
    # Towards the standard product first; then the other sides of the base, for an arm that
    # reaches down on one side only (a shoulder offset, a joint that turns one way).
    candidates = []
    for degrees in (0.0, *TURNS):
        ws = workspace if not degrees else turned_workspace(cell, degrees)
        if ws.get("profile"):
            candidates = _candidates(cell, ws, products, placements)
        if candidates:
            break
    for r, shift, moved in candidates[:MAX_VERIFIED]:
        if not _clear_of_base(cell, moved):
            continue
        if not reachable_after(cell, [w["pick"] + shift for w in points], np.zeros(3),
                               [w["above"] + shift for w in points]):
            continue
        origin = [round(float(v), 3) for v in np.asarray(PRODUCT_ORIGIN) + shift]
        return {"product_origin": origin, "radius_m": round(r, 3),
                "detail": f"the product frame at {fmt(origin)} (world), {r:.2f} m in front of "
                          "the base along its tool-down workspace; checked: the solver reaches "
                          "every pick point with the cup down and the approach points in "
                          "postures clear of the cell, for every product offered at every "
                          "corner of the envelope"}
    return None


__all__ = ["suggest_product_origin"]
