"""The robot's own link pairs that must keep apart: which pairs count (not jointed
together) and how near each may come; shared by the collision checker and the limbs tucked
out of the way (app.sim.idle_limbs)."""

from __future__ import annotations

from collections.abc import Collection

import numpy as np
import pybullet as p

from app.sim.urdf_model import sampling_ranges

# Metres between two links of the arm. Smaller than the checker's CLEARANCE: links two apart pass
# within a centimetre of each other in ordinary poses.
SELF_CLEARANCE = 0.003
# Links two apart (one link between them, e.g. the iiwa's links 5 and 7) may overlap this
# much: their meshes approximate the housing around the joint between them and overlap by
# millimetres when that joint bends far (0.34 cm at the iiwa's release over the deposit);
# when the arm really folds onto itself they overlap by far more.
NEIGHBOUR_OVERLAP = 0.01

SelfPair = tuple[int, int, float]  # link a, link b, the least distance allowed between them


def link_pairs(body: int, cid: int,
               allowed: Collection[tuple[str, str]] = ()) -> list[SelfPair]:
    """Every pair of links with collision shapes that are not adjacent, with the least
    distance allowed between them: links joined by fixed joints count as one rigid piece, and
    a piece is adjacent to its parent piece; two pieces one piece apart may just overlap, and
    overlap as deep as their meshes nest at the median posture of the joints between them.
    Pairs the template allows to touch (`allowed`, link names, from the package's SRDF) are
    left out."""
    count = p.getNumJoints(body, physicsClientId=cid)
    names = {-1: p.getBodyInfo(body, physicsClientId=cid)[0].decode()}
    names.update({j: p.getJointInfo(body, j, physicsClientId=cid)[12].decode()
                  for j in range(count)})
    skip = {frozenset(pair) for pair in allowed}
    parent = {j: p.getJointInfo(body, j, physicsClientId=cid)[16] for j in range(count)}
    fixed = {j for j in range(count)
             if p.getJointInfo(body, j, physicsClientId=cid)[2] == p.JOINT_FIXED}

    def piece(link: int) -> int:
        while link in fixed:
            link = parent[link]
        return link

    def up(link: int) -> int | None:  # the piece a piece hangs from (None above the base)
        return piece(parent[link]) if link >= 0 else None

    solid = [k for k in range(-1, count)
             if p.getCollisionShapeData(body, k, physicsClientId=cid)]
    out = []
    for i, a in enumerate(solid):
        for b in solid[i + 1:]:
            pa, pb = piece(a), piece(b)
            if pa == pb or up(pa) == pb or up(pb) == pa or \
                    frozenset((names[a], names[b])) in skip:
                continue
            ua, ub = up(pa), up(pb)  # one piece between them, or a common parent
            between = [pa, pb] if ua == ub else [ua, pa] if ua is not None and up(ua) == pb \
                else [ub, pb] if ub is not None and up(ub) == pa else None
            if between is None:
                out.append((a, b, SELF_CLEARANCE))
            else:
                out.append((a, b, -NEIGHBOUR_OVERLAP - _nested(body, cid, a, b, between)))
    return out


NESTED_SAMPLES = 16  # postures of the two joints between two links one piece apart
NESTED_SEED = 0


def _nested(body: int, cid: int, a: int, b: int, joints: list[int]) -> float:
    """How deep two links one piece apart overlap at the median posture of the two joints
    between them, others held (0 when they mostly keep apart): some URDFs nest one housing in
    the next (the PR2's shoulder), and that overlap is the mesh's, not a collision."""
    joints = [j for j in joints if j >= 0]
    if not joints:
        return 0.0
    saved = [p.getJointState(body, j, physicsClientId=cid)[0] for j in joints]
    limits = [p.getJointInfo(body, j, physicsClientId=cid)[8:10] for j in joints]
    lows, highs = sampling_ranges(limits)
    depths = []
    for q in np.random.default_rng(NESTED_SEED).uniform(lows, highs, (NESTED_SAMPLES,
                                                                      len(joints))):
        for j, v in zip(joints, q, strict=True):
            p.resetJointState(body, j, float(v), physicsClientId=cid)
        gap = pair_gap(body, cid, a, b, 0.0)
        depths.append(0.0 if gap is None else max(0.0, -gap))
    for j, v in zip(joints, saved, strict=True):
        p.resetJointState(body, j, v, physicsClientId=cid)
    return float(np.median(depths))


def pair_near(body: int, cid: int, a: int, b: int, least: float) -> bool:
    """Whether links a and b of the body are closer than `least` (negative: overlapping)."""
    gap = pair_gap(body, cid, a, b, max(SELF_CLEARANCE, least))
    return gap is not None and gap < least


def pair_gap(body: int, cid: int, a: int, b: int, within: float) -> float | None:
    """The least distance between links a and b of the body (negative: overlapping), or None
    when they are farther apart than `within`."""
    points = p.getClosestPoints(body, body, within, linkIndexA=a, linkIndexB=b,
                                physicsClientId=cid)
    return min(pt[8] for pt in points) if points else None
