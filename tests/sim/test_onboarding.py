"""Bring your own robot, second pass (issue 33): a template in the URDF's own words (names, the
URDF's limits, a tool frame that replaces a gripper without editing the URDF), what the dry run
derives (a suggested home, the tool-down workspace), advice from the cause, and the old
templates resolving to exactly what they say.

The arm here is the UR10 of robot_templates/urdf/ with a two-finger hand on its flange whose x
axis, not z, points out (as the Jaco's end effector does): written by the test, so the suite
carries no robot package."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pybullet as p
import pytest

from app.errors import BadInput
from app.sim.cell import SimCell
from app.sim.products import SB
from app.sim.robot import (
    BUILT_IN,
    Envelope,
    Pose,
    RobotLibrary,
    load_template,
    parse_template,
)
from app.sim.robot_urdf import TOOL_LINK, derived, resolve, urdf_info
from app.sim.validate import dry_run, failure_summary
from app.sim.validate_robot import check_tool_axis, check_tool_clear
from app.sim.workspace import locate, tool_down_workspace

ROOT = Path(__file__).resolve().parents[2]


def _box_link(name: str, mass: float, inertia: float, centre_x: float, size: str) -> str:
    """A URDF link: one box, the same for what is seen and what collides."""
    shape = f'<origin xyz="{centre_x} 0 0"/><geometry><box size="{size}"/></geometry>'
    return f"""
  <link name="{name}">
    <inertial><mass value="{mass}"/>
      <inertia ixx="{inertia}" iyy="{inertia}" izz="{inertia}" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>{shape}</visual>
    <collision>{shape}</collision>
  </link>"""


# A two-finger hand on the flange, turned so its fingers point along the flange's x axis.
HAND = """
  <joint name="hand_joint" type="fixed">
    <parent link="tool0"/><child link="hand"/><origin xyz="0 0 0" rpy="0 -1.5708 0"/>
  </joint>""" + _box_link("hand", 0.5, 1e-4, 0.015, "0.03 0.08 0.06") + "".join(f"""
  <joint name="finger_{side}_joint" type="prismatic">
    <parent link="hand"/><child link="finger_{side}"/><origin xyz="0.03 {y} 0"/>
    <axis xyz="0 {1 if y > 0 else -1} 0"/>
    <limit lower="0" upper="0.03" effort="20" velocity="0.1"/>
  </joint>""" + _box_link(f"finger_{side}", 0.05, 1e-5, 0.035, "0.07 0.01 0.02")
    for side, y in (("left", 0.02), ("right", -0.02))) + "\n"

UR10_JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
               "wrist_2_joint", "wrist_3_joint"]
# Written in the URDF's words: no index, no limits, no home, no marker offset.
GRIPPER_ARM = f"""
name: gripper_ur10
urdf: gripper_ur10.urdf
base_pose: {{xyz: [0.0, 0.1, 0.0], rpy: [0.0, 0.0, 0.0]}}
arm_joints: [{", ".join(UR10_JOINTS)}]
tool: {{mount: hand, xyz: [0.03, 0.0, 0.0], rpy: [0.0, 1.5708, 0.0], length: 0.05,
        drop: below_mount}}
deposit: suggested
speed_scale: 0.5
primitives: [pick_and_place, drag]
reach: 1.3
card: A UR10 with a vacuum cup in place of its two-finger gripper.
"""


@pytest.fixture(scope="module")
def library(tmp_path_factory) -> RobotLibrary:
    """A robot directory with the UR10 and its hand, and the template above."""
    folder = tmp_path_factory.mktemp("robots")
    (folder / "urdf").mkdir()
    ur10 = (ROOT / "robot_templates" / "urdf" / "ur10.urdf").read_text()
    (folder / "urdf" / "gripper_ur10.urdf").write_text(ur10.replace("</robot>", HAND + "</robot>"))
    (folder / "gripper_ur10.yaml").write_text(GRIPPER_ARM)
    return RobotLibrary(robot_dir=folder)


def names_of(template) -> dict:
    """The template's joints and tool link written as the URDF names them."""
    info = urdf_info(template.urdf_path())
    joint = {j.index: j.name for j in info.joints}
    return {"arm_joints": [joint[j] for j in template.arm_joints],
            "tool_link": info.link_name(template.tool_link),
            "fixed_joints": {joint[j]: q for j, q in template.fixed_joints.items()},
            "coupled_joints": {joint[c]: {joint[a]: k for a, k in terms.items()}
                               for c, terms in template.coupled_joints.items()}}


