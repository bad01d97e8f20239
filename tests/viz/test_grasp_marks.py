"""The jaws' grasps in the 3D view (app/viz/grasp_marks.py), drawn from a real job's steps: the
Panda with its own hand takes the device's battery (the lid taken off by a person) and cannot
take the board. The battery's step shows its kept and refused candidates and the grasp the arm
closed at, on the battery; the board's shows only refused ones, with their reason."""

from __future__ import annotations

import threading

import numpy as np
import viser

from app.bench.inprocess import run_one
from app.jobs.runner import run_job
from app.sim.robot import load_template
from app.store import queries as q
from app.store.questions import answer_prompt, list_prompts
from app.viz.grasp_marks import CHOSEN_RGB, ROOT, draw_grasps, plan_lines


def test_a_jaw_jobs_grasps_are_drawn_where_the_arm_closed(store):
    db, settings, registry = store
    run = run_one(db, settings, registry, "DEVICE", {}, robot="panda_hand",
                  scene_options={"missing": ["lid"]}, pipeline={"memory": False})
    [prompt] = list_prompts(db, run["id"])
    answer_prompt(db, run["id"], prompt.id, "skip")
    run_job(db, settings, registry, q.claim_job(db, "test", 600, 3), "test", threading.Event())
    _, [_lid, battery, board] = q.job_with_steps(db, run["id"])
    template = load_template("panda_hand")
    server = viser.ViserServer(host="127.0.0.1", port=0)
    try:
        drawn: set[int] = set()
        draw_grasps(server.scene, template, [battery, board], drawn)
        assert drawn == {battery.index, board.index}
        nodes = server.scene._handle_from_node_name
        chosen = nodes[f"{ROOT}/s{battery.index}/chosen"]
        assert tuple(chosen.colors.reshape(-1, 3)[0]) == CHOSEN_RGB
        # The closing line crosses the battery where the arm picked it, as wide as the grasp.
        ends = chosen.points.reshape(2, 3)
        picked = template.to_world(battery.action["move_from"])
        assert np.allclose(ends.mean(axis=0)[:2], picked[:2], atol=1e-4)
        assert abs(np.linalg.norm(ends[1] - ends[0]) - battery.action["grasp"]["width"]) < 1e-4
        width_cm = battery.action["grasp"]["width"] * 100  # the believed 7 cm side
        label = nodes[f"{ROOT}/s{battery.index}/chosen/label"].text
        assert f"grasp {width_cm:.1f} cm across" in label
        lines = plan_lines(template, board.outcome["grasps"])
        assert len(lines["feasible"]) == 0 and len(lines["refused"]) > 0
        assert f"{ROOT}/s{board.index}/chosen" not in nodes
        assert "too_wide x" in nodes[f"{ROOT}/s{board.index}/refused/label"].text
        draw_grasps(server.scene, template, [battery, board], drawn)  # drawn once
        assert drawn == {battery.index, board.index}
    finally:
        server.stop()
