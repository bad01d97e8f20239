"""Dry-run checks of a robot template on its own: the URDF loads with the joints and tool link
the template names, the tool's axis, the reach it claims, and a home clear of the cell."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from app.errors import ActFlexError
from app.sim.arm import Arm
from app.sim.cell import SimCell
from app.sim.reach_checks import end_effector
from app.sim.robot import RobotTemplate
from app.sim.robot_defaults import REACH_SAMPLES, REACH_SEED
from app.sim.robot_urdf import derived, resolve
from app.sim.tool_suggest import TURNS_TO
from app.sim.validate_report import Check


def check_urdf(template: RobotTemplate) -> tuple[Check, RobotTemplate | None]:
    """The URDF loads, the arm joints are movable joints and the tool link exists, by name or
    index; and the template resolved (app.sim.robot_urdf): None when it cannot be."""
    try:
        path = template.urdf_path()
    except ActFlexError as exc:
        return Check("urdf_loads", False, str(exc)), None
    cid = p.connect(p.DIRECT)
    try:
        try:
            body = p.loadURDF(path, useFixedBase=True, physicsClientId=cid)
        except p.error as exc:
            return Check("urdf_loads", False, f"URDF {template.urdf!r} does not load in "
                         f"pybullet: {exc}", "check that every mesh it names is in the upload"
                         ), None
        n = p.getNumJoints(body, physicsClientId=cid)
        info = [p.getJointInfo(body, j, physicsClientId=cid) for j in range(n)]
        movable = [i[0] for i in info if i[2] in (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC)]
        joints = [{"index": i[0], "name": i[1].decode(), "link": i[12].decode(),
                   "movable": i[2] in (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC),
                   "velocity": round(i[11], 4), "effort": round(i[10], 4)} for i in info]
        data = {"links": n, "joints": joints,
                "base_link": p.getBodyInfo(body, physicsClientId=cid)[0].decode()}
        mount = template.mount_link()
        if isinstance(mount, int) and not 0 <= mount < n:
            return Check("urdf_loads", False, f"tool_link {mount} does not exist: "
                         f"the URDF has links 0..{n - 1}", _joint_hint(movable, info), data), None
        for j in [*(template.arm_joints or []), *template.fixed_joints]:
            if not isinstance(j, int):
                continue
            if not 0 <= j < n:
                return Check("urdf_loads", False, f"joint {j} does not exist: the URDF has "
                             f"joints 0..{n - 1}", _joint_hint(movable, info), data), None
            if j not in movable:
                return Check("urdf_loads", False, f"joint {j} ({info[j][1].decode()}) is not a "
                             "movable joint", _joint_hint(movable, info), data), None
    finally:
        p.disconnect(physicsClientId=cid)
    try:
        resolved = resolve(template)
    except ActFlexError as exc:
        return Check("urdf_loads", False, str(exc), _joint_hint(movable, info), data), None
    found = derived(resolved)
    data.update(tool_link=found["tool_link"], arm_joints=found["arm_joints"],
                mount_link=found["mount_link"], dropped_links=found.get("dropped_links", []))
    dropped = (f"; the geometry of {', '.join(data['dropped_links'])} is dropped"
               if data["dropped_links"] else "")
    return Check("urdf_loads", True, f"{n} joints, {len(movable)} movable; the arm joints are "
                 f"{', '.join(found['arm_joints'])}; the tool link is {found['tool_link']!r}"
                 f"{dropped}", data=data), resolved


def _joint_hint(movable: list[int], info: list) -> str:
    names = ", ".join(f"{j} {info[j][1].decode()}" for j in movable)
    last = info[-1][12].decode() if info else "?"
    return f"the movable joints are {names or 'none'}; the last link is {len(info) - 1} ({last})"


def check_tool_axis(cell: SimCell) -> Check:
    """Whether the tool link's z axis points out of the arm, as a flange's does: the simulated
    cup is mounted along it, so a wrong axis passes every simulated pick and fails on the
    real arm. A note when z points sideways (some arms hang their cup down from a level link),
    a failure when it points back into the arm.

    Out of the arm is the direction from the nearest link origin up the chain (at least 2 cm
    away) to the tool link's origin."""
    arm = cell.arm
    with arm.probing():
        arm.set(arm.home)
        tool, rot = arm.link_pose()
        link = arm.tool_link
        while link >= 0:
            link = p.getJointInfo(arm.body, link, physicsClientId=arm.cid)[16]
            origin = (np.asarray(p.getBasePositionAndOrientation(arm.body,
                                                                 physicsClientId=arm.cid)[0])
                      if link < 0 else arm.link_pose(link)[0])
            if np.linalg.norm(tool - origin) >= 0.02:
                break
    out = (tool - origin) / max(1e-9, float(np.linalg.norm(tool - origin)))
    axes = {name: float(rot[:, k] @ out) for k, name in enumerate("xyz")}
    data = {"cos_z_out": round(axes["z"], 3)}
    if axes["z"] >= 0.7:
        return Check("tool_axis", True, "the tool link's z axis points out of the arm", data=data)
    best = max(axes, key=lambda k: abs(axes[k]))
    sign = "" if axes[best] > 0 else "-"
    found = derived(cell.template)
    mount = found.get("mount_link", arm.tool_link)
    rpy = _rpy_to_z(best, sign, found.get("tool_frame", {}).get("rpy"))
    data["tool_rpy_suggested"] = rpy
    # Sideways is a note (some arms hang their cup down from a level link); back into the arm
    # is a failure: the cup would point at the arm's own wrist.
    backwards = axes["z"] <= -0.7
    return Check("tool_axis", not backwards, f"the tool link's z axis "
                 f"{'points back into' if backwards else 'does not point out of'} the arm "
                 f"(its {sign}{best} axis points out); the simulated cup is mounted along z",
                 "if the real cup is mounted along the flange's axis, give the template a tool "
                 f"frame turned so: tool: {{mount: {mount}, rpy: {_rpy_text(rpy)}}} "
                 "(no change to the URDF)", data)


