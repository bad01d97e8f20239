"""The parallel-jaw gripper: the template's tools, and physical grasps in the cell (the
Panda's own fingers on the device's battery, held by friction or slipping out)."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest
from support import on_part

from app.errors import BadInput
from app.pipeline.schemas import Action, Grasp
from app.sim.cell import SimCell
from app.sim.jaws import JawGripper
from app.sim.products import DEVICE
from app.sim.robot import load_template, parse_template
from app.sim.robot_tools import what_it_holds
from app.sim.robot_urdf import resolve
from app.sim.validate_picks import check_picks
from app.viz.kinematics import RobotModel

JAW = ("tools: {parallel_jaw: {fingers: [panda_finger_joint1, panda_finger_joint2], "
       "stroke: 0.08, finger_length: 0.045, finger_width: 0.021, finger_thickness: 0.026, "
       "grip_force: 20}}")
BASE = """name: jaw_test
urdf: franka_panda/panda.urdf
arm_joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5,
             panda_joint6, panda_joint7]
tool_link: panda_grasptarget
primitives: [pick_and_place]
reach: 0.855
card: a test arm
"""


def test_a_template_declares_its_tools_and_fingers_of_its_own():
    assert load_template("panda").tool_kind() == "suction"  # no tools: the cup, as before
    hand = resolve(load_template("panda_hand"))
    assert hand.tool_kind() == "parallel_jaw" and hand.tools.parallel_jaw.fingers == [9, 10]
    assert parse_template(BASE + JAW).tools.parallel_jaw.stroke == 0.08
    # What each holds, for the robot list: 2 pads x 20 N x friction 1 = 40 N, 4.1 kg.
    assert what_it_holds(hand.tools) == {"kind": "parallel_jaw", "holds": (
        "parts up to 8 cm across the jaws with room for 2.6 cm fingers beside them, up to "
        "4.1 kg; not a flat part")}
    assert what_it_holds(None)["holds"] == ("parts with a flat top at least 3 cm across, up "
                                            "to 20.4 kg")
    with pytest.raises(BadInput, match="needs a tool changer"):
        parse_template(BASE + JAW.replace("tools: {", "tools: {suction: {radius: 0.02}, "))
    with pytest.raises(BadInput, match="gripper of their own"):  # the arm's fingers stay on
        parse_template(BASE + JAW.replace("tools: {", "tools: {suction: {radius: 0.02}, "
                                          "changer: {stand: [0.5, 0.3]}, "))
    with pytest.raises(BadInput, match="needs two tools"):
        parse_template(BASE + JAW.replace("tools: {", "tools: {changer: {stand: [0.5, 0.3]}, "))
    with pytest.raises(BadInput, match="file of the robot library"):
        parse_template(BASE + JAW.replace("parallel_jaw: {", "parallel_jaw: {urdf: /etc/x, "))
    with pytest.raises(BadInput, match="declares no tool"):
        parse_template(BASE + "tools: {}")
    with pytest.raises(BadInput, match="also an arm joint or a fixed joint"):
        parse_template(BASE + JAW + "\nfixed_joints: {panda_finger_joint1: 0.0}")
    with pytest.raises(BadInput, match="the jaws do not drag"):
        parse_template(BASE.replace("[pick_and_place]", "[pick_and_place, drag]") + JAW)
    with pytest.raises(BadInput, match="stroke"):
        parse_template(BASE + JAW.replace("stroke: 0.08", "stroke: -0.08"))
    with pytest.raises(BadInput, match="not a prismatic joint"):
        resolve(parse_template(BASE + JAW.replace("panda_finger_joint2", "panda_hand_joint")))


def jaw_pick(grip_force: float | None = None, tips_below_top: float = 0.018) -> tuple:
    """The hand's pick of the battery (the lid left out) across its 7 cm side, placed from
    the product's data, as a test harness may: the result, what the jaws held and how many
    constraints the world had at every tick, where the battery ended, the deposit, its body."""
    template = load_template("panda_hand")
    if grip_force is not None:
        jaw = template.tools.parallel_jaw.model_copy(update={"grip_force": grip_force})
        template = template.model_copy(update={"tools": template.tools.model_copy(
            update={"parallel_jaw": jaw})})
    with SimCell(DEVICE, template, {}) as cell:
        cell.withhold(["lid"])
        assert isinstance(cell.cup, JawGripper)
        body = cell.scene.parts["battery"]
        pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=cell.cid)
        x, y, z = cell.template.to_base(pos)
        top = z + DEVICE.parts[2].size[2] / 2
        yaw = p.getEulerFromQuaternion(quat)[2] + math.pi / 2  # across the narrow side
        action = Action(type="pick_and_place", object_id="battery",
                        move_from=(x, y, top + 0.05), move_to=cell.describe().deposit,
                        description="jaws", tool="parallel_jaw",
                        grasp=Grasp(yaw=yaw, width=0.07, z=top - tips_below_top))
        seen: list[tuple[int | None, int]] = []
        tick = cell.motion.tick

        def watched(*args, **kwargs) -> None:
            tick(*args, **kwargs)
            seen.append((cell.cup.held, on_part(cell.cid, body)))

        cell.motion.tick = watched
        result = cell.execute(action)
        after = np.asarray(p.getBasePositionAndOrientation(body, physicsClientId=cell.cid)[0])
        gaps = [sum(f["fingers"]) for f in cell.drain_scene_frames()]
        return result, seen, after, np.asarray(cell.deposit_world), body, gaps


def test_the_jaws_hold_the_battery_by_friction_alone():
    result, seen, after, deposit, body, gaps = jaw_pick()
    assert result.ok, (result.reason, result.message)
    assert [s["name"] for s in result.segments][:5] == ["open", "approach", "descend",
                                                         "close", "lift"]
    assert sum(held == body for held, _ in seen) > 1000  # held for seconds on the way ...
    assert all(n == 0 for _, n in seen)  # ... and never by a constraint
    assert np.hypot(*(after - deposit)[:2]) < 0.05 and after[2] < 0.05  # in the tray
    # The scene frames carry the fingers for the 3D view: open 7.8 cm for the approach,
    # closed on the 7 cm battery (its collision margins hold them a few millimetres apart),
    # wide open again after the release.
    assert any(abs(g - 0.078) < 1e-3 for g in gaps) and any(0.07 < g < 0.076 for g in gaps)
    assert gaps[-1] == pytest.approx(0.08, abs=1e-3)
    model = RobotModel(load_template("panda_hand"))
    try:
        home = list(model.template.home)
        shut, wide = model.link_poses(home, [0.0, 0.0]), model.link_poses(home, [0.04, 0.04])
        assert np.linalg.norm(np.subtract(wide[9][0], shut[9][0])) == pytest.approx(0.04)
    finally:
        model.close()


def test_a_grip_too_weak_for_the_weight_lets_the_part_slip():
    # 1 N per finger at friction 1 holds 2 N: the 0.2 kg battery weighs 1.96 N.
    result, _, after, _, _, _ = jaw_pick(grip_force=1.0)
    assert not result.ok and result.reason == "dropped", result.message
    assert "slipped out of the jaws" in result.message
    assert after[2] > 0.05 and after[1] < 0.0  # back on the board, not in the tray



def test_jaws_closing_above_the_part_miss_it():
    result, _, after, _, _, _ = jaw_pick(tips_below_top=-0.02)  # fingertips 2 cm above its top
    assert not result.ok and result.reason == "grip_failed", result.message
    assert "closed on nothing" in result.message and after[1] < 0.0


def test_a_rebuilt_cell_closes_the_jaws_on_the_part_it_held_again():
    """A job resumed in a new cell (after a safety stop mid-carry) must not drop its part."""
    template = load_template("panda_hand")
    with SimCell(DEVICE, template, {}) as cell:
        cell.withhold(["lid"])
        motion, body = cell.motion, cell.scene.parts["battery"]
        pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=cell.cid)
        yaw = p.getEulerFromQuaternion(quat)[2]
        top = pos[2] + DEVICE.parts[2].size[2] / 2
        above = np.array([pos[0], pos[1], top + 0.17])
        motion.move_joint(motion._aligned_ik(above, np.array([-math.sin(yaw), math.cos(yaw),
                                                              0.0])), "approach")
        motion._open(0.078)
        motion.cartesian(np.array([pos[0], pos[1], top - 0.018]), "descend")
        assert motion._close() == body
        motion.cartesian(above, "lift")
        state = cell.snapshot()
    assert state["held"] == "battery" and 0.07 < state["jaw_width"] < 0.078
    with SimCell(DEVICE, template, {}) as rebuilt:
        rebuilt.withhold(["lid"])
        rebuilt.restore(state)
        for _ in range(240):  # a second of physics with the arm still
            rebuilt.motion.tick(rebuilt.arm.q())
        assert rebuilt.cup.slip() < 0.005 and rebuilt.cup.gripping(
            [rebuilt.scene.parts["battery"]]) is not None


def test_the_dry_run_picks_what_the_jaws_hold_and_names_what_they_cannot():
    check = check_picks(resolve(load_template("panda_hand")), DEVICE,
                        {"x": -0.1, "y": -0.1, "z": 0.0})
    assert check.ok, check.detail
    assert check.data["removed"] == ["battery"] and check.data["left_out"] == ["lid"]
    assert set(check.data["refused"]) == {"lid", "board"}
    assert "the jaws cannot hold the lid (too_wide: 12.0 cm across" in check.detail