@pytest.mark.parametrize("name", [t.name for t in BUILT_IN.templates()])
def test_every_old_template_resolves_to_what_it_says(name):
    """Indices are still read, and nothing a template gives is changed; the same template by
    names resolves to the same indices."""
    template = load_template(name)
    resolved = resolve(template)
    for field in ("arm_joints", "tool_link", "fixed_joints", "coupled_joints", "home",
                  "max_velocity", "max_acceleration", "marker_to_base", "tool_offset",
                  "base_pose", "deposit", "product_origin", "reach"):
        assert getattr(resolved, field) == getattr(template, field), field
    assert resolved.urdf_path() == template.urdf_path()  # no tool frame: the URDF as it is
    by_name = template.model_copy(update=names_of(template))
    again = resolve(by_name)
    for field in ("arm_joints", "tool_link", "fixed_joints", "coupled_joints"):
        assert getattr(again, field) == getattr(template, field), field


def test_names_that_are_not_in_the_urdf_are_refused_with_the_names_there_are():
    panda = load_template("panda")
    with pytest.raises(BadInput, match="'panda_joint9' is not a joint of the URDF; its "
                                       "movable joints are panda_joint1"):
        resolve(panda.model_copy(update={"arm_joints": [*range(6), "panda_joint9"]}))
    with pytest.raises(BadInput, match="'flange' is not a link of the URDF; its links are "):
        resolve(panda.model_copy(update={"tool_link": "flange"}))
    with pytest.raises(BadInput, match="tool_link, or tool.mount"):
        parse_template(GRIPPER_ARM.replace("tool: {mount: hand,", "tool: {"))


def test_limits_come_from_the_urdf_and_the_marker_from_the_base_pose():
    panda = load_template("panda").model_copy(update={
        "max_velocity": None, "max_acceleration": None, "marker_to_base": None,
        "base_pose": Pose(xyz=(0.1, 0.05, 0.0), rpy=(0.0, 0.0, 0.5))})
    resolved = resolve(panda)
    info = urdf_info(panda.urdf_path())
    assert resolved.max_velocity == [info.joints[j].velocity for j in range(7)]
    assert resolved.max_effort == [info.joints[j].effort for j in range(7)]
    assert resolved.max_acceleration == [round(4 * v, 3) for v in resolved.max_velocity]
    marker = resolved.to_world((*resolved.marker_to_base[:2], 0.0))
    assert np.allclose(marker[:2], (-0.4, -0.8), atol=1e-3)  # where the others' lies
    assert set(derived(resolved)) >= {"max_velocity", "max_acceleration", "marker_to_base"}


def test_the_tool_frame_replaces_the_gripper_without_editing_the_urdf(library):
    template = library.load("gripper_ur10")
    original = Path(template.urdf_path()).read_text()
    resolved = resolve(template)
    assert Path(template.urdf_path()).read_text() == original
    found = derived(resolved)
    assert found["tool_link"] == TOOL_LINK and found["mount_link"] == "hand"
    assert found["dropped_links"] == ["finger_left", "finger_right"]
    assert found["arm_joints"] == UR10_JOINTS
    with SimCell(SB, template, {}) as cell:
        arm = cell.arm
        names = {p.getJointInfo(arm.body, j, physicsClientId=arm.cid)[12].decode(): j
                 for j in range(arm.num_links)}
        for finger in ("finger_left", "finger_right"):  # no geometry, no joint to move
            assert not p.getCollisionShapeData(arm.body, names[finger], physicsClientId=arm.cid)
            assert p.getJointInfo(arm.body, names[finger],
                                  physicsClientId=arm.cid)[2] == p.JOINT_FIXED
        assert p.getCollisionShapeData(arm.body, names["hand"], physicsClientId=arm.cid)
        assert check_tool_axis(cell).detail == "the tool link's z axis points out of the arm"
        # The cup's tip is 3 cm + 5 cm out of the flange (tool0), along its z axis.
        with arm.probing():
            arm.set(arm.home)
            flange, rot = arm.link_pose(names["tool0"])
            assert np.allclose(arm.tool_point(), flange + rot[:, 2] * 0.08, atol=1e-6)
    # The hand as it stands: the tool axis check says the hand's x points out, and how to turn
    # the cup's frame.
    plain = template.model_copy(update={"tool": template.tool.model_copy(
        update={"drop": [], "rpy": (0.0, 0.0, 0.0), "xyz": (0.0, 0.0, 0.0)})})
    with SimCell(SB, plain, {}) as cell:
        note = check_tool_axis(cell)
        assert note.ok and "its x axis points out" in note.detail
        assert "tool: {mount: hand, rpy: [0, 1.5708, 0]}" in note.suggestion
    # Turned right but the fingers kept: they reach past the cup, and tool_clear says how far.
    kept = template.model_copy(update={"tool": template.tool.model_copy(update={"drop": []})})
    with SimCell(SB, kept, {}) as cell:
        clear = check_tool_clear(cell)
        assert not clear.ok and clear.data["links"] == ["finger_left", "finger_right"]
        assert 0.015 < clear.data["past_tip_m"] < 0.025  # 10 cm of fingers, 8 cm of cup
        assert "tool: {mount: hand, xyz: [0.05" in clear.suggestion
    # Turned back into the arm, the cup fails tool_axis and the work is not tried.
    backwards = template.model_copy(update={"tool": template.tool.model_copy(
        update={"rpy": (0.0, -1.5708, 0.0)})})
    report = dry_run(backwards, placements=[Envelope().corners()[0]])
    names = [c["name"] for c in report["checks"]]
    assert names[-1] == "tool_axis" and not report["checks"][-1]["ok"]
    assert "points back into the arm" in report["checks"][-1]["detail"]


