"""State validity for planning: the arm, its cup and the carried part keep clear of the scene."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pybullet as p

from app.sim.arm import Arm
from app.sim.gripper import VacuumCup

CLEARANCE = 0.01  # metres between the robot (with cup and part) and anything else


class CollisionChecker:
    """Answers 'is configuration q collision free?' against the table and a list of obstacles."""

    def __init__(self, arm: Arm, cup: VacuumCup, table: int, clearance: float = CLEARANCE):
        self.arm, self.cup, self.cid, self.table = arm, cup, arm.cid, table
        self.clearance = clearance
        self.obstacles: list[int] = []  # everything but the table that the robot must avoid
        self._held_ignore: set[int] = set()
        with arm.probing():
            arm.set(arm.home)
            # The links standing on the table at home are the base: their contact is no collision.
            # Public: the penetration monitor skips them too.
            self.table_ok = {pt[3] for pt in p.getClosestPoints(
                arm.body, table, clearance, physicsClientId=self.cid)}
            # Distal links (wrist, hand) against proximal ones (base, shoulder): the pairs an RRT
            # can bring together. Pairs already close at home are neighbours, never checked.
            j = arm.joints
            proximal = {-1, *j[:2]}
            distal = set(range(j[min(4, len(j) - 1)], arm.num_links))
            solid = {k for k in range(-1, arm.num_links)
                     if p.getCollisionShapeData(arm.body, k, physicsClientId=self.cid)}
            self._self_pairs = [
                (a, b) for a in sorted(distal & solid) for b in sorted(proximal & solid)
                if not p.getClosestPoints(arm.body, arm.body, clearance, linkIndexA=a,
                                          linkIndexB=b, physicsClientId=self.cid)]

    def on_attach(self) -> None:
        """Robot links the freshly held part already touches (the hand) are not collisions."""
        assert self.cup.held is not None
        self._held_ignore = {pt[4] for pt in p.getClosestPoints(
            self.cup.held, self.arm.body, self.clearance, physicsClientId=self.cid)}

    @contextmanager
    def checking(self) -> Iterator[None]:
        """Validity checks move the arm and the held part; put both back afterwards."""
        held = self.cup.held
        saved = None
        if held is not None:
            saved = (p.getBasePositionAndOrientation(held, physicsClientId=self.cid),
                     p.getBaseVelocity(held, physicsClientId=self.cid))
        with self.arm.probing():
            try:
                yield
            finally:
                if held is not None and saved is not None:
                    (pos, quat), (lin, ang) = saved
                    p.resetBasePositionAndOrientation(held, pos, quat, physicsClientId=self.cid)
                    p.resetBaseVelocity(held, lin, ang, physicsClientId=self.cid)
        self.cup.follow()

    def _near(self, a: int, b: int) -> list:
        return p.getClosestPoints(a, b, self.clearance, physicsClientId=self.cid)

    def _self_collides(self) -> bool:
        """Whether a distal and a proximal link of the arm come within clearance."""
        body, d, cid = self.arm.body, self.clearance, self.cid
        return any(p.getClosestPoints(body, body, d, linkIndexA=a, linkIndexB=b,
                                      physicsClientId=cid) for a, b in self._self_pairs)

    def valid(self, q: np.ndarray) -> bool:
        """Whether q keeps robot, cup and held part clear of the scene and of themselves."""
        cid, arm, cup, held = self.cid, self.arm, self.cup, self.cup.held
        arm.set(q)
        cup.follow()
        if held is not None:
            s = p.getLinkState(arm.body, arm.tool_link, computeForwardKinematics=True,
                               physicsClientId=cid)
            pos, quat = cup.held_pose_at(s[4], s[5])
            p.resetBasePositionAndOrientation(held, pos, quat, physicsClientId=cid)
        movers = [cup.body] + ([held] if held is not None else [])
        if any(pt[3] not in self.table_ok for pt in self._near(arm.body, self.table)):
            return False
        for body in movers:
            if self._near(body, self.table):
                return False
        for ob in self.obstacles:
            if self._near(arm.body, ob) or any(self._near(body, ob) for body in movers):
                return False
        if self._self_collides():
            return False
        if held is not None:
            if any(pt[4] not in self._held_ignore for pt in self._near(held, arm.body)):
                return False
        return True