def _rpy_to_z(axis: str, sign: str, current: list[float] | None = None) -> list[float]:
    """The rpy of a tool frame whose z axis is the present tool frame's axis `sign``axis`,
    composed with the tool frame's present rpy (in the mount link's frame)."""
    turn = TURNS_TO[(axis, -1 if sign == "-" else 1)]
    if not current or not any(current):
        return list(turn)
    q = p.multiplyTransforms((0, 0, 0), p.getQuaternionFromEuler(current), (0, 0, 0),
                             p.getQuaternionFromEuler(turn))[1]
    return [round(float(v), 4) for v in p.getEulerFromQuaternion(q)]


def _rpy_text(rpy: list[float]) -> str:
    return "[" + ", ".join(f"{v:g}" for v in rpy) + "]"


def check_reach(cell: SimCell) -> Check:
    """`reach` is no more than the URDF's tool point gets from the base (the action module
    accepts points within reach; a larger value lets it send the arm where it cannot go)."""
    arm, template = cell.arm, cell.template
    base = np.asarray(template.base_pose.xyz)
    rng = np.random.default_rng(REACH_SEED)  # the samples the derived reach is taken from
    far = 0.0
    with arm.probing():
        for q in rng.uniform(arm.lower, arm.upper, (REACH_SAMPLES, len(arm.joints))):
            arm.set(q)
            far = max(far, float(np.linalg.norm(arm.tool_point() - base)))
    data = {"reach": template.reach, "urdf_reach": round(far, 3)}
    if template.reach > far * 1.05:
        return Check("reach", False, f"reach is {template.reach} m but the tool point gets at "
                     f"most {far:.2f} m from the base", f"set reach: {math.floor(far * 100) / 100}",
                     data)
    return Check("reach", True, f"reach {template.reach} m; the tool point gets {far:.2f} m "
                 "from the base", data=data)


def check_home(cell: SimCell, suggested: dict | None = None) -> Check:
    """Home is clear of the table, the cell and the arm itself (every non-adjacent pair); a
    failure suggests the suggested home (app.sim.cell_suggestions.suggest_home) when it is clear."""
    template, checker, arm = cell.template, cell.checker, cell.arm
    names = checker.links
    ignored = [f"{names[a]} / {names[b]}" for a, b in checker.touching_at_home]
    data = {"self_pairs": len(checker.self_pairs), "touching_at_home": ignored,
            "home": list(template.home)}
    better = (f"home: {suggested['home']} ({suggested['detail']})"
              if suggested and suggested.get("ok") else None)
    # Only the standing part (links no arm joint moves: a base, a pedestal, a torso) may
    # stand on the table at home.
    grounded = sorted(set(checker.table_ok) & moved_links(arm))
    if grounded:
        return Check("home_clear", False, "links " + ", ".join(repr(names[k]) for k in grounded)
                     + " touch the table at home", better or "raise the home pose", data)
    checker.obstacles = cell.motion._obstacles()
    with checker.checking():
        contact = checker.first_contact(arm.home)
    if contact is not None:
        return Check("home_clear", False, f"at home {contact}", better or
                     "choose a home with the arm raised above the product and clear of it", data)
    note = f"; pairs touching at home, not checked: {', '.join(ignored)}" if ignored else ""
    return Check("home_clear", True, f"home is clear of the cell; {len(checker.self_pairs)} "
                 f"link pairs checked for self-collision{note}", data=data)


