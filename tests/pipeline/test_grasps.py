"""The jaws' grasp candidates from believed parts (too_wide, too_flat, no_finger_clearance),
the tool the symbolic action module takes, and the rules on a tool the robot lacks."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from app.errors import BadInput
from app.llm.symbolic.action import generate_action
from app.pipeline import grasps
from app.pipeline.cell import BelievedSolid, CellInfo, JawInfo
from app.pipeline.rules import action_problem, grasp_problem
from app.pipeline.schemas import Action, Entity, Grasp

PANDA_HAND = JawInfo(stroke=0.08, finger_length=0.045, finger_width=0.021,
                     finger_thickness=0.026)
INFO = CellInfo(robot="panda_hand", robot_card="", primitives=["pick_and_place"],
                marker_dictionary="DICT_4X4_50", marker_id=0, marker_length=0.05,
                marker_to_base=(-0.4, -0.8, 0.05), deposit=(0.0, 0.6, 0.4), reach=0.855,
                table_z=0.0, tools=["parallel_jaw"], jaw=PANDA_HAND)


def solid(name: str, centre: tuple[float, float], size: tuple[float, float], bottom: float,
          top: float, yaw: float = 0.0) -> BelievedSolid:
    """A believed box, its longer side first as the belief gives it."""
    return BelievedSolid(name=name, centre=centre, half=(size[0] / 2, size[1] / 2), yaw=yaw,
                         bottom_m=bottom, top_m=top)


def scored(target: BelievedSolid, others: list[BelievedSolid],
           cloud: np.ndarray | None = None) -> list[grasps.GraspCandidate]:
    return grasps.candidates(target, grasps.obstacles(others, cloud, target), PANDA_HAND, INFO)


# The device as the camera believes it: the battery (11 x 7 x 3 cm) on the board (17 x 11).
BOARD = solid("the green board", (0.0, -0.5), (0.17, 0.11), 0.04, 0.052)
BATTERY = solid("the silver battery", (0.0, -0.5), (0.11, 0.07), 0.052, 0.082, yaw=0.3)


def test_the_battery_is_taken_across_its_narrow_side_and_never_its_long_one():
    found = scored(BATTERY, [BOARD])
    chosen = grasps.best(found)
    assert chosen is not None and chosen.axis == "narrow" and chosen.offset == 0.0
    assert chosen.width == pytest.approx(0.07)
    # The jaws close across the battery's short side: its axis turned a quarter from the long.
    assert math.cos(chosen.yaw - (0.3 + math.pi / 2)) == pytest.approx(1.0)
    # Down 60% of its height, well above the board it rests on.
    assert chosen.tips_m == pytest.approx(0.082 - 0.018)
    longs = [c for c in found if c.axis == "long"]
    assert longs and all(c.reason == "too_wide" for c in longs)
    assert "11.0 cm across the jaws; they open 8.0 cm" in longs[0].detail
    assert chosen.grasp(0.0) == Grasp(yaw=round(chosen.yaw, 4), width=0.07, z=0.064)


def test_a_tall_believed_part_is_held_near_its_top():
    # Two cells of one colour stacked wall on wall look like one 10 cm part from above: the
    # fingertips go 2.5 cm down, not 6, so they hold the upper cell and not the lower too.
    wide = JawInfo(stroke=0.14, finger_length=0.10, finger_width=0.04, finger_thickness=0.015)
    stack = solid("the green cell", (0.0, -0.5), (0.20, 0.12), 0.06, 0.16)
    chosen = grasps.best(grasps.candidates(stack, grasps.obstacles([], None, stack), wide,
                                           dataclasses.replace(INFO, jaw=wide)))
    assert chosen is not None and chosen.tips_m == pytest.approx(0.16 - grasps.GRIP_DEPTH_M)


def test_a_lid_too_wide_or_too_flat_is_refused_with_why():
    lid = solid("the orange lid", (0.0, -0.5), (0.18, 0.12), 0.082, 0.094)
    found = scored(lid, [BATTERY])
    assert grasps.best(found) is None and {c.reason for c in found} == {"too_wide"}
    assert grasps.refusal(found).startswith("too_wide (narrow side: 12.0 cm across")
    strip = solid("the blue strip", (0.0, -0.5), (0.12, 0.05), 0.06, 0.072)
    assert {c.reason for c in scored(strip, [])} == {"too_flat", "too_wide"}
    assert grasps.best(scored(strip, [])) is None


def test_a_neighbour_packed_beside_the_part_leaves_no_room_for_the_fingers():
    cell = solid("the green cell", (0.0, -0.5), (0.10, 0.06), 0.06, 0.11)
    # Neighbours 1 cm off both long sides, as tall: a finger needs 2.6 cm there.
    left = solid("the green cell", (0.0, -0.44), (0.10, 0.04), 0.06, 0.11)
    right = solid("the green cell", (0.0, -0.56), (0.10, 0.04), 0.06, 0.11)
    found = scored(cell, [left, right])
    assert grasps.best(found) is None
    narrow = [c for c in found if c.axis == "narrow"]
    assert narrow and all(c.reason == "no_finger_clearance" for c in narrow)
    assert "the green cell" in narrow[0].detail
    # With the neighbours lower than the part's top by more than a finger's hold, the fingers
    # come down on them no deeper than they allow.
    low = [solid(s.name, s.centre, (0.10, 0.04), 0.06, 0.08) for s in (left, right)]
    chosen = grasps.best(scored(cell, low))
    assert chosen is not None and chosen.tips_m == pytest.approx(0.08 + 0.005)


def test_the_depth_image_beside_the_part_counts_too():
    # A wall the belief does not know (a case's, no plan colour), 12 cm high, 2 cm off.
    wall = np.array([[x, -0.5 + 0.055, 0.12] for x in np.linspace(-0.05, 0.05, 21)])
    found = scored(BATTERY, [BOARD], wall)
    narrow = [c for c in found if c.axis == "narrow"]
    assert all(c.reason == "no_finger_clearance" for c in narrow)
    assert "the depth image" in narrow[0].detail
    # The battery's own sides seen by the camera are not obstacles.
    sides = np.array([[x, -0.5 + 0.034, 0.07] for x in np.linspace(-0.05, 0.05, 21)])
    assert grasps.best(scored(BATTERY, [BOARD], sides)) is not None


def test_the_symbolic_action_takes_the_jaws_with_a_grasp_else_the_cup():
    entity = {"name": "battery", "color": "silver"}
    grasp = {"yaw": 1.87, "width": 0.07, "z": 0.064}
    jaws = generate_action(entity, (0.0, -0.5, 0.082), (0.0, 0.6, 0.4), 0.05,
                           ["pick_and_place"], ["parallel_jaw"], grasp)
    assert jaws["tool"] == "parallel_jaw" and jaws["grasp"] == grasp
    cup = generate_action(entity, (0.0, -0.5, 0.082), (0.0, 0.6, 0.4), 0.05,
                          ["pick_and_place"], ["parallel_jaw", "suction"], None)
    assert cup["tool"] == "suction" and cup["grasp"] is None
    with pytest.raises(BadInput, match="no tool of the robot"):
        generate_action(entity, (0.0, -0.5, 0.082), (0.0, 0.6, 0.4), 0.05,
                        ["pick_and_place"], ["parallel_jaw"], None)


def test_the_rules_refuse_a_tool_the_robot_lacks_and_a_grasp_past_the_stroke():
    entity = Entity(name="battery", color="silver")
    point = (0.0, -0.5, 0.082)
    action = Action(type="pick_and_place", object_id="battery", move_from=(0.0, -0.5, 0.132),
                    move_to=(0.0, 0.6, 0.4), description="", tool="parallel_jaw",
                    grasp=Grasp(yaw=0.0, width=0.07, z=0.064))
    assert action_problem(action, entity, point, INFO) is None
    cup = action.model_copy(update={"tool": "suction", "grasp": None})
    assert "panda_hand wears no suction" in action_problem(cup, entity, point, INFO)
    cup_only = CellInfo(**{**INFO.__dict__, "tools": ["suction"], "jaw": None})
    assert "wears no parallel_jaw" in action_problem(action, entity, point, cup_only)
    assert action_problem(cup, entity, point, cup_only) is None
    wide = action.model_copy(update={"grasp": Grasp(yaw=0.0, width=0.11, z=0.064)})
    assert action_problem(wide, entity, point, INFO).startswith("too_wide")
    bare = action.model_copy(update={"grasp": None})
    assert "needs its grasp" in action_problem(bare, entity, point, INFO)


def test_a_jaw_action_keeps_to_the_grasp_it_was_given():
    action = Action(type="pick_and_place", object_id="battery", move_from=(0.0, -0.5, 0.132),
                    move_to=(0.0, 0.6, 0.4), description="", tool="parallel_jaw",
                    grasp=Grasp(yaw=1.87, width=0.07, z=0.064))
    offered = Grasp(yaw=1.87 - math.pi, width=0.07, z=0.064)  # the other sense: the same
    assert grasp_problem(action, offered) is None
    turned = action.model_copy(update={"grasp": Grasp(yaw=0.3, width=0.07, z=0.064)})
    assert "not the scored grasp's" in grasp_problem(turned, offered)
    narrow = action.model_copy(update={"grasp": Grasp(yaw=1.87, width=0.05, z=0.064)})
    assert "narrower than the part's believed" in grasp_problem(narrow, offered)
    low = action.model_copy(update={"grasp": Grasp(yaw=1.87, width=0.07, z=0.03)})
    assert "not the scored grasp's 0.064" in grasp_problem(low, offered)
