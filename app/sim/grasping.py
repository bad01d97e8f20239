"""The parallel-jaw pick: the open fingers come down beside the part along the grasp's line,
close under force control, lift and carry the part by friction to the deposit, and open.

Nothing holds the part but the fingers' contact (app.sim.jaws): the fingers closing on
nothing is `grip_failed`, the part slipping out on the way is `dropped`, a part turned in the
jaws on the way so that it stays wedged when they open is `stuck`, and a grasp the fingers do
not fit knocks the part (the verification's frames show where it went).
"""

from __future__ import annotations

import math
import time

import numpy as np
import pybullet as p

from app.errors import MotionFailed
from app.pipeline.schemas import Action
from app.sim.arm import DOWN
from app.sim.cartesian import CartesianMoves
from app.sim.jaws import CLOSE_TIME, OPEN_MARGIN
from app.sim.motion_clock import DT

# Shared with the cup's pick (app.sim.primitives).
APPROACH_HEIGHT = 0.12  # above move_from, where the straight descent starts
DROP_TOL = 0.02  # metres the held part may slip before it counts as dropped
RELEASE_TIME = 0.25  # s the arm waits after releasing, for the part to fall clear
OPEN_TIME = 0.35  # s the fingers get to open before the approach
ALIGNED_COS = math.cos(math.radians(5.0))  # the jaws' line within 5 degrees of the grasp's


def jaw_orientation(closing: np.ndarray) -> tuple[float, ...]:
    """The tool pointing down with its y axis (the fingers' line) along `closing` (world)."""
    turn = math.atan2(closing[1], closing[0]) + math.pi / 2
    return p.multiplyTransforms((0, 0, 0), p.getQuaternionFromEuler((0.0, 0.0, turn)),
                                (0, 0, 0), DOWN)[1]


class JawMoves(CartesianMoves):
    """The pick with the jaws (a Motion whose gripper is a JawGripper)."""

    def jaw_pick_and_place(self, action: Action) -> None:
        """Open, approach above move_from, descend to the grasp height, close, lift, carry to
        move_to, open there, go home."""
        jaws, grasp = self.cup, action.grasp
        if getattr(jaws, "kind", None) != "parallel_jaw" or grasp is None:
            raise MotionFailed("a parallel_jaw pick needs the jaws and a grasp",
                               reason="unsupported")
        x, y, z = action.move_from
        above = self.template.to_world((x, y, z + APPROACH_HEIGHT))
        tips = self.template.to_world((x, y, grasp.z))
        line = self.template.base_pose.rotation() @ np.array(
            [math.cos(grasp.yaw), math.sin(grasp.yaw), 0.0])
        place = self.template.to_world(action.move_to)
        try:
            q_above = self._aligned_ik(above, line)
            self._ik(tips, seed=q_above)  # fail before moving if the grasp is out of reach
            q_place = self.release_config(place)
            self._open(min(jaws.jaw.stroke, grasp.width + OPEN_MARGIN))
            self.move_joint(q_above, "approach")
            self.cartesian(tips, "descend")
            held = self._close()
            self.cartesian(above, "lift")
        finally:
            self.tool_orn = DOWN
        self._check_held(held, "the lift")
        self.move_joint(self._release_config_holding(place, q_place), "transit")
        self._check_held(held, "the transit")
        released = jaws.release()
        t0, wall_start = self.time, time.time()
        self.idle(RELEASE_TIME)
        self.add_segment("release", "none", 0.0, 0.0, 1, [self.arm.q()], t0, wall_start)
        if jaws.gripping([held]) is not None:  # turned in the jaws on the way, wider now
            raise MotionFailed("the part stayed wedged between the open jaws over the deposit "
                               "(it turned in them on the way)", reason="stuck")
        self.move_joint(self.arm.home, "retreat", released)

    def _aligned_ik(self, target: np.ndarray, line: np.ndarray) -> np.ndarray:
        """IK for the tool down with the fingers along `line` (or its reverse: the jaws are
        symmetric); unreachable when no solution keeps them on the line."""
        for sign in (1.0, -1.0):
            self.tool_orn = jaw_orientation(sign * line)
            try:
                q = self._ik(target)
            except MotionFailed:
                continue
            if self._aligned_line(q, line) is not None:
                return q
        raise MotionFailed(f"the jaws cannot reach {np.round(target, 3).tolist()} (world) "
                           "with their fingers along the grasp's line", reason="unreachable")

    def _aligned_line(self, q: np.ndarray, line: np.ndarray) -> np.ndarray | None:
        """The fingers' line (world) at q when it lies along `line`, else None."""
        with self.arm.probing():
            self.arm.set(q)
            _, rot = self.arm.link_pose()
        fingers = rot[:, 1]
        return fingers if abs(float(fingers @ line)) >= ALIGNED_COS else None

    def _open(self, width: float) -> None:
        """Open the fingers to `width` before the approach (physics runs meanwhile)."""
        jaws = self.cup
        jaws.command(width, jaws.jaw.grip_force)
        t0, wall_start = self.time, time.time()
        self.idle(OPEN_TIME)
        self.add_segment("open", "none", 0.0, 0.0, 1, [self.arm.q()], t0, wall_start)

    def _close(self) -> int:
        """Close the fingers under their force limit until they stop; the part squeezed
        between them, or MotionFailed(grip_failed) when they closed on nothing."""
        jaws = self.cup
        t0, wall_start = self.time, time.time()
        jaws.command(0.0, jaws.jaw.grip_force)
        q = self.arm.q()
        for k in range(round(CLOSE_TIME / DT)):
            self.tick(q)
            if k * DT > 0.1 and not jaws.moving():
                break
        self.add_segment("close", "none", 0.0, 0.0, 1, [q], t0, wall_start)
        held = jaws.gripping(list(self.scene.parts.values()))
        if held is None:
            raise MotionFailed(f"the jaws closed on nothing (gap {jaws.width() * 100:.1f} cm)",
                               reason="grip_failed")
        jaws.attach(held)
        self.checker.on_attach()
        return held

    def _check_held(self, held: int, where: str) -> None:
        """MotionFailed(dropped) when the part is no longer between the fingers."""
        jaws = self.cup
        if jaws.slip() > DROP_TOL or jaws.gripping([held]) is None:
            raise MotionFailed(f"the part slipped out of the jaws in {where} (it moved "
                               f"{min(jaws.slip(), 9.99) * 100:.1f} cm on them)",
                               reason="dropped")