def test_a_template_in_the_urdfs_words_passes_its_first_dry_run(library):
    """No home, no limits, no marker offset, the gripper dropped: accepted on the first try,
    with what it derived in the report."""
    template = library.load("gripper_ur10")
    corners = Envelope().corners()
    report = dry_run(template, placements=[corners[0], corners[-1]])
    assert report["ok"], failure_summary(report)
    resolved = report["derived"]["resolved"]
    assert set(resolved["derived"]) == {"max_velocity", "max_acceleration", "max_effort",
                                        "marker_to_base", "home", "deposit"}
    assert resolved["derived"]["deposit"].startswith("suggested: reached straight down")
    deposit = next(c for c in report["checks"] if c["name"] == "deposit_reachable")
    assert "straight down, the largest part held clear of the arm" in deposit["detail"]
    assert "suggested" in resolved["derived"]["home"]
    home = report["derived"]["home_suggested"]
    assert home["ok"] and home["home"] == resolved["home"]
    workspace = report["derived"]["workspace"]
    assert workspace["frame"] == "base" and workspace["height_band"][0] == 0.0
    assert workspace["radius_band"][1] >= 1.0 and workspace["profile"]


def test_advice_says_height_when_the_cup_cannot_rise_to_the_work():
    """The uArm's cup reaches about 0.3 m pointing down: offered the product 0.25 m up, the
    dry run says it is height, not radius, names the point's frames, and suggests one change
    the solver has checked."""
    uarm = load_template("uarm_swift_pro").model_copy(
        update={"envelope": Envelope(x=(0.0, 0.0), y=(0.0, 0.0), z=(0.0, 0.25))})
    report = dry_run(uarm)
    check = next(c for c in report["checks"] if c["name"] == "workspace")
    assert not check["ok"] and check["data"]["cause"] == "height", check
    assert "above the" in check["detail"] and "world frame" in check["detail"] \
        and "base frame" in check["detail"]
    # The work spans more height than the cup reaches down: no base move helps, a lower
    # envelope does, and the solver said so before it was suggested.
    assert check["data"]["verified"] and "envelope z: [0, " in check["suggestion"]
    top = float(check["suggestion"].split("envelope z: [0, ")[1].split("]")[0])
    assert 0.0 < top < 0.15
    # Per product, the placements it served: the low one, not the high one, for height.
    served = {e["placement"]["z"]: e for e in report["derived"]["placements_served"]["DEVICE"]}
    assert served[0.0]["ok"] and served[0.0]["cause"] is None
    assert not served[0.25]["ok"] and served[0.25]["cause"] == "height"
    assert "z=+0.25" in served[0.25]["detail"] and served[0.25]["check"].startswith("pick_")
    # The deposit as the side view draws it: uArm's (0, 0.2, 0.1) in its base frame.
    assert report["derived"]["workspace"]["deposit"] == {"r": 0.2, "z": 0.1, "azimuth_deg": 90.0}
    lower = uarm.model_copy(update={"envelope": Envelope(x=(0.0, 0.0), y=(0.0, 0.0),
                                                         z=(0.0, top))})
    again = dry_run(lower)
    assert again["ok"], failure_summary(again)
    # Said once, however many picks it fails: the report's advice lists it one time.
    advice = [a["suggestion"] for a in report["advice"]]
    assert len(advice) == len(set(advice))
    assert not any("towards the product" in a for a in advice)


