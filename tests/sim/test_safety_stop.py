"""A safety stop halts the arm within one control tick and the cup keeps its part."""

from __future__ import annotations

import threading
import time

import numpy as np
import pybullet as p

from app.pipeline.schemas import Action
from app.sim.cell import SimCell
from app.sim.products import SB
from app.sim.robot import load_template


def _lid_pick(cell: SimCell) -> tuple[tuple[float, float, float], Action]:
    """Where the lid is (world) and the pick-and-place that takes it to the deposit."""
    lid = p.getBasePositionAndOrientation(cell.scene.parts["lid"], physicsClientId=cell.cid)[0]
    base = cell.template.to_base(lid)
    return lid, Action(type="pick_and_place", object_id="lid",
                       move_from=(base[0], base[1], base[2] + 0.0075 + 0.05),
                       move_to=cell.describe().deposit, description="lid to the deposit")


def test_stop_during_transit_freezes_the_arm_and_keeps_the_part_then_resumes():
    cell = SimCell(SB, load_template("panda"), pace=0.5)
    try:
        lid, action = _lid_pick(cell)
        halt = threading.Event()
        cell.set_halt(halt)
        results = []
        runner = threading.Thread(target=lambda: results.append(cell.execute(action)))
        runner.start()
        deadline = time.monotonic() + 30
        while not any(s["name"] == "lift" for s in cell.motion.segments):
            assert time.monotonic() < deadline
            time.sleep(0.01)
        time.sleep(0.3)  # well into the transit
        halt.set()
        runner.join(10)
        [result] = results
        assert (result.ok, result.reason) == (False, "safety_stop")
        assert [s["name"] for s in result.segments][-1] == "lift"  # transit never finished
        def measured() -> np.ndarray:  # the simulator's joint angles, not the last command
            states = p.getJointStates(cell.arm.body, cell.arm.joints, physicsClientId=cell.cid)
            return np.array([s[0] for s in states])

        halted = measured()
        assert np.allclose(halted, cell.arm.q(), atol=0.02)  # within the last tick of motion
        for _ in range(48):  # 0.2 s of physics with nothing commanded
            p.stepSimulation(physicsClientId=cell.cid)
        drift = np.abs(measured() - halted).max()
        assert drift / 0.2 < 0.01  # joint speed after the stop, rad/s
        assert cell.holding() == "lid"

        state = cell.snapshot()  # what the job stores; a new worker resumes from it
        halt.clear()
        resumed = SimCell(SB, load_template("panda"))
        try:
            resumed.restore(state)
            assert resumed.holding() == "lid"
            assert resumed.finish_held().ok
            assert resumed.score()["distances"]["lid"] < 0.2  # inside the 0.4 m tray
        finally:
            resumed.close()
    finally:
        cell.close()


class _StopWhen:
    """A halt signal that trips when its condition on the motion first holds."""

    def __init__(self, motion, condition):
        self.motion, self.condition = motion, condition

    def is_set(self) -> bool:
        return self.condition(self.motion)


def _visible_px(cell: SimCell, body: int) -> int:
    """Pixels of body in the work camera's image (segmentation mask)."""
    cam = cell.camera
    seg = p.getCameraImage(cam.spec.width, cam.spec.height, cam.view, cam.proj,
                           renderer=p.ER_TINY_RENDERER, physicsClientId=cell.cid)[4]
    return int((np.asarray(seg) & ((1 << 24) - 1) == body).sum())


def test_stop_before_the_grip_then_home_and_the_step_runs_again():
    """Stopped in the descent with nothing on the cup, the arm hides the lid from the camera
    the step would sense with again; the resumed job goes home first, and the pick succeeds."""
    with SimCell(SB, load_template("panda")) as cell:
        lid, action = _lid_pick(cell)
        body = cell.scene.parts["lid"]
        in_view = _visible_px(cell, body)
        cell.motion.halt = _StopWhen(cell.motion, lambda m: m.arm.tool_point()[2] < lid[2] + 0.02)
        stopped = cell.execute(action)
        assert (stopped.ok, stopped.reason, cell.holding()) == (False, "safety_stop", None)
        assert _visible_px(cell, body) < 0.9 * in_view  # the hand is over the lid
        cell.motion.halt = None
        assert cell.return_home() and np.allclose(cell.arm.q(), cell.arm.home, atol=1e-6)
        assert _visible_px(cell, body) >= 0.99 * in_view  # (the cup may nudge it a pixel)
        again = cell.execute(action)
        assert again.ok, (again.reason, again.message)
        assert not cell.return_home()  # already home: nothing to do


def test_stop_right_after_the_grip_then_the_resume_lifts_clear_first():
    """Stopped with the lid just sealed (still within the planner's clearance of the case):
    carrying it on starts with the rest of the lift, not a plan from inside the clearance."""
    with SimCell(SB, load_template("panda")) as cell:
        lid, action = _lid_pick(cell)
        lifted = lambda m: m.cup.held is not None and m.arm.tool_point()[2] > lid[2] + 0.012  # noqa: E731
        cell.motion.halt = _StopWhen(cell.motion, lifted)
        stopped = cell.execute(action)
        assert (stopped.reason, cell.holding()) == ("safety_stop", "lid")
        cell.motion.halt = None
        result = cell.finish_held()
        assert result.ok, (result.reason, result.message)
        assert [s["name"] for s in result.segments][:2] == ["lift", "transit"]
        assert cell.score()["distances"]["lid"] < 0.05
