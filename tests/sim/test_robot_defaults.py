"""What a template may leave to the URDF (app/sim/robot_defaults.py): the arm joints, the
reach and the card; and what a robot that stands taller than an arm needs: a held joint
between the base and the tool that IK leaves alone, a pedestal that may stand in the table,
and points beyond the arm's span not tried.

The robot is the UR10 of robot_templates/urdf/ on a lifting stand (a prismatic joint under its
base, held still) with a pedestal reaching down through the table top, written by the test."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest
from ur10_variant import ur10_variant

from app.sim.arm import DOWN, Arm
from app.sim.cell import SimCell
from app.sim.products import SB
from app.sim.robot_urdf import derived, resolve
from app.sim.validate_robot import check_home, check_reach, moved_links
from app.sim.workspace import reached

UR_JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
             "wrist_2_joint", "wrist_3_joint"]
BOX_INERTIA = '<inertial><mass value="5"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ' \
              'ixz="0" iyz="0"/></inertial>'
STAND = f"""
  <link name="stand">{BOX_INERTIA}</link>
  <joint name="lift" type="prismatic">
    <parent link="stand"/><child link="base_link"/><origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="0.3" effort="500" velocity="0.1"/>
  </joint>"""
# Written after the arm, so pybullet numbers the pedestal after the arm's links.
PEDESTAL = f"""
  <joint name="pedestal_joint" type="fixed">
    <parent link="stand"/><child link="pedestal"/><origin xyz="0 0 -0.25"/>
  </joint>
  <link name="pedestal">{BOX_INERTIA}
    <visual><geometry><box size="0.2 0.2 0.5"/></geometry></visual>
    <collision><geometry><box size="0.2 0.2 0.5"/></geometry></collision>
  </link>"""
TEMPLATE = """
name: ur10_stand
urdf: ur10_stand.urdf
base_pose: {xyz: [0.0, 0.1, 0.2], rpy: [0.0, 0.0, 0.0]}   # the stand's top 20 cm up
fixed_joints: {lift: 0.0}
tool_link: tool0
home: [0.0, -1.571, 1.571, -1.571, -1.571, 0.0]
"""


@pytest.fixture(scope="module")
def stand(tmp_path_factory):
    """The UR10 on its stand, from a library of its own; arm joints, reach, card left out."""
    return ur10_variant(tmp_path_factory.mktemp("robots"), "ur10_stand", TEMPLATE, head=STAND,
                        tail=PEDESTAL)


def test_the_arm_joints_reach_and_card_come_from_the_urdf(stand):
    assert stand.arm_joints is None and stand.reach is None and stand.card is None
    resolved = resolve(stand)
    found = derived(resolved)
    # The chain from the stand to tool0, less the lift the template holds.
    assert found["arm_joints"] == UR_JOINTS
    assert "tool0" in found["arm_joints_from"]
    # The UR10 reaches about 1.3 m; its base sits 0.13 m below the shoulder.
    assert 1.2 < resolved.reach < 1.6 and found["reach"]["value"] == resolved.reach

    assert "6-joint arm" in resolved.card and f"{resolved.reach:g} m reach" in resolved.card
    assert resolved.primitives == ["pick_and_place", "drag"]
    with SimCell(SB, stand, {}) as cell:
        check = check_reach(cell)
    assert check.ok, check.detail


def test_ik_leaves_a_held_joint_between_base_and_tool_where_it_is(stand):
    cid = p.connect(p.DIRECT)
    try:
        arm = Arm(cid, resolve(stand))
        lift = next(j for j in range(arm.num_links)
                    if p.getJointInfo(arm.body, j, physicsClientId=cid)[1] == b"lift")
        target = np.array([0.3, -0.5, 0.35])
        q, err = arm.ik(target, DOWN)
        assert err < 0.005
        arm.set(q)
        # The arm's joints alone put the tip there: IK did not count on the lift moving.
        assert np.linalg.norm(arm.tool_point() - target) < 0.005
        assert p.getJointState(arm.body, lift, physicsClientId=cid)[0] == pytest.approx(0.0)
        # The span: the UR10's links add up to 1.8 m from its shoulder (its tip samples
        # reach 1.2 m or more); a point 2 m off is out of reach whatever the posture, not tried.
        assert resolve(stand).reach - 0.2 < arm.span < 1.9
        far = np.asarray(stand.base_pose.xyz) + np.array([0.0, -2.0, 0.0])
        assert arm.beyond_span(far) and not arm.beyond_span(target)
        assert reached(arm, far, None) is None
    finally:
        p.disconnect(cid)


def test_a_pedestal_no_arm_joint_moves_may_stand_in_the_table(stand):
    with SimCell(SB, stand, {}) as cell:
        names = cell.checker.links
        pedestal = next(k for k, n in names.items() if n == "pedestal")
        assert pedestal in cell.checker.table_ok  # it reaches down through the table top
        assert pedestal not in moved_links(cell.arm)
        # Numbered after the arm's first joint: counting links by index would call it the arm.
        assert pedestal > cell.arm.joints[0]
        check = check_home(cell)
    assert check.ok, check.detail
