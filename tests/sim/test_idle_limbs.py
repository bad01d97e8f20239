"""Limbs the job does not use (app/sim/idle_limbs.py), and the standing part's rules a robot
beside the table needs: a second arm stretched out at zero is held tucked, clear of the rest
of the robot; a small limb is left where it is; a link that only turns about a vertical axis
keeps its height; a box under the table top is not beside the product.

The robot is the UR10 of robot_templates/urdf/ with a spare three-joint arm on a bracket
beside it, written by the test; at zero the spare arm reaches 0.6 m out along x (1.0 m from
the base's axis)."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest
from ur10_variant import ur10_variant

from app.sim.cell import SimCell
from app.sim.idle_limbs import idle_limbs
from app.sim.products import SB
from app.sim.reach_checks import beside_product
from app.sim.robot_urdf import derived, resolve
from app.sim.urdf_model import urdf_info
from app.sim.validate_robot import check_home, moved_links

INERTIA = '<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ' \
          'ixz="0" iyz="0"/></inertial>'


def _box(name: str, size: str, xyz: str) -> str:
    shape = f'<origin xyz="{xyz}"/><geometry><box size="{size}"/></geometry>'
    return (f'<link name="{name}">{INERTIA}<visual>{shape}</visual>'
            f'<collision>{shape}</collision></link>')


def _joint(name: str, kind: str, parent: str, child: str, xyz: str, axis: str) -> str:
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz}"/><axis xyz="{axis}"/>'
            '<limit lower="-2.8" upper="2.8" effort="50" velocity="1"/></joint>')


# A bracket 0.35 m to the side of the UR10's base (world +x), a spare arm on it reaching on
# along x at zero, and a small sensor head on the bracket that never reaches past it.
SPARE = "".join([
    _box("bracket", "0.1 0.1 0.2", "0 0 0.1"),
    '<joint name="bracket_joint" type="fixed"><parent link="base_link"/>'
    '<child link="bracket"/><origin xyz="0.35 0 0"/></joint>',
    _box("spare_1", "0.3 0.05 0.05", "0.15 0 0"),
    _joint("spare_pan", "revolute", "bracket", "spare_1", "0 0 0.25", "0 0 1"),
    _box("spare_2", "0.3 0.05 0.05", "0.15 0 0"),
    _joint("spare_lift", "revolute", "spare_1", "spare_2", "0.3 0 0", "0 1 0"),
    _box("spare_3", "0.05 0.05 0.05", "0.025 0 0"),
    _joint("spare_wrist", "revolute", "spare_2", "spare_3", "0.3 0 0", "0 1 0"),
    _box("sensor", "0.04 0.04 0.04", "0 0 0.02"),
    _joint("sensor_pan", "revolute", "bracket", "sensor", "0 0 0.2", "0 0 1"),
])
TEMPLATE = """
name: ur10_spare
urdf: ur10_spare.urdf
base_pose: {xyz: [0.0, 0.1, 0.0], rpy: [0.0, 0.0, 0.0]}
tool_link: tool0
home: [0.0, -1.571, 1.571, -1.571, -1.571, 0.0]
"""


@pytest.fixture(scope="module")
def spare(tmp_path_factory):
    """The UR10 with its spare arm, from a library of its own."""
    return ur10_variant(tmp_path_factory.mktemp("robots"), "ur10_spare", TEMPLATE, tail=SPARE)


def _joint_names(resolved) -> dict[int, str]:
    info = urdf_info(resolved.urdf_path())
    return {j.index: j.name for j in info.joints}


def test_the_spare_arm_is_one_limb_and_the_sensor_another(spare):
    resolved = resolve(spare)
    info = urdf_info(resolved.urdf_path())
    limbs = idle_limbs(info, resolved.arm_joints, {}, {}, resolved.tool_link)
    names = [[info.joints[j].name for j in limb] for limb in limbs]
    assert sorted(names) == [["sensor_pan"], ["spare_pan", "spare_lift", "spare_wrist"]]


def test_a_stretched_out_limb_is_held_tucked_and_a_small_one_left(spare):
    resolved = resolve(spare)
    found = derived(resolved)["idle_limbs"]
    held = {_joint_names(resolved)[j]: q for j, q in resolved.fixed_joints.items()}
    # The spare arm's three joints are held where the tuck put them; the sensor is not held.
    assert set(found["value"]) == {"spare_pan", "spare_lift", "spare_wrist"}
    assert held == found["value"]
    assert "reached 1.00 m" in found["from"] and "held tucked, " in found["from"]
    tucked = float(found["from"].split("held tucked, ", 1)[1].split(" m")[0])
    assert tucked < 0.6
    with SimCell(SB, spare, {}) as cell:
        # The arm holds the tuck: the spare arm's links stand within that radius of the base.
        body, cid = cell.arm.body, cell.cid
        base = np.asarray(spare.base_pose.xyz)
        spare_links = [k for k, n in cell.checker.links.items() if n.startswith("spare_")]
        for k in spare_links:
            lo, hi = p.getAABB(body, k, physicsClientId=cid)
            assert max(math.hypot(x - base[0], y - base[1]) for x in (lo[0], hi[0])
                       for y in (lo[1], hi[1])) <= tucked + 0.01  # as rounded
            assert lo[2] > 0.0  # above the table top
        # And home is clear with the tuck: no spare link touches the UR10 or the table (its
        # first link may rest by the bracket and the sensor it shares, as it does at zero).
        check = check_home(cell)
        assert check.ok, check.detail
        own = {"bracket", "sensor", "spare_1", "spare_2", "spare_3"}
        pairs = [{cell.checker.links[a], cell.checker.links[b]}
                 for a, b in cell.checker.touching_at_home]
        assert not [pair for pair in pairs if len(pair & own) == 1], pairs


def test_a_template_that_holds_the_limb_itself_is_left_as_written(spare):
    own = spare.model_copy(update={"fixed_joints": {"spare_pan": 1.2, "spare_lift": 0.0,
                                                    "spare_wrist": 0.0}})
    resolved = resolve(own)
    assert "idle_limbs" not in derived(resolved)
    held = {_joint_names(resolved)[j]: q for j, q in resolved.fixed_joints.items()}
    assert held == {"spare_pan": 1.2, "spare_lift": 0.0, "spare_wrist": 0.0}


def test_a_link_that_only_turns_about_a_vertical_axis_keeps_its_height(spare):
    with SimCell(SB, spare, {}) as cell:
        names = {n: k for k, n in cell.checker.links.items()}
        moved = moved_links(cell.arm)
    # The UR10's shoulder turns about its vertical pan axis: it never comes down on the table.
    assert names["shoulder_link"] not in moved
    assert names["upper_arm_link"] in moved and names["wrist_3_link"] in moved


def test_a_box_under_the_table_top_is_not_beside_the_product():
    top = 0.2  # the product's top, world frame (the table top at z = 0)
    assert beside_product((0, 0, -0.7), (0, 0, 0.1), top)  # a torso through the table top
    assert not beside_product((0, 0, -0.7), (0, 0, -0.04), top)  # a base under the table
    assert not beside_product((0, 0, 0.25), (0, 0, 0.9), top)  # a head above the product
