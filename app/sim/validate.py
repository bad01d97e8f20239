"""Checks a robot template before it is accepted: does the robot load and can it do the job?

Each check runs in a scratch pybullet DIRECT client (a whole SimCell with the SB product at the
default placement), so what passes here is what a job will build. A failed check raises
BadInput with the reason; the API turns it into a 422.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pybullet as p

from app.errors import ActFlexError, BadInput, MotionFailed
from app.sim.primitives import APPROACH_HEIGHT, IK_TOL
from app.sim.products import SB, ProductSpec
from app.sim.robot import RobotTemplate


def _check_urdf(template: RobotTemplate) -> dict[str, Any]:
    """The URDF loads, the arm joints are movable joints and the tool link exists."""
    path = template.urdf_path()
    cid = p.connect(p.DIRECT)
    try:
        try:
            body = p.loadURDF(path, useFixedBase=True, physicsClientId=cid)
        except p.error as exc:
            raise BadInput(f"URDF {template.urdf!r} does not load in pybullet: {exc}") from exc
        n = p.getNumJoints(body, physicsClientId=cid)
        if not 0 <= template.tool_link < n:
            raise BadInput(f"tool_link {template.tool_link} does not exist: the URDF has links "
                           f"0..{n - 1}")
        for j in [*template.arm_joints, *template.fixed_joints]:
            if not 0 <= j < n:
                raise BadInput(f"joint {j} does not exist: the URDF has joints 0..{n - 1}")
            info = p.getJointInfo(body, j, physicsClientId=cid)
            if info[2] not in (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC):
                raise BadInput(f"joint {j} ({info[1].decode()}) is not a movable joint")
        tool = p.getJointInfo(body, template.tool_link, physicsClientId=cid)[12].decode()
        return {"urdf": path, "links": n, "tool_link": tool}
    finally:
        p.disconnect(physicsClientId=cid)


def validate_template(template: RobotTemplate, product: ProductSpec = SB) -> dict[str, Any]:
    """Run every check; returns what was found, raises BadInput with the first failure."""
    from app.sim.cell import SimCell  # the cell imports this package's modules

    report = _check_urdf(template)
    try:
        cell = SimCell(product, template, {})
    except ActFlexError:
        raise
    except Exception as exc:  # pybullet raises plain errors for what a template got wrong
        raise BadInput(f"the cell cannot be built with this robot: {exc}") from exc
    try:
        arm, checker = cell.arm, cell.checker
        # Only the base (links up to the first arm joint's) may stand on the table at home.
        grounded = sorted(k for k in checker.table_ok if k > template.arm_joints[0])
        if grounded:
            raise BadInput(f"links {grounded} touch the table in the home configuration")
        checker.obstacles = cell.motion._obstacles()
        with checker.checking():
            if not checker.valid(arm.home):
                raise BadInput("the home configuration collides with the cell or the robot "
                               f"itself (clearance {checker.clearance * 100:.0f} cm)")
        deposit = template.to_world(cell.describe().deposit)
        try:
            cell.motion.release_config(deposit)
        except MotionFailed as exc:
            raise BadInput(f"the deposit {np.round(deposit, 3).tolist()} (world) is not "
                           f"reachable: {exc}") from exc
        top = max(pt.position[2] + pt.size[2] / 2 for pt in product.parts)
        origin = np.asarray(cell.product_origin())
        above = origin + np.array([0.0, 0.0, top + APPROACH_HEIGHT])
        _, err = arm.ik(above)
        if err > IK_TOL:
            raise BadInput(f"the point {np.round(above, 3).tolist()} above the product is not "
                           f"reachable (IK error {err * 100:.1f} cm)")
        report.update(home_collision_free=True, deposit_reachable=True,
                      above_product_reachable=True,
                      deposit_base=[round(v, 4) for v in cell.describe().deposit])
        return report
    finally:
        cell.close()


def dry_run(template: RobotTemplate) -> dict[str, Any]:
    """The validation report of `template`, never raising for what the template gets wrong:
    {"ok", "robot", "checks": [{"name", "ok", "detail", "suggestion", "data"}], "views":
    {"camera": PNG data URI, "overview": PNG data URI}, "seconds"}."""
    try:
        found = validate_template(template)
        checks = [{"name": "legacy", "ok": True, "detail": "every check passed",
                   "suggestion": None, "data": found}]
    except BadInput as exc:
        checks = [{"name": "legacy", "ok": False, "detail": str(exc), "suggestion": None,
                   "data": {}}]
    return {"ok": all(c["ok"] for c in checks), "robot": template.name, "checks": checks,
            "views": {}, "seconds": 0.0}
