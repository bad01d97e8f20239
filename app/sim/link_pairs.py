"""The robot's own link pairs that must keep apart: which pairs count (not jointed
together) and how near each may come; shared by the collision checker and the limbs tucked
out of the way (app.sim.idle_limbs)."""

from __future__ import annotations

import pybullet as p

# Metres between two links of the arm. Smaller than the checker's CLEARANCE: links two apart pass
# within a centimetre of each other in ordinary poses.
SELF_CLEARANCE = 0.003
# Links two apart (one link between them, e.g. the iiwa's links 5 and 7) may overlap this
# much: their meshes approximate the housing around the joint between them and overlap by
# millimetres when that joint bends far (0.34 cm at the iiwa's release over the deposit);
# when the arm really folds onto itself they overlap by far more.
NEIGHBOUR_OVERLAP = 0.01

SelfPair = tuple[int, int, float]  # link a, link b, the least distance allowed between them


def link_pairs(body: int, cid: int) -> list[SelfPair]:
    """Every pair of links with collision shapes that are not adjacent, with the least
    distance allowed between them: links joined by fixed joints count as one rigid piece, and
    a piece is adjacent to its parent piece; two pieces one piece apart may just overlap."""
    count = p.getNumJoints(body, physicsClientId=cid)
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
            if pa == pb or up(pa) == pb or up(pb) == pa:
                continue
            ua, ub = up(pa), up(pb)  # one piece between them, or a common parent
            two_apart = ua == ub or (ua is not None and up(ua) == pb) or \
                (ub is not None and up(ub) == pa)
            out.append((a, b, -NEIGHBOUR_OVERLAP if two_apart else SELF_CLEARANCE))
    return out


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
