"""The deposit check's advice when no deposit is found (app/sim/validate_picks.py): the
held part touching the arm, when that is what ruled most points out, is named as the cause."""

from __future__ import annotations

from app.sim.validate_picks import _held_hint

PART = (0.31, 0.25, 0.04)


def test_the_held_part_is_named_when_it_ruled_out_most_points():
    refused = ["the held part touches the arm (link 'forearm')"] * 5 + [
        "the held part touches the arm (link 'wrist')", "the arm: link 'elbow' is 1 cm from x"]
    hint = _held_hint(refused, PART)
    assert hint is not None and "at 6 of the 7 points" in hint
    assert "link 'forearm'" in hint and "a longer cup (tool.length)" in hint
    assert "0.31 x 0.25 m part" in hint


def test_no_held_part_hint_when_the_arm_itself_was_in_the_way():
    refused = ["the arm: link 'elbow' is 1 cm from x"] * 3 + [
        "the held part touches the arm (link 'forearm')"]
    assert _held_hint(refused, PART) is None
    assert _held_hint([], PART) is None
