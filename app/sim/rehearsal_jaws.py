"""The jaws' pick in the private rehearsal world (app/sim/rehearsal.py): the same four
questions as the cup's, asked of the open fingers along the grasp's line.

- reach: the jaws reach above the part and down to the grasp's fingertip height with their
  fingers along its line (`unreachable`);
- descend: the open fingers come down beside the part clear of the other believed parts
  (`collision`: a neighbour where a finger goes);
- lift: the part comes up between the fingers without pushing another up (`lifts_another`);
- transit and release: as the cup's, with the part between the fingers.

The part is not squeezed here (nothing is simulated): held, it keeps its pose on the tool
link, and the fingers stay open at the grasp's width, so the believed box between them, a
few millimetres smaller than believed, touches neither.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from app.errors import MotionFailed
from app.pipeline.cell import BelievedSolid, Prediction
from app.pipeline.schemas import Action
from app.sim.grasping import APPROACH_HEIGHT, jaw_orientation
from app.sim.ik_goals import IK_TOL
from app.sim.jaws import OPEN_MARGIN, JawGripper


def rehearse_jaw_pick(world: Any, jaws: JawGripper, action: Action,
                      parts: list[BelievedSolid], held: int | None,
                      left_out: set[int]) -> Prediction:
    """The questions of the module's docstring, in order, in `world` (a RehearsalWorld whose
    gripper is `jaws` for this rehearsal)."""
    grasp = action.grasp
    if grasp is None:
        return Prediction(ok=False, reason="unreachable", message="a jaw pick without a grasp")
    x, y, z = action.move_from
    template = world.template
    above = template.to_world((x, y, z + APPROACH_HEIGHT))
    tips = template.to_world((x, y, grasp.z))
    line = template.base_pose.rotation() @ np.array([math.cos(grasp.yaw),
                                                     math.sin(grasp.yaw), 0.0])
    jaws.set_width(min(jaws.jaw.stroke, grasp.width + OPEN_MARGIN))
    others = [b for k, b in enumerate(world.bodies) if k != held and k not in left_out]
    world.checker.obstacles = [*others, world.tray]
    orn, q_above = _aligned(world, above, line)
    if (problem := world._line(q_above, tips, "descend", orn=orn)) is not None:
        return problem
    if held is None:
        return Prediction(ok=True, message="no believed part between the fingers: the reach "
                                           "and the descent are clear")
    q_grip = world.arm.q()
    jaws.attach(world.bodies[held])
    world.checker.on_attach()
    world.checker.obstacles = world._lift_obstacles(parts, held, left_out)
    if (problem := world._line(q_grip, above, "lift", parts[held], orn=orn)) is not None:
        return problem
    world.checker.obstacles = [*others, world.tray]
    q_lifted = world.arm.q()
    q_release = world._release(template.to_world(action.move_to), q_lifted)
    if (problem := world._transit(q_lifted, q_release)) is not None:
        return problem
    return world._over_tray(q_release, parts[held])


def _aligned(world: Any, above: np.ndarray, line: np.ndarray
             ) -> tuple[tuple[float, ...], np.ndarray]:
    """The orientation with the fingers along `line` (either sense: the jaws are symmetric)
    and IK's configuration above the part with it; unreachable when neither reaches."""
    best = math.inf
    for sign in (1.0, -1.0):
        orn = jaw_orientation(sign * line)
        q, err = world.arm.ik(above, orn)
        best = min(best, err)
        if err <= IK_TOL:
            return orn, q
    raise MotionFailed(f"reach: the jaws cannot reach above the part at "
                       f"{np.round(world.template.to_base(above), 3).tolist()} (base frame) "
                       f"with their fingers along the grasp's line (IK error "
                       f"{best * 100:.1f} cm)", reason="unreachable")
