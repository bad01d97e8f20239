"""Step verification: a part knocked off the cup mid-transit is noticed and the step retried."""

from __future__ import annotations

import json

import numpy as np
from support import wait_for_job

from app.pipeline.cell import Frame
from app.pipeline.verify import verify


def frame(depth: float, rgb=(200, 200, 190), size=(60, 80)) -> Frame:
    h, w = size
    return Frame(rgb=np.full((h, w, 3), rgb, np.uint8), depth=np.full((h, w), depth, np.float32),
                 K=np.eye(3))


def test_verdicts_from_depth_and_colour():
    before, gone, still = frame(0.90), frame(0.95), frame(0.902)
    tray, tray_with_blue = frame(1.0), frame(0.97, rgb=(40, 80, 200))
    ok = verify((40, 30), "blue", before, gone, tray, tray_with_blue)
    assert ok.ok and ok.left_place and ok.arrived and ok.new_pixels == 60 * 80
    assert not verify((40, 30), "blue", before, still, tray, tray_with_blue).left_place
    lost = verify((40, 30), "blue", before, gone, tray, frame(1.0))
    assert lost.left_place and lost.arrived is False and not lost.ok
    # A green part landing in the tray does not count as the blue one arriving.
    assert verify((40, 30), "blue", before, gone, tray, frame(0.97, rgb=(40, 170, 60))).arrived \
        is False


def test_a_part_knocked_off_mid_transit_is_retried_and_the_job_succeeds(server_factory,
                                                                         sb_drawing):
    server = server_factory(ACTFLEX_WORKERS="1")
    with server.client() as c:
        job_id = c.post("/api/jobs", data={
            "task": "Disassemble the battery pack",
            "scene_options": json.dumps({"knock_off": {"step": 0, "after_s": 0.3}})},
            files={"cad_image": ("sb.png", sb_drawing, "image/png")}).json()["id"]
        job = wait_for_job(c, job_id)
        assert job["status"] == "succeeded", job
        lid_checks = job["steps"][0]["verification"]
        assert [v["ok"] for v in lid_checks] == [False, True]
        assert lid_checks[0]["arrived"] is False and lid_checks[1]["arrived"] is True
        assert [v["ok"] for v in job["steps"][1]["verification"]] == [True]
        assert job["result"]["metrics"]["all"] >= 0.9
        trace = c.get(f"/api/jobs/{job_id}/trace").json()
        assert [t["module"] for t in trace if t["step_index"] == 0].count("perception") == 2
