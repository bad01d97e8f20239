"""The tool changer: the cup and a gripper of its own swapped at a stand, a part carried by the
swapped-in jaws' friction, the change planned and timed in a job, and the belief that keeps
parts of one colour apart that the camera sees joined."""

from __future__ import annotations

import math
import tempfile

import numpy as np
import pybullet as p
from support import on_part

from app.bench.inprocess import run_one
from app.config import Settings
from app.llm.registry import build_registry
from app.pipeline.belief import boxes_in
from app.pipeline.grasps import GRIP_DEPTH_M
from app.pipeline.schemas import Action, Grasp
from app.pipeline.sensing import prepare
from app.sim.cell import SimCell
from app.sim.products import FB, SB
from app.sim.robot import load_template
from app.sim.tool_changer import ToolRack, change_tool
from app.store import queries as q
from app.store.db import open_database


def test_the_changer_swaps_the_tools_at_the_stand_and_the_jaws_hold_by_friction():
    with SimCell(SB, load_template("ur10_changer"), {}) as cell:
        rack = cell.cup
        assert isinstance(rack, ToolRack) and rack.worn_kind == "suction"
        assert cell.describe().tools == ["suction", "parallel_jaw"]
        jaws = rack.tools["parallel_jaw"].body
        assert jaws in cell.scene.fixtures and rack.stand in cell.scene.fixtures
        cell.withhold(["lid"])
        change = change_tool(cell.motion, rack, "parallel_jaw")
        assert change["from"] == "suction" and change["to"] == "parallel_jaw"
        assert 3.0 < change["seconds"] < 30.0  # two planned trips to the stand, docked each
        names = [s["name"] for s in cell.motion.segments]
        assert names.count("change_tool: dock") == 2 and names[-1] == "change_tool: home"
        # The cup stays in its slot, an obstacle now; the jaws are on the flange.
        cup = rack.tools["suction"].body
        cup_at = np.asarray(p.getBasePositionAndOrientation(cup, physicsClientId=cell.cid)[0])
        assert np.linalg.norm(cup_at[:2] - rack.docks["suction"][:2]) < 0.005
        assert cup in cell.scene.fixtures and jaws not in cell.scene.fixtures
        part = cell.scene.parts["cell"]
        centre = np.asarray(p.getBasePositionAndOrientation(part, physicsClientId=cell.cid)[0])
        top = cell.template.to_base(centre + [0.0, 0.0, 0.025])
        result = cell.execute(Action(
            type="pick_and_place", object_id="cell", move_from=(top[0], top[1], top[2] + 0.13),
            move_to=cell.describe().deposit, description="the cell by the jaws",
            tool="parallel_jaw", grasp=Grasp(yaw=math.pi / 2, width=0.12,
                                              z=top[2] - GRIP_DEPTH_M)))
        assert result.ok, result.message
        assert result.tool_change is None  # the jaws were on already
        # Nothing but the fingers held the cell: no constraint holds it.
        assert on_part(cell.cid, part) == 0
        assert cell.score()["r"]["cell"] > 0.95


def test_a_job_takes_each_part_with_the_tool_that_can_and_says_where_it_changed():
    with tempfile.TemporaryDirectory() as folder:
        url = f"sqlite:///{folder}/store.db"
        settings = Settings(database_url=url, workers=0, viser_port=0)
        db = open_database(url)
        run = run_one(db, settings, build_registry(settings), "DBP", {}, robot="ur10_changer",
                      pipeline={"memory": False})
        job, steps = q.job_with_steps(db, run["id"])
    assert job.status == "succeeded"
    lid, first, second = (s.outcome for s in steps)

    def refused(outcome: dict) -> set[str]:
        return {c["reason"] for c in outcome["grasps"]["refused"]}

    # The lid is wider than the jaws open: the cup, worn at the start, takes it.
    assert lid["tool"] == "suction" and "tool_change" not in lid and "too_wide" in refused(lid)
    # The first cell stands 5 mm from the second: no room for a finger, the cup again.
    assert first["tool"] == "suction" and "no_finger_clearance" in refused(first)
    assert not first["grasps"]["feasible"] and "tool_change" not in first
    # The second has room now: the jaws, after a change at the stand that its outcome times.
    assert second["tool"] == "parallel_jaw" and second["grasps"]["feasible"]
    change = second["tool_change"]
    assert change["from"] == "suction" and change["to"] == "parallel_jaw" and change["seconds"] > 3
    assert change["why"].startswith("the jaws can take it")
    assert second["tool_changes"] == [change]  # every attempt's change, kept with the step
    assert any(s["name"] == "change_tool: dock" for s in second["segments"])


def test_parts_of_one_colour_joined_in_the_image_are_believed_apart():
    # FB's four cells, the lid off: the near row hides the 2.5 cm gaps across the camera's
    # view, so each column of two cells is one green region; their tops are two pieces.
    with SimCell(FB, load_template("ur10"), {}) as cell:
        cell.withhold(["lid"])
        info = cell.describe()
        sensed = prepare(cell.camera.render(), info)
        boxes = boxes_in(sensed, info, {"green": ["cell"]})
    assert len(boxes) == 4
    sizes = sorted(round(float(b.hi[k] - b.lo[k]), 2) for b in boxes for k in (0, 1))
    # Each a single cell's footprint (12 x 10 cm), not two cells' (12 x 22.5 cm).
    assert max(sizes) < 0.14, sizes
