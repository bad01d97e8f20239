"""The vacuum gripper: a cup on the tool link that grips a part only while touching it."""

from __future__ import annotations

import numpy as np
import pybullet as p

from app.sim.arm import Arm
from app.sim.robot_tools import CUP_RADIUS, SUCTION_FORCE
from app.sim.world import wake

__all__ = ["CUP_RADIUS", "SUCTION_FORCE", "VacuumCup", "relative"]

CONTACT_DIST = 0.003  # suction seals only if the cup is this close to the part
CUP_RGB = (0.2, 0.2, 0.22, 1.0)


def relative(pa: np.ndarray, qa: tuple, pb: np.ndarray, qb: tuple) -> tuple[tuple, tuple]:
    """Pose of frame b expressed in frame a."""
    inv_p, inv_q = p.invertTransform(tuple(pa), qa)
    return p.multiplyTransforms(inv_p, inv_q, tuple(pb), qb)


class HeldPart:
    """What every tool shares about the part it holds: where the part should be for a pose of
    the tool link, and how far it has slipped from there. A tool sets `held` (the body) and
    `_held_rel` (its pose in the tool link's frame) when it takes a part."""

    cid: int
    arm: Arm
    held: int | None
    _held_rel: tuple | None

    def held_pose_at(self, link_pos: tuple, link_quat: tuple) -> tuple[tuple, tuple]:
        """Where the held part would be for a given tool link pose (for collision checks)."""
        assert self._held_rel is not None, "nothing held"
        return p.multiplyTransforms(link_pos, link_quat, *self._held_rel)

    def slip(self) -> float:
        """How far (m) the held part is from where the tool took it, on the tool link."""
        if self.held is None:
            return float("inf")
        s = p.getLinkState(self.arm.body, self.arm.tool_link, computeForwardKinematics=True,
                           physicsClientId=self.cid)
        want, _ = self.held_pose_at(s[4], s[5])
        pos, _ = p.getBasePositionAndOrientation(self.held, physicsClientId=self.cid)
        return float(np.linalg.norm(np.subtract(pos, want)))


class VacuumCup(HeldPart):
    """A cylinder from the tool link to the tool point, moved with the arm; holds one part."""

    rigid = True  # the seal holds the part: a move without dynamics may carry it
    kind = "suction"

    def __init__(self, cid: int, arm: Arm, radius: float = CUP_RADIUS,
                 force: float = SUCTION_FORCE):
        self.cid = cid
        self.arm = arm
        self.force = force
        length = arm.tool_offset
        col = p.createCollisionShape(p.GEOM_CYLINDER, radius=radius, height=length,
                                     physicsClientId=cid)
        vis = p.createVisualShape(p.GEOM_CYLINDER, radius=radius, length=length,
                                  rgbaColor=CUP_RGB, physicsClientId=cid)
        # Static (mass 0) and placed every tick: it pushes parts but is never pushed itself.
        self.body = p.createMultiBody(0.0, col, vis, physicsClientId=cid)
        self.held: int | None = None
        self._constraint: int | None = None
        self._held_rel: tuple[tuple, tuple] | None = None
        self.follow()

    def follow(self) -> None:
        """Place the cup on the tool link: its axis along the tool z, its tip at the tool point."""
        s = p.getLinkState(self.arm.body, self.arm.tool_link, computeForwardKinematics=True,
                           physicsClientId=self.cid)
        pos, quat = p.multiplyTransforms(s[4], s[5], (0, 0, self.arm.tool_offset / 2), (0, 0, 0, 1))
        p.resetBasePositionAndOrientation(self.body, pos, quat, physicsClientId=self.cid)

    def touching(self, candidates: list[int]) -> int | None:
        """The candidate body closest to the cup within CONTACT_DIST, if any."""
        best, best_d = None, CONTACT_DIST
        for body in candidates:
            pts = p.getClosestPoints(self.body, body, CONTACT_DIST, physicsClientId=self.cid)
            for pt in pts:
                if pt[8] <= best_d:
                    best, best_d = body, pt[8]
        return best

    def attach(self, body: int) -> None:
        """Seal on the body: a fixed constraint keeping its pose relative to the tool link."""
        wake(self.cid, [body])  # a sleeping part would stay put under the constraint
        s = p.getLinkState(self.arm.body, self.arm.tool_link, computeForwardKinematics=True,
                           physicsClientId=self.cid)
        pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=self.cid)
        rel_p, rel_q = relative(np.asarray(s[4]), s[5], np.asarray(pos), quat)
        # Constraint frames are relative to the link's centre of mass, not its URDF frame; the
        # two differ on most URDFs (the iiwa's flange, for one).
        com_p, com_q = relative(np.asarray(s[0]), s[1], np.asarray(pos), quat)
        self._constraint = p.createConstraint(
            self.arm.body, self.arm.tool_link, body, -1, p.JOINT_FIXED, (0, 0, 0),
            parentFramePosition=com_p, childFramePosition=(0, 0, 0),
            parentFrameOrientation=com_q, childFrameOrientation=(0, 0, 0, 1),
            physicsClientId=self.cid)
        p.changeConstraint(self._constraint, maxForce=self.force, physicsClientId=self.cid)
        # The held part touches the cup by construction; that contact would fight the constraint.
        p.setCollisionFilterPair(self.body, body, -1, -1, 0, physicsClientId=self.cid)
        self.held, self._held_rel = body, (rel_p, rel_q)

    def release(self) -> int | None:
        """Stop the suction; returns the part that was held."""
        body = self.held
        if self._constraint is not None:
            p.removeConstraint(self._constraint, physicsClientId=self.cid)
        if body is not None:
            p.setCollisionFilterPair(self.body, body, -1, -1, 1, physicsClientId=self.cid)
        self.held, self._constraint, self._held_rel = None, None, None
        return body

    def carry(self) -> None:
        """Put the held part where the seal keeps it on the tool link, at rest: a move without
        dynamics (app.sim.motion_clock) carries it so instead of through the constraint."""
        if self.held is None:
            return
        s = p.getLinkState(self.arm.body, self.arm.tool_link, computeForwardKinematics=True,
                           physicsClientId=self.cid)
        pos, quat = self.held_pose_at(s[4], s[5])
        p.resetBasePositionAndOrientation(self.held, pos, quat, physicsClientId=self.cid)
        p.resetBaseVelocity(self.held, (0, 0, 0), (0, 0, 0), physicsClientId=self.cid)
