"""Dry-run checks of the work itself: the deposit reachable with the cup down, and every removal
of a product as a real pick-and-place from where a perfect perception would put the pick, with
what to change in the template when one fails."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from app.errors import MotionFailed
from app.pipeline.schemas import Action
from app.sim.arm import DOWN
from app.sim.cell import SimCell
from app.sim.ik_goals import IK_TOL
from app.sim.primitives import APPROACH_HEIGHT
from app.sim.products import ProductSpec
from app.sim.robot import RobotTemplate
from app.sim.validate_report import Check
from app.sim.world import PRODUCT_ORIGIN, Placement, in_deposit, product_frame

MAX_PENETRATION_MM = 5.0  # deeper than this into the scene and a pick is not clean


def check_deposit(cell: SimCell) -> Check:
    """The deposit can be reached with the cup down (or tilted, which throws parts)."""
    deposit = np.asarray(cell.deposit_world, float)
    where = np.round(deposit, 3).tolist()
    distance = float(np.linalg.norm(deposit - np.asarray(cell.template.base_pose.xyz)))
    data = {"deposit_world": where, "distance_m": round(distance, 3)}
    try:
        q = cell.motion.release_config(deposit)
    except MotionFailed as exc:
        hint = ("set deposit: to a point within reach in the base frame, or move base_pose "
                "closer to the deposit") if exc.reason == "unreachable" else \
            "a home turned towards the deposit gives IK a better start"
        return Check("deposit_reachable", False, f"{exc} ({distance:.2f} m from the base)",
                     hint, data)
    tilt = cell.motion.release_tilt_deg
    data.update(tilt_deg=tilt, release_q=[round(float(v), 3) for v in q])
    if tilt > 0:
        return Check("deposit_reachable", True, f"the deposit {where} is reached only with the "
                     f"cup tilted {tilt:.0f} degrees", "a tilted release throws the part: set "
                     "deposit: (base frame) where the cup reaches straight down", data)
    return Check("deposit_reachable", True, f"the deposit {where} is reached straight down",
                 data=data)


def _pick_point(product: ProductSpec, part_id: str, placement: dict[str, float],
                template: RobotTemplate, origin: tuple[float, float, float]) -> np.ndarray:
    """Where a perfect perception would put the pick: above the part's top centre (world)."""
    part = product.part(part_id)
    (x, y, z), yaw = _product_frame_at(placement, origin)
    c, s = math.cos(yaw), math.sin(yaw)
    px, py, pz = part.position
    top = z + pz + part.size[2] / 2
    return np.array([x + c * px - s * py, y + s * px + c * py, top + template.marker_to_base[2]])


def _product_frame_at(placement: dict[str, float], origin: tuple[float, float, float]
                     ) -> tuple[tuple[float, float, float], float]:
    """The product frame of a placement in a cell whose product origin is `origin`."""
    built = Placement.from_dict(placement)
    (x, y, z), yaw = product_frame(built)
    shift = np.asarray(origin) - np.asarray(PRODUCT_ORIGIN)
    return (x + shift[0], y + shift[1], z + shift[2]), yaw


def check_picks(template: RobotTemplate, product: ProductSpec,
                 placement: dict[str, float]) -> Check:
    """Every removal of `product` at `placement` as a real pick-and-place, in order."""
    where = ", ".join(f"{k}={v:+.2f}" for k, v in placement.items())
    name = f"pick_{product.name}_{where.replace(' ', '')}"
    done: list[str] = []
    with SimCell(product, template, placement) as cell:
        deposit = cell.describe().deposit
        for part_id in product.removal_order():
            point = _pick_point(product, part_id, placement, template, cell.product_origin())
            action = Action(type="pick_and_place", object_id=part_id,
                            move_from=tuple(template.to_base(point)), move_to=deposit,
                            description=f"remove the {part_id}")
            result = cell.execute(action)
            data = {"product": product.name, "placement": placement, "part": part_id,
                    "removed": list(done)}
            if not result.ok:
                return Check(name, False, f"{product.name} at {where}: picking the {part_id} "
                             f"failed ({result.reason}): {result.message}",
                             _pick_advice(cell, point, result.reason), data)
            if result.max_penetration_mm > MAX_PENETRATION_MM:
                segment, contact = cell.motion.deepest_contact or ("?", "the scene")
                return Check(name, False, f"{product.name} at {where}: picking the {part_id} "
                             f"pushed the robot {result.max_penetration_mm:.1f} mm deep during "
                             f"the {segment} ({contact})", _penetration_advice(segment), data)
            pos, _ = p.getBasePositionAndOrientation(cell.scene.parts[part_id],
                                                     physicsClientId=cell.cid)
            if not in_deposit(pos, cell.deposit_world):
                return Check(name, False, f"{product.name} at {where}: the {part_id} was "
                             f"released but landed at {np.round(pos, 3).tolist()}, off the "
                             "deposit", "set deposit: where the cup reaches straight down",
                             data)
            done.append(part_id)
    return Check(name, True, f"{product.name} at {where}: {len(done)} parts picked and "
                 "deposited", data={"product": product.name, "placement": placement,
                                    "removed": done})


def _penetration_advice(segment: str) -> str:
    """What to change when the arm went into the scene on a move nobody plans around."""
    if segment in ("descend", "lift", "recover_lift"):
        return ("straight moves follow IK from the posture above the part, unplanned: a home "
                "above and facing the product gives IK postures that keep the arm clear")
    return "check the collision shapes of the links named"


def _pick_advice(cell: SimCell, point: np.ndarray, reason: str | None) -> str | None:
    """What to change when a pick fails: a home IK starts well from, or more reach."""
    arm = cell.arm
    if reason == "unreachable":
        base = np.asarray(cell.template.base_pose.xyz, float)
        towards = (point - base)[:2] / max(1e-9, float(np.linalg.norm((point - base)[:2])))
        moved = base.copy()
        moved[:2] += towards * 0.05
        return (f"the point is {np.linalg.norm((point - base)[:2]):.2f} m out and "
                f"{point[2] - base[2]:.2f} m up from the base, beyond its reach with the cup "
                "down: move the base towards the product (5 cm: base_pose xyz "
                f"{np.round(moved, 3).tolist()}), or if the arm cannot, the product "
                "(product_origin)")
    if reason != "no_path":
        return None
    above = point + np.array([0.0, 0.0, APPROACH_HEIGHT])
    cell.checker.obstacles = cell.motion._obstacles()
    facing = arm.facing(above)
    with cell.checker.checking():
        q_home, err_home = arm.ik(above, DOWN, seed=arm.home)
        q_face, err_face = arm.ik(above, DOWN, seed=facing)
        home_bad = err_home > IK_TOL or cell.checker.first_contact(q_home) is not None
        face_ok = err_face <= IK_TOL and cell.checker.first_contact(q_face) is None
        facing_clear = cell.checker.first_contact(facing) is None
    if home_bad and face_ok and facing_clear:
        return ("IK starts from home, and from this home it finds a posture that collides; "
                "from a home turned to face the product it finds a clear one: try home: "
                f"{[round(float(v), 3) for v in facing]}")
    return "a home above and facing the product gives IK and the planner a better start"
