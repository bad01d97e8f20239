"""A tool frame derived from the URDF (`tool: {rpy: suggested, xyz: suggested}`): the cup's axis
along the mount link's axis that points out of the arm, and the cup mounted just past
everything of the hand that reaches beyond the mount link's origin along it.

The same rules as the dry run's checks (app/sim/validate_robot.py: `tool_axis`, `tool_clear`),
applied before the cell is built instead of advised after a failed dry run. Out of the arm is
the direction from the nearest link origin up the chain (at least 2 cm away) to the mount
link's origin; the hand is every link the last arm joint moves, the dropped ones gone.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from app.sim.urdf_model import TOOL_LINK, UrdfInfo, tool_urdf

SUGGESTED = "suggested"
CLEAR_M = 0.005  # the cup's base this far past the last of the hand
MAX_PAST_M = 0.3  # the longest hand looked for
SCAN_M = 0.005  # the slab's steps out along the axis before the last one is halved
OUT_MIN_M = 0.02  # the link origin the out direction is taken from is at least this far
# The rpy that turns a frame's z axis onto its own axis ("x", "y" or "z", +1 or -1).
TURNS_TO = {("x", 1): (0.0, 1.5708, 0.0), ("x", -1): (0.0, -1.5708, 0.0),
            ("y", 1): (-1.5708, 0.0, 0.0), ("y", -1): (1.5708, 0.0, 0.0),
            ("z", 1): (0.0, 0.0, 0.0), ("z", -1): (3.1416, 0.0, 0.0)}


def suggest_frame(path: str, info: UrdfInfo, mount: int, arm: list[int],
                  posture: dict[int, float], xyz: object, rpy: object,
                  drop: list[str]) -> tuple[tuple, tuple, str]:
    """The tool frame's (xyz, rpy) in the mount link's frame, each the given value or the
    derived one where it says "suggested", and a sentence on how they were found."""
    turn = (0.0, 0.0, 0.0) if rpy == SUGGESTED else tuple(rpy)  # type: ignore[arg-type]
    cid = p.connect(p.DIRECT)
    try:
        urdf = tool_urdf(path, info.link_name(mount), (0.0, 0.0, 0.0), turn, drop,
                         tuple(info.joints[j].name for j in arm))
        body = p.loadURDF(urdf, useFixedBase=True, physicsClientId=cid)
        for j, q in posture.items():
            p.resetJointState(body, j, q, physicsClientId=cid)
        tool = _link_index(body, cid, TOOL_LINK)
        origin, rot = _pose(body, cid, tool)
        words = []
        if rpy == SUGGESTED:
            out = origin - _origin_up_the_chain(body, cid, mount, origin)
            cosines = rot.T @ (out / max(1e-9, float(np.linalg.norm(out))))
            k = int(np.argmax(np.abs(cosines)))
            turn = TURNS_TO[("xyz"[k], 1 if cosines[k] > 0 else -1)]
            words.append(f"the cup's axis along the mount link's {'' if cosines[k] > 0 else '-'}"
                         f"{'xyz'[k]} axis, the one pointing out of the arm")
        axis_local = np.asarray(p.getMatrixFromQuaternion(p.getQuaternionFromEuler(turn)),
                                float).reshape(3, 3)[:, 2]
        if xyz == SUGGESTED:
            hand = hand_links(body, cid, arm[-1])
            past = _reach_past(body, cid, hand, origin, rot @ axis_local)
            offset = past + CLEAR_M if past > 0 else 0.0
            xyz = tuple(round(float(v), 4) + 0.0 for v in axis_local * offset)  # no -0.0
            words.append(f"mounted {offset:.3f} m out along it, {CLEAR_M * 1000:g} mm past the "
                         f"hand's farthest point" if past > 0 else
                         "mounted at the mount link's origin: nothing of the hand reaches past it")
    finally:
        p.disconnect(physicsClientId=cid)
    return tuple(xyz), tuple(turn), "; ".join(words)  # type: ignore[arg-type]


def _link_index(body: int, cid: int, name: str) -> int:
    for j in range(p.getNumJoints(body, physicsClientId=cid)):
        if p.getJointInfo(body, j, physicsClientId=cid)[12].decode() == name:
            return j
    raise KeyError(name)


def _pose(body: int, cid: int, link: int) -> tuple[np.ndarray, np.ndarray]:
    """A link's frame in the world: origin and rotation matrix."""
    if link < 0:
        pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=cid)
    else:
        state = p.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=cid)
        pos, quat = state[4], state[5]
    return np.asarray(pos, float), np.asarray(p.getMatrixFromQuaternion(quat), float).reshape(3, 3)


def _origin_up_the_chain(body: int, cid: int, mount: int, origin: np.ndarray) -> np.ndarray:
    """The first link origin up the chain from the mount link at least OUT_MIN_M away."""
    link = mount
    while link >= 0:
        link = p.getJointInfo(body, link, physicsClientId=cid)[16]
        there = _pose(body, cid, link)[0]
        if np.linalg.norm(origin - there) >= OUT_MIN_M:
            return there
    return _pose(body, cid, -1)[0]


def hand_links(body: int, cid: int, last_arm_joint: int) -> set[int]:
    """The links the last arm joint moves (its own and every link below it): the hand."""
    out = {last_arm_joint}
    for j in range(last_arm_joint + 1, p.getNumJoints(body, physicsClientId=cid)):
        if p.getJointInfo(body, j, physicsClientId=cid)[16] in out:
            out.add(j)
    return out


def _reach_past(body: int, cid: int, hand: set[int], origin: np.ndarray,
                axis: np.ndarray) -> float:
    """How far past `origin` along `axis` the hand's geometry reaches (0: not at all), found
    by moving a wide thin slab out along the axis (bisection, 1 mm)."""
    half = (0.15, 0.15, 0.0005)
    slab = p.createMultiBody(0.0, p.createCollisionShape(p.GEOM_BOX, halfExtents=half,
                                                         physicsClientId=cid),
                             physicsClientId=cid)
    z = np.array([0.0, 0.0, 1.0])
    rot_axis = np.cross(z, axis)
    angle = float(np.arccos(np.clip(z @ axis, -1.0, 1.0)))
    quat = (p.getQuaternionFromAxisAngle(rot_axis.tolist(), angle)
            if np.linalg.norm(rot_axis) > 1e-9 else
            p.getQuaternionFromEuler((np.pi if angle > 1.0 else 0.0, 0.0, 0.0)))

    def touches(d: float) -> bool:
        p.resetBasePositionAndOrientation(slab, (origin + axis * d).tolist(), quat,
                                          physicsClientId=cid)
        return any(pt[3] in hand for pt in p.getClosestPoints(body, slab, 0.0,
                                                             physicsClientId=cid))

    try:
        # The farthest 5 mm step the hand still meets (a finger may stand apart from the
        # palm), then that step halved down to a millimetre.
        steps = [d for d in np.arange(0.001, MAX_PAST_M, SCAN_M) if touches(float(d))]
        if not steps:
            return 0.0
        lo, hi = float(steps[-1]), float(steps[-1]) + SCAN_M
        while hi - lo > 0.001:
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if touches(mid) else (lo, mid)
        return hi
    finally:
        p.removeBody(slab, physicsClientId=cid)