SLAB_HALF = (0.1, 0.1, 0.05)  # m: the probe beyond the cup's tip, across and along its axis


def _past_tip(cell: SimCell, beyond: float) -> list:
    """The robot's links reaching into a slab that starts `beyond` m past the cup's tip,
    across its axis (closest points, as pybullet gives them)."""
    arm, cid = cell.arm, cell.cid
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=SLAB_HALF, physicsClientId=cid)
    slab = p.createMultiBody(0.0, shape, physicsClientId=cid)
    try:
        tool, rot = arm.link_pose()
        tip = arm.tool_point()
        centre = tip + rot[:, 2] * (beyond + SLAB_HALF[2])
        quat = p.getLinkState(arm.body, arm.tool_link, computeForwardKinematics=True,
                              physicsClientId=cid)[5]
        p.resetBasePositionAndOrientation(slab, tuple(centre), quat, physicsClientId=cid)
        hand = end_effector(arm)  # what moves with the cup; the rest of the arm gets out of
        return [pt for pt in p.getClosestPoints(arm.body, slab, 0.0, physicsClientId=cid)
                if pt[8] < 0 and pt[3] in hand]
    finally:
        p.removeBody(slab, physicsClientId=cid)


def check_tool_clear(cell: SimCell) -> Check:
    """Nothing that moves with the cup (the links after the last arm joint) reaches past its
    tip along its axis, within 10 cm of it: a hand or fingers longer than the cup would press
    into the part before the cup seals. The jaws' fingers are the tool itself: nothing to
    check."""
    if cell.template.tool_kind() == "parallel_jaw":
        return Check("tool_clear", True, "the tool is the jaws: their fingers reach to the "
                     "tool point by design")
    arm = cell.arm
    with arm.probing():
        arm.set(arm.home)
        hits = _past_tip(cell, 0.001)
        if not hits:
            return Check("tool_clear", True, "nothing of the robot reaches past the cup's tip")
        names = sorted({cell.checker.links.get(pt[3], str(pt[3])) for pt in hits})
        lo, hi = 0.0, 2 * SLAB_HALF[2] * 2
        for _ in range(12):  # how far past the tip the robot reaches
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if _past_tip(cell, mid) else (lo, mid)
    past = round(hi + 0.005, 3)
    found = derived(cell.template)
    mount = found.get("mount_link", found.get("tool_link"))
    frame = found.get("tool_frame")
    if frame:
        xyz = np.asarray(frame["xyz"], float) + np.asarray(
            p.getMatrixFromQuaternion(p.getQuaternionFromEuler(frame["rpy"]))).reshape(3, 3)[
                :, 2] * past
        fix = (f"tool: {{mount: {mount}, xyz: {[round(float(v), 3) for v in xyz]}, rpy: "
               f"{frame['rpy']}, ...}} (the cup's frame {past:.3f} m further out along its axis)")
    else:
        fix = (f"tool: {{mount: {mount}, xyz: [0, 0, {past:.3f}]}} (the cup mounted "
               f"{past:.3f} m further out along the tool axis)")
    return Check("tool_clear", False, f"link{'s' if len(names) > 1 else ''} "
                 f"{', '.join(repr(n) for n in names)} reach{'' if len(names) > 1 else 'es'} "
                 f"{hi:.3f} m past the cup's tip along its axis: it would be pressed into a part "
                 "before the cup seals", f"{fix}, or tool.drop for links the cup replaces",
                 {"links": names, "past_tip_m": round(hi, 4)})


def moved_links(arm: Arm) -> set[int]:
    """The links some arm joint can lower or raise: each arm joint's link and every link under
    it, less those that only turn about a vertical axis (a shoulder housing on its pan joint
    keeps its height, so where it rests by the table at home it rests at every posture)."""
    cid, body = arm.cid, arm.body
    parent = {j: p.getJointInfo(body, j, physicsClientId=cid)[16] for j in range(arm.num_links)}
    moved: set[int] = set()
    with arm.probing():
        arm.set(arm.home)
        for j in range(arm.num_links):  # pybullet numbers a child after its parent
            if parent[j] in moved or (j in arm.joints and not _turns_level(body, cid, j)):
                moved.add(j)
    return moved


def _turns_level(body: int, cid: int, joint: int) -> bool:
    """Whether the joint is revolute about the world's vertical axis (at the present posture)."""
    info = p.getJointInfo(body, joint, physicsClientId=cid)
    if info[2] != p.JOINT_REVOLUTE:
        return False
    rot = np.asarray(p.getMatrixFromQuaternion(
        p.getLinkState(body, joint, physicsClientId=cid)[5])).reshape(3, 3)
    return abs(float((rot @ np.asarray(info[13]))[2])) > 0.999
