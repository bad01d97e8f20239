"""Defaults for what a template may leave out and only the URDF can tell: the arm joints (the
movable joints on the chain from the base to the tool's mount link), the reach (how far the
cup's tip gets from the base) and the robot's card (what the action module is told); and the
arm's span, how far its tip can be from its first joint at most."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pybullet as p

from app.errors import BadInput
from app.sim.robot import RobotTemplate
from app.sim.urdf_model import UrdfInfo, sampling_ranges

REACH_SAMPLES = 3000  # random configurations that measure how far the cup's tip gets
REACH_SEED = 0


def chain_joints(template: RobotTemplate, info: UrdfInfo, mount: int) -> list[int]:
    """The movable joints from the base to `mount`, base first, less the fixed and coupled
    ones the template names (a torso lift held still, a linkage's passive joint)."""
    held = {info.joint(j, "fixed joint") for j in template.fixed_joints}
    held |= {info.joint(j, "coupled joint") for j in template.coupled_joints}
    chain, link = [], mount
    while link >= 0:
        joint = info.joints[link]
        if joint.movable and link not in held:
            chain.append(link)
        link = joint.parent
    if not chain:
        raise BadInput(f"no movable joint lies between the base and {info.link_name(mount)!r}:"
                       f" name the arm's joints (arm_joints); {info.movable_names()}")
    return chain[::-1]


def sampled_reach(urdf_file: str, arm: list[int], fixed: dict[int, float], tool_link: int,
                  cup_length: float) -> float:
    """The farthest the cup's tip gets from the base link's origin over random postures
    within the joint limits, rounded down to the centimetre (the `reach` check's measure)."""
    cid = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(urdf_file, useFixedBase=True, physicsClientId=cid,
                          flags=p.URDF_IGNORE_VISUAL_SHAPES | p.URDF_IGNORE_COLLISION_SHAPES)
        for j, q in fixed.items():
            p.resetJointState(body, j, q, physicsClientId=cid)
        infos = [p.getJointInfo(body, j, physicsClientId=cid) for j in arm]
        lower, upper = sampling_ranges([(i[8], i[9]) for i in infos])
        far = 0.0
        for q in np.random.default_rng(REACH_SEED).uniform(lower, upper, (REACH_SAMPLES,
                                                                           len(arm))):
            for j, v in zip(arm, q, strict=True):
                p.resetJointState(body, j, float(v), physicsClientId=cid)
            s = p.getLinkState(body, tool_link, computeForwardKinematics=True,
                               physicsClientId=cid)
            rot = np.asarray(p.getMatrixFromQuaternion(s[5])).reshape(3, 3)
            far = max(far, float(np.linalg.norm(np.asarray(s[4]) + rot[:, 2] * cup_length)))
    finally:
        p.disconnect(physicsClientId=cid)
    return math.floor(far * 100) / 100


def written_card(template: RobotTemplate, joints: int, reach: float) -> str:
    """A card for a template that gives none, in the words the built-in cards use."""
    if template.tool_kind() == "suction":
        tool = (f"a {template.cup_length() * 100:.0f} cm vacuum cup pointing down. It picks a "
                "part by touching the centre of its top face and lifting it straight up; it "
                "cannot pick a part that something else rests on.")
    else:
        tool = ("parallel jaws pointing down. It picks a part by closing its fingers on two "
                "opposite sides of it and lifting it straight up.")
    return (f"{template.name}: a {joints}-joint arm ({Path(template.urdf).name}) on a fixed "
            f"base at the origin of its base frame, {reach:g} m reach, with {tool}")


def chain_span(body: int, cid: int, first: int, tool_link: int, cup_length: float) -> float | None:
    """An upper bound on how far the cup's tip gets from joint `first`'s origin: the lengths
    between the joint origins down the chain (each fixed in its link, whatever the posture),
    the tool's, and a sliding joint's travel; None when `first` itself slides."""
    def origin(link: int) -> np.ndarray:
        return np.asarray(p.getLinkState(body, link, computeForwardKinematics=True,
                                         physicsClientId=cid)[4])

    total, link = cup_length, tool_link
    while link != first:
        info = p.getJointInfo(body, link, physicsClientId=cid)
        if info[16] < 0:  # `first` is not up the chain
            return None
        total += float(np.linalg.norm(origin(link) - origin(info[16])))
        if info[2] == p.JOINT_PRISMATIC:
            total += max(0.0, info[9] - info[8])
        link = info[16]
    if p.getJointInfo(body, first, physicsClientId=cid)[2] == p.JOINT_PRISMATIC:
        return None
    return total
