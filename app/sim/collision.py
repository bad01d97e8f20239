"""State validity for planning: the arm, its cup and the carried part keep clear of the scene
and of themselves; a rejected state can say which two things came too close."""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import pybullet as p

from app.sim.arm import Arm
from app.sim.gripper import VacuumCup
from app.sim.link_pairs import SELF_CLEARANCE, SelfPair, link_pairs, pair_near

CLEARANCE = 0.01  # metres between the robot (with cup and part) and anything else


@dataclass(frozen=True)
class Contact:
    """Two things closer than allowed in one configuration, by name."""

    first: str
    second: str
    distance_m: float  # negative: overlapping

    def __str__(self) -> str:
        gap = (f"{-self.distance_m * 100:.1f} cm into" if self.distance_m < 0
               else f"{self.distance_m * 100:.1f} cm from")
        return f"{self.first} is {gap} {self.second}"


def link_names(arm: Arm) -> dict[int, str]:
    """Every link of the arm by index (-1: the base link), as the URDF names them."""
    names = {-1: p.getBodyInfo(arm.body, physicsClientId=arm.cid)[0].decode()}
    for j in range(arm.num_links):
        names[j] = p.getJointInfo(arm.body, j, physicsClientId=arm.cid)[12].decode()
    return names




def self_collision_pairs(arm: Arm) -> tuple[list[SelfPair], list[tuple[int, int]]]:
    """The link pairs to keep apart, and the ones left out because they touch at home.

    Every pair of links that `link_pairs` gives. Pairs already touching at home (two fingers
    of a hand) would make every state invalid; they are returned separately so validation can
    show them. Kept per URDF file, held joints, home and allowed contacts: every cell of a job
    (the rehearsal's too) asks the same."""
    t = arm.template
    path = t.urdf_path()
    stat = os.stat(path)
    key = json.dumps([path, stat.st_mtime_ns, stat.st_size, sorted(t.fixed_joints.items()),
                      [round(float(v), 6) for v in arm.home], t.allowed_contacts])
    if key not in _PAIRS:
        if len(_PAIRS) > 64:
            _PAIRS.clear()
        _PAIRS[key] = _self_collision_pairs(arm)
    keep, touching = _PAIRS[key]
    return list(keep), list(touching)


_PAIRS: dict[str, tuple[list[SelfPair], list[tuple[int, int]]]] = {}


def _self_collision_pairs(arm: Arm) -> tuple[list[SelfPair], list[tuple[int, int]]]:
    cid, body = arm.cid, arm.body
    keep, touching = [], []
    with arm.probing():
        arm.set(arm.home)
        for a, b, least in link_pairs(body, cid, arm.template.allowed_contacts):
            if pair_near(body, cid, a, b, least):
                touching.append((a, b))
            else:
                keep.append((a, b, least))
    return keep, touching



class CollisionChecker:
    """Answers 'is configuration q collision free?' against the table and a list of obstacles."""

    def __init__(self, arm: Arm, cup: VacuumCup, table: int, clearance: float = CLEARANCE):
        self.arm, self.cup, self.cid, self.table = arm, cup, arm.cid, table
        self.clearance = clearance
        self.obstacles: list[int] = []  # everything but the table that the robot must avoid
        # What to call a body in a message ("part 'lid'"); the cell fills it in.
        self.labels: dict[int, str] = {table: "the table"}
        if cup.body is not None:  # the jaws have no body of their own: fingers are links
            self.labels[cup.body] = "the vacuum cup"
        self.links = link_names(arm)
        self._held_ignore: set[int] = set()
        with arm.probing():
            arm.set(arm.home)
            # The links standing on the table at home are the base: their contact is no collision.
            # Public: the penetration monitor skips them too.
            self.table_ok = {pt[3] for pt in p.getClosestPoints(
                arm.body, table, clearance, physicsClientId=self.cid)}
        self.self_pairs, self.touching_at_home = self_collision_pairs(arm)
        self._self_links = sorted({k for a, b, _ in self.self_pairs for k in (a, b)})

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

    def _label(self, body: int, link: int = -1) -> str:
        """A body (or one of the arm's links) as a message names it."""
        if body == self.arm.body:
            return f"link {self.links.get(link, link)!r}"
        if body == self.cup.held:
            return f"the held {self.labels.get(body, 'part')}"
        return self.labels.get(body, f"body {body}")

    def contact_of(self, points: list) -> Contact:
        """The deepest of pybullet's closest points as a named contact."""
        pt = min(points, key=lambda c: c[8])
        return Contact(self._label(pt[1], pt[3]), self._label(pt[2], pt[4]), float(pt[8]))

    def _pose(self, q: np.ndarray) -> None:
        """Put arm, cup and held part where configuration q has them."""
        cid, arm, cup, held = self.cid, self.arm, self.cup, self.cup.held
        arm.set(q)
        cup.follow()
        if held is not None:
            s = p.getLinkState(arm.body, arm.tool_link, computeForwardKinematics=True,
                               physicsClientId=cid)
            pos, quat = cup.held_pose_at(s[4], s[5])
            p.resetBasePositionAndOrientation(held, pos, quat, physicsClientId=cid)

    def _self_contact(self) -> Contact | None:
        """The first pair of the arm's own links that came too close.

        Only pairs whose bounding boxes come within the clearance are queried exactly: a box
        costs a fraction of a closest-point query, and most pairs are far apart."""
        body, cid, d = self.arm.body, self.cid, SELF_CLEARANCE
        boxes = {k: p.getAABB(body, k, physicsClientId=cid) for k in self._self_links}
        for a, b, least in self.self_pairs:
            (alo, ahi), (blo, bhi) = boxes[a], boxes[b]
            if (alo[0] > bhi[0] + d or blo[0] > ahi[0] + d or alo[1] > bhi[1] + d
                    or blo[1] > ahi[1] + d or alo[2] > bhi[2] + d or blo[2] > ahi[2] + d):
                continue
            hits = [pt for pt in p.getClosestPoints(body, body, d, linkIndexA=a, linkIndexB=b,
                                                    physicsClientId=cid) if pt[8] < least]
            if hits:
                return self.contact_of(hits)
        return None

    def first_contact(self, q: np.ndarray) -> Contact | None:
        """The first thing q brings too close (robot, cup and held part against the table, the
        obstacles and the arm itself), or None when q is clear."""
        arm, held = self.arm, self.cup.held
        self._pose(q)
        movers = [b for b in (self.cup.body, held) if b is not None]
        hits = [pt for pt in self._near(arm.body, self.table) if pt[3] not in self.table_ok]
        if hits:
            return self.contact_of(hits)
        for body in movers:
            if hits := self._near(body, self.table):
                return self.contact_of(hits)
        for ob in self.obstacles:
            for body in [arm.body, *movers]:
                if hits := self._near(body, ob):
                    return self.contact_of(hits)
        if contact := self._self_contact():
            return contact
        if held is not None:
            hits = [pt for pt in self._near(held, arm.body) if pt[4] not in self._held_ignore]
            if hits:
                return self.contact_of(hits)
        return None

    def valid(self, q: np.ndarray) -> bool:
        """Whether q keeps robot, cup and held part clear of the scene and of themselves."""
        return self.first_contact(q) is None

    def clear_at(self, q: np.ndarray) -> bool:
        """`valid` asked from outside a check: the arm and held part put back afterwards."""
        with self.checking():
            return self.first_contact(q) is None
