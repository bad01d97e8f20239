"""The deposit check's advice when no deposit is found (app/sim/validate_advice.py): the
held part touching the arm, or two of the robot's own links overlapping, when that is what
ruled most points out, is named as the cause."""

from __future__ import annotations

from app.sim.validate_advice import deposit_hint

PART = (0.31, 0.25, 0.04)


def test_the_held_part_is_named_when_it_ruled_out_most_points():
    refused = ["the held part touches the arm (link 'forearm')"] * 5 + [
        "the held part touches the arm (link 'wrist')", "the arm: link 'elbow' is 1 cm from x"]
    hint = deposit_hint(refused, PART)
    assert hint is not None and "at 6 of the 7 points" in hint
    assert "link 'forearm'" in hint and "a longer cup (tool.length)" in hint
    assert "0.31 x 0.25 m part" in hint


def test_two_of_the_robots_own_links_are_named_with_the_srdf_and_the_pair_to_allow():
    refused = ["the arm: link 'torso' is 11.3 cm into link 'shoulder_lift'"] * 3 + [
        "the arm: link 'elbow' is 0.2 cm from link 'torso'",
        "the held part touches the arm (link 'forearm')"]
    hint = deposit_hint(refused, PART)
    assert hint is not None and "at 4 of the 5 points" in hint
    assert "'torso' and 'shoulder_lift'" in hint and "srdf:" in hint
    assert "allowed_contacts: [[torso, shoulder_lift]]" in hint


def test_no_hint_when_no_one_cause_ruled_out_most_points():
    refused = ["the arm: link 'elbow' is 1 cm into the deposit tray"] * 3 + [
        "the held part touches the arm (link 'forearm')"]
    assert deposit_hint(refused, PART) is None
    assert deposit_hint([], PART) is None


def test_a_direction_the_cup_does_not_reach_is_given_up(monkeypatch):
    """Each point the cup misses costs a full IK search: after DEPOSIT_MISSES in a row the
    search turns to the next direction, so an arm that reaches nowhere is told so in at most
    five runs of misses, not after every candidate; a point reached is found as before."""
    import math

    from app.sim import cell_suggestions
    from app.sim.cell import SimCell
    from app.sim.products import SB
    from app.sim.robot import load_template
    from app.sim.workspace import tool_down_workspace

    with SimCell(SB, load_template("ur10"), {}) as cell:
        workspace = tool_down_workspace(cell)
        largest = (0.2, 0.12, 0.06)
        tried = []
        monkeypatch.setattr(cell_suggestions, "reached",
                            lambda arm, world, seed: tried.append(world) or None)
        assert cell_suggestions.suggest_deposit(cell, workspace, largest) is None
        azimuth = math.radians(workspace["azimuth_deg"])
        every = sum(len(list(cell_suggestions._deposit_points(cell, workspace, largest,
                                                              azimuth + turn)))
                    for turn in cell_suggestions.DEPOSIT_TURNS)  # what the search tried before
        assert len(tried) <= 5 * cell_suggestions.DEPOSIT_MISSES < every
        monkeypatch.undo()
        found = cell_suggestions.suggest_deposit(cell, workspace, largest)
        assert found is not None and len(found["deposit"]) == 3


def test_each_deposit_is_checked_with_the_tray_around_it():
    """The arm at a deposit candidate is checked against the tray's walls laid around that
    candidate (a pedestal's foot under the table's edge can touch them), and the tray is
    back where the cell laid it after the search."""
    import numpy as np
    import pybullet as p

    from app.sim import cell_suggestions
    from app.sim.cell import SimCell
    from app.sim.products import SB
    from app.sim.robot import load_template
    from app.sim.workspace import tool_down_workspace

    with SimCell(SB, load_template("ur10"), {}) as cell:
        tray = cell.scene.tray
        laid = p.getBasePositionAndOrientation(tray, physicsClientId=cell.cid)[0]
        seen = []
        real = cell.checker.first_contact

        def looking(q):
            seen.append((tray in cell.checker.obstacles,
                         p.getBasePositionAndOrientation(tray, physicsClientId=cell.cid)[0]))
            return real(q)
        cell.checker.first_contact = looking
        found = cell_suggestions.suggest_deposit(cell, tool_down_workspace(cell),
                                                 (0.2, 0.12, 0.06))
        assert found is not None and seen and all(inside for inside, _ in seen)
        assert np.allclose(seen[-1][1][:2], found["world"][:2], atol=1e-3)
        back = p.getBasePositionAndOrientation(tray, physicsClientId=cell.cid)[0]
        assert np.allclose(back, laid)
