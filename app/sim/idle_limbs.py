"""Limbs the job does not use, held out of the way: a dual-arm robot's other arm, left at
its URDF's zero posture, often stretches out over the product (the PR2's left arm reaches
0.8 m forward). A limb is a subtree of movable joints that are neither arm, held (fixed) nor
coupled joints and not below the tool's mount; a limb that reaches farther from the base's
vertical axis than the robot's standing part is tucked: held, like a fixed joint, at the
posture, of a seeded set of random ones and small steps from the best, that keeps clear of the
rest of the robot and above the table top and reaches least far toward the product."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pybullet as p

from app.sim.link_pairs import SelfPair, link_pairs, pair_gap
from app.sim.robot import RobotTemplate
from app.sim.urdf_model import UrdfInfo, sampling_ranges
from app.sim.world import PRODUCT_ORIGIN

TUCK_SAMPLES = 600  # random postures of a limb tried
TUCK_SEED = 0
REFINE_STEPS = 300  # random steps from the best sample, each kept when it lowers the cost
REFINE_STEP = 0.15  # rad (or m): each step's spread per joint
SPREAD_WEIGHT = 0.25  # of the limb's spread about its first joint, added to how far ahead
STANDING_MARGIN = 0.05  # m a limb may reach past the standing part before it is tucked
CLEAR = 0.01  # m a tucked limb keeps above the table top
TUCK_GAP = 0.01  # m a tucked limb keeps from other links beyond what the checker asks


def idle_limbs(info: UrdfInfo, arm: list[int], fixed: dict[int, float],
               coupled: dict, mount: int) -> list[list[int]]:
    """The limbs' movable joints, each limb's root first: the subtrees of movable joints that
    are none of the arm's, the held or coupled ones, nor under the tool's mount link."""
    busy = set(arm) | set(fixed) | set(coupled) | set(info.below(mount)) | {mount}
    idle = {j.index for j in info.joints if j.movable and j.index not in busy}
    limbs: dict[int, list[int]] = {}
    for j in info.joints:  # a child comes after its parent, so a root is met first
        if j.index not in idle:
            continue
        root = _idle_root(info, j.index, idle)
        limbs.setdefault(root, []).append(j.index)
    return list(limbs.values())


def _idle_root(info: UrdfInfo, joint: int, idle: set[int]) -> int:
    """The topmost idle joint on the way from `joint` to the base."""
    root, link = joint, info.joints[joint].parent
    while link >= 0:
        if link in idle:
            root = link
        link = info.joints[link].parent
    return root


def tucked_postures(template: RobotTemplate, urdf_file: str, info: UrdfInfo, arm: list[int],
                    fixed: dict[int, float], coupled: dict, mount: int) -> dict[str, Any]:
    """{"joints": {index: q}, "limbs": [what was done with each limb, in words]} for the
    limbs that stretch past the standing part; empty when none does."""
    limbs = idle_limbs(info, arm, fixed, coupled, mount)
    if not limbs:
        return {"joints": {}, "limbs": []}
    cid = p.connect(p.DIRECT)
    try:
        pose = template.base_pose
        body = p.loadURDF(urdf_file, pose.xyz, p.getQuaternionFromEuler(pose.rpy),
                          useFixedBase=True, physicsClientId=cid)
        for j, q in fixed.items():
            p.resetJointState(body, j, q, physicsClientId=cid)
        world = _Posed(body, cid, np.asarray(pose.xyz, float))
        moved = {k for j in info.joints if j.movable for k in [j.index, *info.below(j.index)]}
        swept = {k for j in arm for k in [j, *info.below(j)]}
        toward = _toward_product(template)
        standing = world.radius([k for k in range(-1, len(info.joints)) if k not in moved])
        joints, words = {}, []
        for limb in limbs:
            links = sorted({k for j in limb for k in [j, *info.below(j)]})
            reach = world.radius(links)
            name = info.joints[limb[0]].name
            if reach <= standing + STANDING_MARGIN:
                continue
            found = _tuck(world, info, limb, links, swept, template.allowed_contacts, toward)
            if found is None:
                words.append(f"the limb from {name!r} reaches {reach:.2f} m from the base's "
                             f"axis, past the standing part's {standing:.2f} m, and no posture "
                             f"of {TUCK_SAMPLES} tried tucks it clear; it stays at zero")
                continue
            joints.update(found[0])
            words.append(f"the limb from {name!r} ({len(limb)} joints) reached {reach:.2f} m "
                         f"from the base's axis at zero, past the standing part's "
                         f"{standing:.2f} m; held tucked, {world.radius(links):.2f} m from the "
                         f"base's axis, {world.ahead(links, toward):.2f} m toward the product")
    finally:
        p.disconnect(physicsClientId=cid)
    return {"joints": joints, "limbs": words}


def _toward_product(template: RobotTemplate) -> np.ndarray:
    """The horizontal unit vector from the base to the product origin (the template's own, or
    the standard cell's; a suggested one lies in the same direction)."""
    origin = template.product_origin if isinstance(template.product_origin, tuple) \
        else PRODUCT_ORIGIN
    d = np.asarray(origin[:2], float) - np.asarray(template.base_pose.xyz[:2], float)
    return d / max(float(np.linalg.norm(d)), 1e-9)


class _Posed:
    """The robot's links in the world: how far they stand out from the base's vertical axis."""

    def __init__(self, body: int, cid: int, base: np.ndarray):
        self.body, self.cid, self.base = body, cid, base

    def boxes(self, links: list[int]) -> list[tuple[np.ndarray, np.ndarray]]:
        """Each link's world bounding box (links without geometry left out)."""
        out = []
        for k in links:
            lo, hi = (np.asarray(v) for v in p.getAABB(self.body, k, physicsClientId=self.cid))
            if np.all(hi - lo > 0.005):  # a frame without geometry has a point-sized box
                out.append((lo, hi))
        return out

    def corners(self, links: list[int]) -> np.ndarray:
        """The eight corners of each link's box, one row each (world)."""
        out = [[x, y, z] for lo, hi in self.boxes(links) for x in (lo[0], hi[0])
               for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        return np.asarray(out, float).reshape(-1, 3)

    def radius(self, links: list[int]) -> float:
        """The farthest corner of the links' boxes from the base's vertical axis."""
        c = self.corners(links)
        return float(np.max(np.hypot(c[:, 0] - self.base[0], c[:, 1] - self.base[1]),
                            initial=0.0))

    def ahead(self, links: list[int], toward: np.ndarray) -> float:
        """How far the links' boxes reach from the base along the horizontal `toward`."""
        c = self.corners(links)
        return float(np.max((c[:, :2] - self.base[:2]) @ toward[:2], initial=-math.inf))

    def spread(self, links: list[int], centre: np.ndarray) -> float:
        """The farthest corner of the links' boxes from `centre` (world)."""
        return float(np.max(np.linalg.norm(self.corners(links) - centre, axis=1),
                            initial=0.0))


def _tuck(world: _Posed, info: UrdfInfo, limb: list[int], links: list[int],
          swept: set[int], allowed: list[tuple[str, str]],
          toward: np.ndarray) -> tuple[dict[int, float], float] | None:
    """The clear posture of the limb that reaches least far toward the product (`toward`, a
    horizontal unit vector from the base), a quarter of how far it spreads from its own first
    joint added (so that it folds up rather than just turns away): (joint -> q, that cost), or
    None. Clear:
    each limb link keeps TUCK_GAP more than the self-collision check asks from the rest of
    the robot, or, where it is nearer at zero (an upper arm beside its torso), comes no nearer
    than there. The links the arm moves (`swept`) are left to the collision checker, which
    keeps the moving arm off the tucked limb; the limb's own links are held rigid together."""
    body, cid = world.body, world.cid
    lower, upper = sampling_ranges([(info.joints[j].lower, info.joints[j].upper)
                                    for j in limb])
    inside = set(links)
    pairs = []
    for a, b, least in link_pairs(body, cid, allowed):
        if len(inside & {a, b}) == 1 and not swept & {a, b}:
            at_zero = pair_gap(body, cid, a, b, least + TUCK_GAP)
            pairs.append((a, b, least + TUCK_GAP if at_zero is None else at_zero - 0.002))
    # Above the table top: each link higher than CLEAR, or no lower than at zero (a shoulder
    # housing that hangs down beside the torso whatever the limb does).
    floor = {k: min(CLEAR, lo[2]) for k in links for lo, _ in world.boxes([k])}
    rng = np.random.default_rng(TUCK_SEED)
    # Kept back from the product, a second arm stays out of the first arm's way; the most
    # compact posture about the base's axis crosses in front of the torso into it.
    root = np.asarray(p.getLinkState(body, limb[0], physicsClientId=cid)[4])

    def cost() -> float:
        return world.ahead(links, toward) + SPREAD_WEIGHT * world.spread(links, root)

    def above() -> bool:
        return all(lo[2] >= floor[k] - 0.001 for k in floor for lo, _ in world.boxes([k]))

    def fits(q: np.ndarray) -> float | None:  # the cost of a clear posture, or None
        _set(body, cid, limb, q)
        return cost() if above() and not _touches(world, pairs) else None

    scored = []
    for q in rng.uniform(lower, upper, (TUCK_SAMPLES, len(limb))):
        _set(body, cid, limb, q)
        if above():
            scored.append((cost(), q))
    best = next(((r, q) for r, q in sorted(scored, key=lambda s: s[0])
                 if fits(q) is not None), None)
    if best is None:
        _set(body, cid, limb, np.zeros(len(limb)))
        return None
    radius, q = best
    for _ in range(REFINE_STEPS):  # then a local search folds it in further
        trial = np.clip(q + rng.normal(0.0, REFINE_STEP, len(limb)), lower, upper)
        r = fits(trial)
        if r is not None and r < radius:
            radius, q = r, trial
    _set(body, cid, limb, q)
    return {j: round(float(v), 4) for j, v in zip(limb, q, strict=True)}, radius


def _touches(world: _Posed, pairs: list[SelfPair]) -> bool:
    """Whether some pair of links is nearer than it may be, bounding boxes compared first."""
    ends = {k for a, b, _ in pairs for k in (a, b)}
    box = {k: b for k in ends for b in world.boxes([k])}
    for a, b, allowed in pairs:
        if a not in box or b not in box:
            continue
        (lo_a, hi_a), (lo_b, hi_b) = box[a], box[b]
        if np.all(lo_a - allowed <= hi_b) and np.all(lo_b - allowed <= hi_a):
            gap = pair_gap(world.body, world.cid, a, b, max(allowed, 0.0))
            if gap is not None and gap < allowed:
                return True
    return False


def _set(body: int, cid: int, joints: list[int], q: np.ndarray) -> None:
    for j, v in zip(joints, q, strict=True):
        p.resetJointState(body, j, float(v), physicsClientId=cid)
