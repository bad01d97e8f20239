"""Symbolic entity extraction (module 4) and action generation (module 7)."""

from __future__ import annotations

import pytest

from app.errors import BadInput
from app.llm.symbolic.action import generate_action
from app.llm.symbolic.entity import extract_entity
from app.pipeline.schemas import Action, Entity


@pytest.mark.parametrize(("step", "name", "color", "type_", "action"), [
    ("Remove the blue lid", "lid", "blue", "lid", "remove"),
    ("Lift the green battery cell off the case", "cell", "green", "cell", "lift"),
    ("Take out the 2nd cell", "cell", None, "cell", "take"),
    ("unscrew the red bolt", "bolt", "red", "fastener", "unscrew"),
    ("LIFT OFF THE BLUE COVER!!!", "cover", "blue", "lid", "lift"),
    ("Step 3: Carefully pull the Grey housing away.", "housing", "gray", "case", "pull"),
    ("2. Remove the 4 red screws from the lid", "screw", "red", "fastener", "remove"),
    ("Remove the lid (blue) from the top of the gray case", "lid", "blue", "lid", "remove"),
    ("Slide the black circuit board out of the case.", "board", "black", "board", "slide"),
    ("Remove the light grey battery module", "module", "silver", "cell", "remove"),
    ("Detach the batteries", "battery", None, "cell", "detach"),
    ("Remove the top-left cell, then the lid", "cell", None, "cell", "remove"),
    ("Unhook the silver battery", "battery", "silver", "cell", "unhook"),
    ("Push the violet block toward the deposit", "block", "purple", "block", "push"),
])
def test_extract_entity(step: str, name: str, color: str | None, type_: str, action: str) -> None:
    out = Entity(**extract_entity(step))
    assert (out.name, out.color, out.type, out.action) == (name, color, type_, action)


@pytest.mark.parametrize("step", ["Remove it", "", "   ", "Lift the", "Take them out."])
def test_extract_entity_without_an_object_is_bad_input(step: str) -> None:
    with pytest.raises(BadInput):
        extract_entity(step)


def test_pick_and_place_action_lifts_from_above_the_part() -> None:
    entity = extract_entity("Remove the blue lid")
    out = generate_action(entity, (0.41, -0.02, 0.125), (0.0, 0.7, 0.5), 0.05,
                          ["pick_and_place", "drag"])
    act = Action(**out)
    assert act.type == "pick_and_place" and act.object_id == "lid"
    assert act.move_from == pytest.approx((0.41, -0.02, 0.175))
    assert act.move_to == (0.0, 0.7, 0.5)
    assert "blue lid" in act.description and "0.700" in act.description


def test_drag_only_when_asked_and_available() -> None:
    entity = extract_entity("Slide the green cell off the case")
    assert generate_action(entity, (0.3, 0.0, 0.1), (0.0, 0.7, 0.5), 0.02,
                           ["pick_and_place", "drag"])["type"] == "drag"
    assert generate_action(entity, (0.3, 0.0, 0.1), (0.0, 0.7, 0.5), 0.02,
                           ["pick_and_place"])["type"] == "pick_and_place"
    lift = extract_entity("Lift the green cell")
    assert generate_action(lift, (0.3, 0.0, 0.1), (0.0, 0.7, 0.5), 0.02,
                           ["pick_and_place", "drag"])["type"] == "pick_and_place"


def test_no_usable_primitive_is_bad_input() -> None:
    with pytest.raises(BadInput):
        generate_action({"name": "lid"}, (0.3, 0.0, 0.1), (0.0, 0.7, 0.5), 0.05, ["screw"])


def test_a_missing_part_is_recognised_however_the_model_names_it():
    """The matching prompt describes the part ('the blue lid'); a model may echo that."""
    from app.pipeline.modules import _names_part
    from app.pipeline.schemas import Entity

    lid = Entity(name="lid", color="blue", type="lid")
    for said in (["lid"], ["the blue lid"], ["Blue  lid"], ["cell", "The Blue Lid"]):
        assert _names_part(said, lid), said
    assert not _names_part(["cell", "the green cell"], lid)