def test_advice_says_radius_and_how_far_when_the_base_stands_too_far():
    ur10 = load_template("ur10")
    far = ur10.model_copy(update={"base_pose": ur10.base_pose.model_copy(
        update={"xyz": (0.0, 0.75, 0.0)})})
    report = dry_run(far, placements=[{"x": 0.0, "y": -0.1, "z": 0.0}])
    check = next(c for c in report["checks"] if c["name"] == "workspace")
    assert not check["ok"] and "radius" in check["data"]["cause"], check
    assert check["data"]["worst"]["cause"] == "radius" and "m out, beyond the" in check["detail"]
    assert check["data"]["verified"] and "towards the product" in check["suggestion"]
    moved = float(check["suggestion"].split("base_pose xyz [")[1].split(",")[1])
    assert moved < 0.75  # the base comes nearer the product (at y = -0.6)
    # Following it, that check passes.
    fixed = far.model_copy(update={"base_pose": far.base_pose.model_copy(
        update={"xyz": (0.0, moved, 0.0)})})
    with SimCell(SB, fixed, {"y": -0.1}) as cell:
        workspace = tool_down_workspace(cell)
        point = cell.template.to_base((0.0, -0.6, 0.2))
        assert locate(workspace, point)["cause"] is None


def test_the_workspace_is_the_tool_down_one():
    """The Panda's tool point gets 1.2 m from its base at any angle, but with the cup down the
    highest it reaches is well below that."""
    with SimCell(SB, load_template("panda"), {}) as cell:
        workspace = tool_down_workspace(cell)
    lo, hi = workspace["height_band"]
    assert lo == 0.0 and 0.5 < hi < 1.0
    rows = {row["z"]: row for row in workspace["profile"]}
    assert rows[0.0]["r_max"] > rows[max(rows)]["r_max"]  # it reaches less far up high
    assert math.isclose(workspace["azimuth_deg"], -90.0, abs_tol=1.0)  # towards the product


def test_the_envelope_has_corners_and_says_what_lies_outside():
    env = Envelope(x=(-0.05, 0.05), y=(0.0, 0.0), z=(0.0, 0.03))
    assert env.corners() == [{"x": x, "y": 0.0, "z": z} for x in (-0.05, 0.05)
                             for z in (0.0, 0.03)]
    assert env.outside({"x": 0.05, "z": 0.03}) == []
    assert env.outside({"x": 0.1, "y": 0.0, "z": 0.1, "yaw": 0.2}) == [
        "x = 0.1 is outside -0.05..0.05", "z = 0.1 is outside 0..0.03",
        "yaw = 0.2 is outside 0..0"]
    with pytest.raises(ValueError, match="envelope x"):
        Envelope(x=(0.1, -0.1))
    template = load_template("uarm_swift_pro")
    assert template.proved_envelope().corners() == Envelope(
        x=(-0.05, 0.05), y=(-0.03, 0.0), z=(0.0, 0.03)).corners()
    assert template.offered_products() == ["DEVICE"]
    assert load_template("ur10").proved().envelope == Envelope()


def test_advice_given_again_after_a_change_says_so():
    """The API remembers each name's last advice: the same advice after the template changed
    is marked repeated, with a sentence; the first time, or for the same template, it is not."""
    from app.api.robots import _mark_repeated

    ur10 = load_template("ur10").model_copy(update={"name": "advice_probe"})
    report = {"advice": [{"suggestion": "move the base 0.10 m towards the product"}]}
    _mark_repeated(ur10, report)
    assert report["advice"][0]["repeated"] is False
    again = {"advice": [{"suggestion": "move the base 0.10 m towards the product"}]}
    _mark_repeated(ur10, again)  # the same template: nothing changed, nothing to say
    assert again["advice"][0]["repeated"] is False
    moved = ur10.model_copy(update={"reach": 1.2})
    third = {"advice": [{"suggestion": "move the base 0.10 m towards the product"}]}
    _mark_repeated(moved, third)
    assert third["advice"][0]["repeated"] is True
    assert "without fixing it" in third["advice"][0]["note"]


