"""What a moved base and a held part must keep clear of: the checks the dry run's advice and
the suggested deposit rerun on the arm (app.sim.cell.SimCell) before they propose a change."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pybullet as p

from app.sim.collision import CLEARANCE
from app.sim.tool_suggest import hand_links
from app.sim.workspace import moved_base, reached

# What a moved base must keep clear of: each product's footprint at each placement, as
# (centre xy, half extents along its axes, yaw, top z) in the world frame.
Footprint = tuple[tuple[float, float], tuple[float, float], float, float]


def beside_product(lo: Any, hi: Any, top: float) -> bool:
    """Whether a link's box spans some of a product's height: from the table top (z = 0; a
    base standing on the floor under the table's edge is below it) to the product's top."""
    return lo[2] <= top and hi[2] >= 0.0


def base_clear_of(cell: Any, shift: np.ndarray, turn: float,
                  footprints: list[Footprint]) -> bool:
    """Whether the robot's standing part (the base and the links before the first arm joint),
    moved so, keeps CLEARANCE from every product footprint it overlaps in height."""
    arm, cid = cell.arm, cell.cid
    standing = [-1, *range(0, arm.joints[0])]
    with moved_base(cell, shift, turn):
        boxes = [p.getAABB(arm.body, k, physicsClientId=cid) for k in standing]
    for lo, hi in boxes:
        centre = (np.asarray(lo[:2]) + np.asarray(hi[:2])) / 2
        radius = float(np.linalg.norm(np.asarray(hi[:2]) - np.asarray(lo[:2]))) / 2
        for (cx, cy), (hx, hy), yaw, top in footprints:
            if not beside_product(lo, hi, top):
                continue
            c, s = math.cos(-yaw), math.sin(-yaw)
            dx, dy = centre[0] - cx, centre[1] - cy
            lx, ly = abs(c * dx - s * dy), abs(s * dx + c * dy)
            gap = math.hypot(max(0.0, lx - hx), max(0.0, ly - hy))
            if gap < radius + CLEARANCE:
                return False
    return True


def reachable_after(cell: Any, points_world: list[np.ndarray], base_shift: np.ndarray,
                    clear_points: list[np.ndarray] = (), turn: float = 0.0,
                    footprints: list[Footprint] = (),
                    held: tuple[float, float, float] | None = None) -> bool:
    """Whether, with the arm's base moved by `base_shift` (world) and turned by `turn` (rad)
    about its vertical axis, its standing part clear of every product footprint, the cup
    reaches every point pointing down, and reaches each of `clear_points` in a posture clear
    of the cell and of the arm itself (holding a part of size `held` clear of the arm, when
    given): the solver and the collision checker run again on the moved arm."""
    arm, checker = cell.arm, cell.checker
    if (base_shift.any() or turn) and not base_clear_of(cell, base_shift, turn,
                                                        list(footprints)):
        return False
    checker.obstacles = cell.motion._obstacles()
    with moved_base(cell, base_shift, turn), arm.probing():
        for pt in points_world:
            if reached(arm, np.asarray(pt, float), None) is None:
                return False
        for pt in clear_points:
            q = reached(arm, np.asarray(pt, float), None)
            if q is None:
                return False
            with checker.checking():
                if checker.first_contact(q) is not None:
                    return False
            if held is not None and held_clear(cell, q, held) is not None:
                return False
    return True

def end_effector(arm: Any) -> set[int]:
    """The links the last arm joint moves rigidly with the cup (the hand): the planner ignores
    what the held part touches of them at the grip, and so does the deposit's check."""
    return hand_links(arm.body, arm.cid, arm.joints[-1])


def held_clear(cell: Any, q: np.ndarray, size: tuple[float, float, float]) -> str | None:
    """Whether a part of `size` held under the cup at q keeps clear of the arm and the table;
    what it touches, or None."""
    arm, cid = cell.arm, cell.cid
    half = [v / 2 for v in size]
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
    box = p.createMultiBody(0.0, shape, physicsClientId=cid)
    try:
        with arm.probing():
            arm.set(q)
            tip = arm.tool_point()
            p.resetBasePositionAndOrientation(box, (tip[0], tip[1], tip[2] - half[2] - 0.002),
                                              (0, 0, 0, 1), physicsClientId=cid)
            hand = end_effector(arm)
            for body, what in ((arm.body, "the arm"), (cell.scene.table, "the table")):
                near = p.getClosestPoints(box, body, 0.01, physicsClientId=cid)
                if body == arm.body:  # the hand holds the part as at the grip: not a contact
                    near = [pt for pt in near if pt[4] not in hand]
                if near:
                    name = (cell.checker.links.get(near[0][4], near[0][4])
                            if body == arm.body else "")
                    return f"the held part touches {what}{f' (link {name!r})' if name else ''}"
    finally:
        p.removeBody(box, physicsClientId=cid)
    return None


def largest_part(products: Any) -> tuple[float, float, float]:
    """The largest removable part's size among `products` (by footprint)."""
    parts = [pt for product in products for pt in product.parts if pt.rests_on]
    if not parts:
        return (0.05, 0.05, 0.02)
    best = max(parts, key=lambda pt: pt.size[0] * pt.size[1])
    return tuple(float(v) for v in best.size)  # type: ignore[return-value]


__all__ = ["Footprint", "base_clear_of", "end_effector", "held_clear", "largest_part",
           "reachable_after"]
