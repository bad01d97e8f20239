"""The private rehearsal world (app/sim/rehearsal.py): believed boxes and the panda's reach,
with each way a rehearsed pick-and-place can fail, on boxes made up for the test."""

from __future__ import annotations

import math

import pytest

from app.pipeline.belief import Box
from app.pipeline.cell import BelievedSolid
from app.pipeline.schemas import Action
from app.sim.rehearsal import RehearsalWorld
from app.sim.robot import load_template
from app.sim.world import DEPOSIT_WORLD

CASE_TOP, CELL_TOP = 0.06, 0.11


@pytest.fixture(scope="module")
def world():
    template = load_template("panda")
    made = RehearsalWorld(template, DEPOSIT_WORLD)
    yield made, tuple(float(v) for v in template.to_base(DEPOSIT_WORLD))
    made.close()


def solid(name: str, centre: tuple[float, float], half: tuple[float, float], bottom: float,
          top: float, yaw: float = 0.0) -> BelievedSolid:
    return BelievedSolid(name=name, centre=centre, half=half, yaw=yaw, bottom_m=bottom,
                         top_m=top)


def pick(at: tuple[float, float], top: float, to: tuple[float, float, float]) -> Action:
    return Action(type="pick_and_place", object_id="cell", move_from=(*at, top + 0.1),
                  move_to=to, description="test")


CASE = solid("the gray case", (0.0, -0.5), (0.15, 0.12), 0.0, CASE_TOP)
CELL = solid("the green cell", (0.0, -0.5), (0.05, 0.04), CASE_TOP, CELL_TOP)


def test_a_clear_pick_comes_free_and_falls_into_the_tray(world):
    rehearser, deposit = world
    prediction = rehearser.rehearse(pick((0.0, -0.5), CELL_TOP, deposit), [CASE, CELL], 1)
    assert prediction.ok, prediction.message
    assert "falls into the tray" in prediction.message
    assert prediction.seconds < 2.0


def test_a_part_resting_on_one_end_is_lifted_with_it(world):
    rehearser, deposit = world
    over = solid("the blue lid", (0.05, -0.5), (0.04, 0.06), CELL_TOP, CELL_TOP + 0.015)
    prediction = rehearser.rehearse(pick((-0.03, -0.5), CELL_TOP, deposit),
                                    [CASE, CELL, over], 1)
    assert (prediction.ok, prediction.reason, prediction.segment) == (
        False, "lifts_another", "lift")
    assert "the believed blue lid" in prediction.message


def test_a_tall_neighbour_beside_the_grip_is_hit_on_the_way_down(world):
    rehearser, deposit = world
    # Its edge 1 cm from the grip point: the cup (1.5 cm radius) comes down into it.
    tall = solid("the green cell", (0.005, -0.5), (0.015, 0.04), CASE_TOP, 0.3)
    cell = solid("the green cell", (0.06, -0.5), (0.04, 0.04), CASE_TOP, CELL_TOP)
    prediction = rehearser.rehearse(pick((0.03, -0.5), CELL_TOP, deposit),
                                    [CASE, tall, cell], 2)
    assert (prediction.ok, prediction.reason, prediction.segment) == (
        False, "collision", "descend")
    assert "vacuum cup" in prediction.message or "link" in prediction.message


def test_a_part_out_of_reach_is_unreachable(world):
    rehearser, deposit = world
    far = solid("the green cell", (1.6, 0.0), (0.05, 0.04), 0.0, 0.05)
    prediction = rehearser.rehearse(pick((1.6, 0.0), 0.05, deposit), [far], 0)
    assert (prediction.ok, prediction.reason) == (False, "unreachable")
    assert "reach" in prediction.message


def test_a_release_beside_the_tray_lands_off_the_deposit(world):
    rehearser, deposit = world
    beside = (deposit[0] + 0.3, deposit[1], deposit[2])
    prediction = rehearser.rehearse(pick((0.0, -0.5), CELL_TOP, beside), [CASE, CELL], 1)
    assert (prediction.ok, prediction.reason, prediction.segment) == (
        False, "off_deposit", "release")
    assert "outside the tray" in prediction.message


def test_a_turned_footprint_is_met_only_where_it_lies():
    turned = Box(color="green", names=["cell"], lo=(-0.1, -0.1), hi=(0.1, 0.1), top_m=0.1,
                 pixels=100, turned=((0.0, 0.0), (0.1, 0.02), math.pi / 4))
    assert turned.covers((0.05, 0.05)) and not turned.covers((0.05, -0.05))
    assert turned.holds((0.05, -0.05))  # the axis-aligned rectangle holds both