def test_a_failure_summary_gives_each_suggestion_once_and_names_the_rest_of_the_picks():
    failed = [{"name": "reach", "ok": False, "detail": "too far", "suggestion": "move it"}]
    failed += [{"name": f"pick_SB_{i}", "ok": False, "detail": "unreachable",
                "suggestion": "offer it lower"} for i in range(6)]
    message = failure_summary({"robot": "arm", "checks": [
        *failed, {"name": "urdf_loads", "ok": True, "detail": "", "suggestion": None}]})
    assert message.count("offer it lower") == 1 and "Suggestion: as for pick_SB_0." in message
    assert message.endswith("and 3 more picks failed: pick_SB_3, pick_SB_4, pick_SB_5")
    assert "urdf_loads" not in message and "reach: too far. Suggestion: move it" in message


@pytest.mark.parametrize(("drop", "out"), [("below_mount", 0.03), ([], 0.10)])
def test_a_suggested_tool_frame_turns_the_cup_out_and_mounts_it_past_the_hand(library, drop,
                                                                              out):
    """The hand's x axis points out of the arm; its box reaches 3 cm out, its fingers 10 cm:
    the derived frame turns z onto x and mounts the cup just past what is left of the hand,
    and the checks that would have advised it pass."""
    template = library.load("gripper_ur10")
    suggested = template.model_copy(update={"tool": template.tool.model_copy(update={
        "xyz": "suggested", "rpy": "suggested", "drop": drop})})
    frame = derived(resolve(suggested))["tool_frame"]
    assert frame["rpy"] == [0.0, 1.5708, 0.0]
    assert frame["xyz"][1:] == [0.0, 0.0] and out < frame["xyz"][0] <= out + 0.007
    assert "the one pointing out of the arm" in frame["from"]
    with SimCell(SB, suggested, {}) as cell:
        assert check_tool_axis(cell).detail == "the tool link's z axis points out of the arm"
        assert check_tool_clear(cell).ok


def test_the_dry_run_makes_only_the_changes_the_template_lets_it():
    """The far UR10's advice moves the base and sets a deposit: a template that lets the dry
    run adjust the envelope only gets the advice and no change."""
    ur10 = load_template("ur10")
    far = ur10.model_copy(update={"base_pose": ur10.base_pose.model_copy(
        update={"xyz": (0.0, 0.75, 0.0)}), "adjust": ["envelope"]})
    report = dry_run(far, placements=[{"x": 0.0, "y": -0.1, "z": 0.0}])
    assert not report["ok"] and "adjusted" not in report["derived"]
    workspace = next(c for c in report["checks"] if c["name"] == "workspace")
    assert set(workspace["data"]["change"]) == {"base_pose", "marker_to_base"}


def test_dropping_the_link_the_last_arm_joint_turns_keeps_that_joint(library):
    """The cup replacing the whole wrist-and-gripper: the last arm joint's own link loses its
    geometry, and the joint still turns (it was fixed with it, and the arm lost a joint)."""
    template = library.load("gripper_ur10")
    bare = template.model_copy(update={"tool": template.tool.model_copy(update={
        "mount": "tool0", "xyz": "suggested", "rpy": "suggested",
        "drop": ["wrist_3_link", "hand", "finger_left", "finger_right"]})})
    resolved = resolve(bare)
    assert derived(resolved)["arm_joints"] == UR10_JOINTS
    tooled = urdf_info(resolved.urdf_path())
    last = tooled.joints[resolved.arm_joints[-1]]
    assert last.name == "wrist_3_joint" and last.movable
    assert "wrist_3_link" in derived(resolved)["dropped_links"]


def test_the_dry_run_does_not_take_the_same_advice_twice(monkeypatch):
    """Advice the template already follows and still fails with is not applied again: one
    round, then the report as it stands (a loop of the same change taught nothing)."""
    import app.sim.validate as validate

    runs = []
    failing = {"ok": False, "derived": {}, "checks": [{
        "name": "workspace", "ok": False, "detail": "still out", "suggestion": "own cell",
        "data": {"change": {"product_origin": "suggested"}}}]}
    monkeypatch.setattr(validate, "one_dry_run", lambda t, *a: runs.append(t) or failing)
    ur10 = load_template("ur10").model_copy(update={"adjust": ["product_origin"]})
    report = validate.dry_run(ur10)
    assert len(runs) == 2 and runs[1].product_origin == "suggested"
    assert [r["change"] for r in report["derived"]["adjusted"]["rounds"]] == [
        {"product_origin": "suggested"}]
