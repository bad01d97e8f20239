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


def test_stop_during_transit_freezes_the_arm_and_keeps_the_part_then_resumes():
    cell = SimCell(SB, load_template("panda"), pace=0.5)
    try:
        lid = p.getBasePositionAndOrientation(cell.scene.parts["lid"], physicsClientId=cell.cid)[0]
        base = cell.template.to_base(lid)
        action = Action(type="pick_and_place", object_id="lid",
                        move_from=(base[0], base[1], base[2] + 0.0075 + 0.05),
                        move_to=cell.describe().deposit, description="lid to the deposit")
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
        halted = cell.motion.halted_q
        assert np.allclose(cell.arm.q(), halted, atol=1e-9)  # no tick moved it after the stop
        for _ in range(48):  # 0.2 s of physics with nothing commanded
            p.stepSimulation(physicsClientId=cell.cid)
        drift = np.abs(cell.arm.q() - halted).max()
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