def test_a_believed_part_the_arm_at_home_stands_in_is_the_robot_itself(world):
    rehearser, deposit = world
    base = solid("the gray case", (0.0, 0.0), (0.06, 0.06), 0.0, 0.2)  # the camera saw link 0
    prediction = rehearser.rehearse(pick((0.0, -0.5), CELL_TOP, deposit), [CASE, CELL, base], 1)
    assert prediction.ok, prediction.message
    assert prediction.left_out == ["the gray case"]


def test_a_lid_over_a_hidden_stack_lifts_clear_of_the_case_rim_beside_it(world):
    """FB with its lid skirted, raised 20 cm: the camera sees no cell, so the lid is believed
    to stand on the table, and the case only as its front rim, whose believed strip overlaps
    the lid's footprint by 1.6 cm. Neither the rim nor the lid's column is a collision."""
    rehearser, deposit = world
    lid = solid("the blue lid", (0.0, -0.607), (0.149, 0.124), 0.0, 0.325)
    rim = solid("the gray case", (0.0, -0.7295), (0.165, 0.011), 0.0, 0.26)
    prediction = rehearser.rehearse(pick((0.0, -0.601), 0.325, deposit), [lid, rim], 0)
    assert prediction.ok, prediction.message


def test_a_wide_lid_finds_a_release_pose_clear_of_the_arms_own_links():
    """The KUKA iiwa's first release pose for a 30 x 24 cm lid puts the lid 1.1 cm into its
    link 5 (a held-out randomised cell); the rehearsal, like the cell, tries the next pose."""
    template = load_template("kuka_iiwa")
    rehearser = RehearsalWorld(template, DEPOSIT_WORLD)
    try:
        deposit = tuple(float(v) for v in template.to_base(DEPOSIT_WORLD))
        lid = solid("the blue lid", (0.0315, -0.4908), (0.1473, 0.1208), 0.2012, 0.2401,
                    yaw=2.9696)
        case = solid("the gray case", (0.0265, -0.5643), (0.175, 0.0785), 0.1153, 0.1751,
                     yaw=3.0806)
        prediction = rehearser.rehearse(pick((0.0308, -0.4854), 0.2401, deposit), [lid, case],
                                        0)
    finally:
        rehearser.close()
    assert prediction.ok, prediction.message


def test_the_jaws_are_rehearsed_along_their_grasp_with_the_cup_beside_them():
    from app.pipeline.schemas import Grasp

    template = load_template("ur10_changer")  # the cup and the jaws: both rehearsed
    made = RehearsalWorld(template, DEPOSIT_WORLD)
    try:
        deposit = tuple(float(v) for v in template.to_base(DEPOSIT_WORLD))
        case = solid("the gray case", (0.0, -0.6), (0.15, 0.11), 0.0, CASE_TOP)
        cell = solid("the green cell", (0.0, -0.6), (0.06, 0.08), CASE_TOP, CELL_TOP)

        def jaws(at_x: float) -> Action:  # across the cell's 12 cm side, 2.5 cm down
            return Action(type="pick_and_place", object_id="cell",
                          move_from=(at_x, -0.6, CELL_TOP + 0.02), move_to=deposit,
                          description="test", tool="parallel_jaw",
                          grasp=Grasp(yaw=0.0, width=0.12, z=CELL_TOP - 0.025))

        clear = made.rehearse(jaws(0.0), [case, cell], 1)
        assert clear.ok, clear.message
        # A neighbour 5 mm from the cell's side, where a finger comes down.
        packed = solid("the green cell", (0.125, -0.6), (0.06, 0.08), CASE_TOP, CELL_TOP)
        blocked = made.rehearse(jaws(0.0), [case, cell, packed], 1)
        assert (blocked.ok, blocked.reason, blocked.segment) == (False, "collision", "descend")
        assert "the believed green cell" in blocked.message
        # Something resting on the cell comes up with it.
        lid = solid("the blue lid", (0.0, -0.6), (0.03, 0.03), CELL_TOP, CELL_TOP + 0.015)
        lifted = made.rehearse(jaws(0.0), [case, cell, lid], 1)
        assert (lifted.ok, lifted.reason) == (False, "lifts_another")
        # The cup's rehearsal is the cup's, in the same world.
        cup = made.rehearse(pick((0.0, -0.6), CELL_TOP, deposit), [case, cell], 1)
        assert cup.ok, cup.message
    finally:
        made.close()
