"""The parallel-jaw gripper: two finger joints of the arm's URDF closing under force control.

The fingers are motors with a force limit (POSITION_CONTROL towards closed, at most
`grip_force` each), so a part between them is squeezed and held by contact friction alone:
no constraint glues it, and a grip too weak for its weight, a part too wide or a miss shows in
the physics (the part stays behind, slips out on the way, or the fingers close on nothing).
It offers what the motion asks of the cup (`held`, `attach`, `release`, `slip`, ...), with
`rigid` False: nothing may carry its part without stepping physics.

The fingers are links of the arm (the Panda's hand) or of a gripper body of its own
(`parallel_jaw.urdf`), bolted to the tool link by a fixed constraint: stepped, physics carries
it, and a part squeezed between its fingers with it. (Placing the body on the link every tick
instead, with the link's velocity, carried nothing: measured, a 0.5 kg box between the closed
fingers stayed on the table while they rose 20 cm; with the constraint it rose 19.6 cm.)
`follow` puts it back on the link only when it is off (a collision check moved the arm).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as p

from app.errors import BadInput, NotFound
from app.pipeline.grasps import OPEN_SIDE_M
from app.sim.arm import Arm
from app.sim.gripper import HeldPart, VacuumCup, relative
from app.sim.robot import RobotTemplate, library_urdf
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
BOLT_FORCE = 5000.0  # N: a gripper of its own on the tool link holds against any grip or load
COUPLING_FORCE = 500.0  # N: the gear between two fingers keeps them symmetric up to this
OFF_LINK_M = 0.002  # a bolted gripper farther than this from the link was placed, not carried


class JawGripper(HeldPart):
    """Two fingers (the arm's own, or a gripper body of its own); holds one part between
    them by friction."""

    rigid = False  # a held part moves with the fingers only while physics steps
    kind = "parallel_jaw"

    def __init__(self, cid: int, arm: Arm, jaw: ParallelJaw, roots: list[Path] | None = None):
        self.cid, self.arm, self.jaw = cid, arm, jaw
        # The body whose joints are the fingers: the arm's, or a gripper of its own.
        self.body: int | None = None if jaw.urdf is None else load_gripper(cid, arm, jaw,
                                                                            roots or [])
        self.hand = arm.body if self.body is None else self.body
        self.fingers = finger_joints(cid, self.hand, jaw) if self.body is not None else [
            int(f) for f in jaw.fingers]
        info = [p.getJointInfo(self.hand, f, physicsClientId=cid) for f in self.fingers]
        self.closed = [float(i[8]) for i in info]
        self.travel = [float(i[9] - i[8]) for i in info]
        for f in self.fingers:
            p.changeDynamics(self.hand, f, lateralFriction=jaw.pad_friction,
                             contactStiffness=PAD_STIFFNESS, contactDamping=PAD_DAMPING,
                             frictionAnchor=0, physicsClientId=cid)
        self.held: int | None = None
        self._held_rel: tuple[tuple, tuple] | None = None
        self._bolt: int | None = None
        self.mount()
        self._couple()
        self.set_width(jaw.stroke)

    def _couple(self) -> None:
        """Two fingers move as one: a gear between their joints keeps them symmetric, as the
        one drive of a real parallel gripper does. Each finger's motor alone pushes at its
        force limit whatever the other does, so a part squeezed between uncoupled fingers
        drifted with both along the jaws under the arm's accelerations (measured: 1 cm in a
        UR10 transit, the cell then flung off the deposit)."""
        if len(self.fingers) != 2:
            return
        gear = p.createConstraint(self.hand, self.fingers[0], self.hand, self.fingers[1],
                                  p.JOINT_GEAR, (0, 1, 0), (0, 0, 0), (0, 0, 0),
                                  physicsClientId=self.cid)
        p.changeConstraint(gear, gearRatio=-1, erp=0.1, maxForce=COUPLING_FORCE,
                           physicsClientId=self.cid)

    def mount(self) -> None:
        """Bolt a gripper of its own to the tool link, where the link is now."""
        if self.body is not None and self._bolt is None:
            place_on_link(self.cid, self.arm, self.body)
            self._bolt = bolt_to_link(self.cid, self.arm, self.body)

    def unmount(self) -> None:
        """Unbolt a gripper of its own from the tool link (left in a tool stand)."""
        if self._bolt is not None:
            p.removeConstraint(self._bolt, physicsClientId=self.cid)
            self._bolt = None

    def _targets(self, width: float) -> list[float]:
        """Finger joint values for a gap of `width` shared among the fingers."""
        share = max(width, 0.0) / len(self.fingers)
        return [lo + min(share, t) for lo, t in zip(self.closed, self.travel, strict=True)]

    def set_width(self, width: float) -> None:
        """Put the fingers at a gap of `width` at once (building the cell, restoring)."""
        for f, q in zip(self.fingers, self._targets(width), strict=True):
            p.resetJointState(self.hand, f, q, physicsClientId=self.cid)
        self.command(width, self.jaw.grip_force)

    def command(self, width: float, force: float) -> None:
        """Drive the fingers towards a gap of `width`, each pushing with at most `force`."""
        for f, q in zip(self.fingers, self._targets(width), strict=True):
            p.setJointMotorControl2(self.hand, f, p.POSITION_CONTROL, targetPosition=q,
                                    force=force, maxVelocity=self.jaw.speed,
                                    physicsClientId=self.cid)

    def squeeze_at(self, width: float) -> None:
        """The fingers put at `width` (a restored cell's held part between them) and closing
        on it under the grip force."""
        self.set_width(width)
        self.command(0.0, self.jaw.grip_force)

    def finger_q(self) -> list[float]:
        """The finger joints' positions now."""
        return [float(p.getJointState(self.hand, f, physicsClientId=self.cid)[0])
                for f in self.fingers]

    def width(self) -> float:
        """The gap between the fingers now."""
        return sum(p.getJointState(self.hand, f, physicsClientId=self.cid)[0] - lo
                   for f, lo in zip(self.fingers, self.closed, strict=True))

    def moving(self) -> bool:
        """Whether a finger still moves."""
        return any(abs(p.getJointState(self.hand, f, physicsClientId=self.cid)[1])
                   > STILL_FINGER_M_S for f in self.fingers)

    def gripping(self, candidates: list[int]) -> int | None:
        """The candidate both fingers touch (a part squeezed between them), if any."""
        for body in candidates:
            if all(p.getContactPoints(self.hand, body, linkIndexA=f,
                                      physicsClientId=self.cid) for f in self.fingers):
                return body
        return None

    # --- what the motion asks of a gripper ---------------------------------------------

    def follow(self) -> None:
        """Put a bolted gripper of its own back on the tool link when it is off it (the arm
        was placed, not stepped there); the arm's own fingers need nothing."""
        if self._bolt is not None and off_link(self.cid, self.arm, self.body) > OFF_LINK_M:
            place_on_link(self.cid, self.arm, self.body)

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


def load_gripper(cid: int, arm: Arm, jaw: ParallelJaw, roots: list[Path]) -> int:
    """A gripper URDF of the robot library as a body of its own; it never collides with the
    arm it is bolted to."""
    path = library_urdf(jaw.urdf or "", roots)
    if path is None:
        raise NotFound(f"gripper URDF {jaw.urdf!r} not found in the robot library")
    body = p.loadURDF(str(path), flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
    unbolt(cid, arm, body, collide=False)
    return body  # JawGripper.mount puts it on the link and bolts it there


def finger_joints(cid: int, body: int, jaw: ParallelJaw) -> list[int]:
    """The gripper's finger joints as indices, each named in its URDF (or given as one)."""
    names = {p.getJointInfo(body, j, physicsClientId=cid)[1].decode(): j
             for j in range(p.getNumJoints(body, physicsClientId=cid))}
    found = [f if isinstance(f, int) else names.get(f) for f in jaw.fingers]
    if any(f is None or not 0 <= f < len(names) for f in found):
        raise BadInput(f"parallel_jaw.fingers {jaw.fingers} are not all joints of "
                       f"{jaw.urdf}: it has {sorted(names)}")
    for f in found:
        if p.getJointInfo(body, f, physicsClientId=cid)[2] != p.JOINT_PRISMATIC:
            raise BadInput(f"finger joint {f} of {jaw.urdf} is not a prismatic joint")
    return [int(f) for f in found if f is not None]


def unbolt(cid: int, arm: Arm, body: int, collide: bool) -> None:
    """Let the tool `body` collide with the arm's links or not (bolted on: not)."""
    for link in range(-1, arm.num_links):
        for own in range(-1, p.getNumJoints(body, physicsClientId=cid)):
            p.setCollisionFilterPair(body, arm.body, own, link, int(collide),
                                     physicsClientId=cid)


def _on_link(cid: int, arm: Arm, body: int) -> tuple[tuple, tuple, tuple]:
    """Where a tool body's base belongs on the tool link (pybullet places a base by its
    inertial frame, not its URDF frame: the two are composed), and the link's state."""
    s = p.getLinkState(arm.body, arm.tool_link, computeLinkVelocity=1,
                       computeForwardKinematics=True, physicsClientId=cid)
    inertial = p.getDynamicsInfo(body, -1, physicsClientId=cid)[3:5]
    pos, quat = p.multiplyTransforms(s[4], s[5], *inertial)
    return pos, quat, s


def off_link(cid: int, arm: Arm, body: int) -> float:
    """How far (m) a tool body's base is from where it belongs on the tool link."""
    pos, _, _ = _on_link(cid, arm, body)
    now, _ = p.getBasePositionAndOrientation(body, physicsClientId=cid)
    return float(np.linalg.norm(np.subtract(now, pos)))


def place_on_link(cid: int, arm: Arm, body: int) -> None:
    """Put a tool body on the tool link, moving as the link does."""
    pos, quat, s = _on_link(cid, arm, body)
    spin = np.asarray(s[7])
    # The link's velocity is its centre of mass's; the base's centre is elsewhere on the link.
    speed = np.asarray(s[6]) + np.cross(spin, np.subtract(pos, s[0]))
    p.resetBasePositionAndOrientation(body, pos, quat, physicsClientId=cid)
    p.resetBaseVelocity(body, speed.tolist(), spin.tolist(), physicsClientId=cid)


def bolt_to_link(cid: int, arm: Arm, body: int) -> int:
    """A stiff fixed constraint holding a tool body where it is on the tool link (constraint
    frames are relative to the link's centre of mass, not its URDF frame)."""
    s = p.getLinkState(arm.body, arm.tool_link, computeForwardKinematics=True,
                       physicsClientId=cid)
    pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=cid)
    com_p, com_q = relative(np.asarray(s[0]), s[1], np.asarray(pos), quat)
    bolt = p.createConstraint(arm.body, arm.tool_link, body, -1, p.JOINT_FIXED, (0, 0, 0),
                              parentFramePosition=com_p, childFramePosition=(0, 0, 0),
                              parentFrameOrientation=com_q, childFrameOrientation=(0, 0, 0, 1),
                              physicsClientId=cid)
    p.changeConstraint(bolt, maxForce=BOLT_FORCE, physicsClientId=cid)
    return bolt


Gripper = VacuumCup | JawGripper


def make_gripper(cid: int, arm: Arm, template: RobotTemplate) -> Gripper:
    """The tool the template says the robot wears (the cup when it says none; the cup too on
    a tool changer, whose jaws app.sim.tool_changer adds), on the arm."""
    tools = template.tools
    if tools is not None and tools.parallel_jaw is not None and tools.changer is None:
        return JawGripper(cid, arm, tools.parallel_jaw, template.library_roots())
    return make_cup(cid, arm, template)


def make_cup(cid: int, arm: Arm, template: RobotTemplate) -> VacuumCup:
    """The template's vacuum cup, bolted to the hand."""
    suction = template.tools.suction if template.tools is not None else None
    cup = VacuumCup(cid, arm) if suction is None else VacuumCup(cid, arm, suction.radius,
                                                                 suction.force)
    unbolt(cid, arm, cup.body, collide=False)
    return cup
