"""The parallel-jaw gripper: two finger joints of the arm's URDF closing under force control.

The fingers are motors with a force limit (POSITION_CONTROL towards closed, at most
`grip_force` each), so a part between them is squeezed and held by contact friction alone:
no constraint glues it, and a grip too weak for its weight, a part too wide or a miss shows in
the physics (the part stays behind, slips out on the way, or the fingers close on nothing).
It offers what the motion asks of the cup (`held`, `attach`, `release`, `slip`, ...), with
`rigid` False: nothing may carry its part without stepping physics.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from app.pipeline.grasps import OPEN_SIDE_M
from app.sim.arm import Arm
from app.sim.gripper import HeldPart, VacuumCup, relative
from app.sim.robot import RobotTemplate
from app.sim.robot_tools import ParallelJaw
from app.sim.world import wake

CLOSE_TIME = 0.6  # s the fingers get to close on a part
# The jaws open this much wider than the grasp's width, both sides together (the margin the
# grasp scoring gave the fingers, app/pipeline/grasps.py).
OPEN_MARGIN = 2 * OPEN_SIDE_M
STILL_FINGER_M_S = 2e-3  # a finger slower than this has stopped (on the part or closed)
# The pads' contact (20 N presses them 0.2 mm in), without the URDF's friction anchors. With
# the Panda URDF's own (anchors, stiffness 3e4, damping 1e3) a released battery sometimes hung
# on the open fingers: of the dry run's 8 corners and 18 battery picks at the paper grid's
# placements, 23 of 26 were deposited; anchors off, 25; anchors off and these, 26 (anchors on
# and these: 22).
PAD_STIFFNESS = 1e5  # N/m
PAD_DAMPING = 1e3  # N s/m


class JawGripper(HeldPart):
    """The fingers of the arm's hand; holds one part between them by friction."""

    rigid = False  # a held part moves with the fingers only while physics steps
    body = None  # no body of its own: the fingers are links of the arm

    def __init__(self, cid: int, arm: Arm, jaw: ParallelJaw):
        self.cid, self.arm, self.jaw = cid, arm, jaw
        self.fingers = [int(f) for f in jaw.fingers]
        info = [p.getJointInfo(arm.body, f, physicsClientId=cid) for f in self.fingers]
        self.closed = [float(i[8]) for i in info]
        self.travel = [float(i[9] - i[8]) for i in info]
        for f in self.fingers:
            p.changeDynamics(arm.body, f, lateralFriction=jaw.pad_friction,
                             contactStiffness=PAD_STIFFNESS, contactDamping=PAD_DAMPING,
                             frictionAnchor=0, physicsClientId=cid)
        self.held: int | None = None
        self._held_rel: tuple[tuple, tuple] | None = None
        self.set_width(jaw.stroke)

    def _targets(self, width: float) -> list[float]:
        """Finger joint values for a gap of `width` shared among the fingers."""
        share = max(width, 0.0) / len(self.fingers)
        return [lo + min(share, t) for lo, t in zip(self.closed, self.travel, strict=True)]

    def set_width(self, width: float) -> None:
        """Put the fingers at a gap of `width` at once (building the cell, restoring)."""
        for f, q in zip(self.fingers, self._targets(width), strict=True):
            p.resetJointState(self.arm.body, f, q, physicsClientId=self.cid)
        self.command(width, self.jaw.grip_force)

    def command(self, width: float, force: float) -> None:
        """Drive the fingers towards a gap of `width`, each pushing with at most `force`."""
        for f, q in zip(self.fingers, self._targets(width), strict=True):
            p.setJointMotorControl2(self.arm.body, f, p.POSITION_CONTROL, targetPosition=q,
                                    force=force, maxVelocity=self.jaw.speed,
                                    physicsClientId=self.cid)

    def squeeze_at(self, width: float) -> None:
        """The fingers put at `width` (a restored cell's held part between them) and closing
        on it under the grip force."""
        self.set_width(width)
        self.command(0.0, self.jaw.grip_force)

    def finger_q(self) -> list[float]:
        """The finger joints' positions now."""
        return [float(p.getJointState(self.arm.body, f, physicsClientId=self.cid)[0])
                for f in self.fingers]

    def width(self) -> float:
        """The gap between the fingers now."""
        return sum(p.getJointState(self.arm.body, f, physicsClientId=self.cid)[0] - lo
                   for f, lo in zip(self.fingers, self.closed, strict=True))

    def moving(self) -> bool:
        """Whether a finger still moves."""
        return any(abs(p.getJointState(self.arm.body, f, physicsClientId=self.cid)[1])
                   > STILL_FINGER_M_S for f in self.fingers)

    def gripping(self, candidates: list[int]) -> int | None:
        """The candidate both fingers touch (a part squeezed between them), if any."""
        for body in candidates:
            if all(p.getContactPoints(self.arm.body, body, linkIndexA=f,
                                      physicsClientId=self.cid) for f in self.fingers):
                return body
        return None

    # --- what the motion asks of a gripper ---------------------------------------------

    def follow(self) -> None:
        """Nothing to place: the fingers are links of the arm."""

    def touching(self, candidates: list[int]) -> int | None:
        """The part between the fingers (a straight move stopping on contact asks this)."""
        return self.gripping(candidates)

    def attach(self, body: int) -> None:
        """Take `body` as held where it is now relative to the tool link: no constraint; the
        relative pose is what slip and the planner's checks of the held part measure from."""
        wake(self.cid, [body])
        s = p.getLinkState(self.arm.body, self.arm.tool_link, computeForwardKinematics=True,
                           physicsClientId=self.cid)
        pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=self.cid)
        self.held, self._held_rel = body, relative(np.asarray(s[4]), s[5], np.asarray(pos),
                                                   quat)

    def release(self) -> int | None:
        """Open the fingers as wide as they go; the part that was held."""
        body, self.held, self._held_rel = self.held, None, None
        self.command(self.jaw.stroke, self.jaw.grip_force)
        return body

    def carry(self) -> None:
        """Nothing: a part held by friction is never carried without physics."""


Gripper = VacuumCup | JawGripper


def make_gripper(cid: int, arm: Arm, template: RobotTemplate) -> Gripper:
    """The tool the template says the robot wears (the cup when it says none), on the arm."""
    tools = template.tools
    if tools is not None and tools.parallel_jaw is not None:
        return JawGripper(cid, arm, tools.parallel_jaw)
    suction = tools.suction if tools is not None else None
    cup = VacuumCup(cid, arm) if suction is None else VacuumCup(cid, arm, suction.radius,
                                                                 suction.force)
    for link in range(-1, arm.num_links):  # the cup is bolted to the hand
        p.setCollisionFilterPair(cup.body, arm.body, -1, link, 0, physicsClientId=cid)
    return cup
