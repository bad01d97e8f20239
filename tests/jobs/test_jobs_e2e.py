"""End to end through the real API and real worker processes: the SB job on the Panda."""

from __future__ import annotations

import json
import os
import signal
import time

import pytest
from support import wait_for_job

TASK = "Disassemble the battery pack"


@pytest.fixture(scope="module")
def server(server_factory):
    return server_factory(ACTFLEX_WORKERS="1")


def submit(client, drawing: bytes, placement: dict | None = None) -> str:
    form = {"task": TASK, "robot": "panda", "scene": "SB"}
    if placement is not None:
        form["placement"] = json.dumps(placement)
    response = client.post("/api/jobs", data=form,
                           files={"cad_image": ("sb.png", drawing, "image/png")})
    assert response.status_code == 202, response.text
    return response.json()["id"]


def test_the_served_drawing_is_the_drawing_a_user_uploads(server, sb_drawing):
    with server.client() as c:
        served = c.get("/api/scenes/SB/cad")
    assert served.status_code == 200 and served.headers["content-type"] == "image/png"
    assert served.content == sb_drawing


@pytest.mark.parametrize("placement", [None, {"x": 0.1, "y": -0.1, "z": 0},
                                       {"x": -0.1, "y": 0, "z": 0.2}],
                         ids=["origin", "x0.1_y-0.1", "x-0.1_z0.2"])
def test_sb_job_succeeds_with_parts_at_the_deposit(server, sb_drawing, placement):
    with server.client() as c:
        sb_cad = c.get("/api/scenes/SB/cad").content
        job_id = submit(c, sb_cad, placement)
        job = wait_for_job(c, job_id)
        assert job["status"] == "succeeded", (job["reason"], job["error"])
        assert [s["component"] for s in job["steps"]] == ["lid", "cell"]
        assert all(s["status"] == "succeeded" for s in job["steps"])
        for step in job["steps"]:
            assert len(step["keypoint"]["point_2d"]) == 2 and len(step["point_3d"]) == 3
            assert step["action"]["type"] == "pick_and_place"
            assert step["outcome"]["ok"] and step["outcome"]["segments"]
            assert c.get(f"/api/blobs/{step['frame_sha256']}").status_code == 200
        metrics = job["result"]["metrics"]
        assert metrics["all"] >= 0.9 and metrics["cells"] >= 0.9, job["result"]
        assert job["progress"] == 1.0
        assert not job["outcome"]["partial"] and job["outcome"]["label"] == "succeeded"
        assert job["result"]["not_applicable"] == {} and job["plan"]["warnings"] == []
        assert [s["label"] for s in job["steps"]] == ["blue lid", "green cell"]

        trace = c.get(f"/api/jobs/{job_id}/trace").json()
        order = [(t["step_index"], t["module"]) for t in trace]
        # Two model calls a step by default (the part from the plan, its presence from
        # perception); the camera's check of the plan before the first step and after each
        # one (module reconcile) sits between them.
        assert order == [(None, "goal"), (None, "reconcile"),
                         (0, "perception"), (0, "action"), (0, "reconcile"),
                         (1, "perception"), (1, "action"), (1, "reconcile")]
        for row in trace:
            assert row["prompt"] and row["raw_response"] and row["ok"]
            assert row["provider"] == ("camera" if row["module"] == "reconcile"
                                       else "symbolic") and row["template_version"]
        assert [t["parsed"]["decision"] for t in trace if t["module"] == "reconcile"] == [
            "kept"] * 3
        one = c.get(f"/api/traces/{trace[0]['id']}").json()
        assert one["image_hashes"] == [job["cad_sha256"]]
        assert one["parsed"]["disassembly_steps"] == ["Remove the blue lid",
                                                       "Remove the green cell"]


def test_a_task_that_names_nothing_in_the_drawing_gets_a_warning(server, sb_drawing):
    with server.client() as c:
        response = c.post("/api/jobs", data={"task": "Make me a sandwich"},
                          files={"cad_image": ("sb.png", sb_drawing, "image/png")})
        job = wait_for_job(c, response.json()["id"])
        [warning] = job["plan"]["warnings"]
        assert "sandwich" in warning
        assert "event: plan.warning" in c.get(f"/api/jobs/{job['id']}/events").text


def test_steps_that_share_a_part_name_get_numbered_labels():
    from types import SimpleNamespace

    from app.store.outcome import job_outcome, step_labels

    def step(i, text, name=None, status="succeeded"):
        entity = {"name": name, "color": "green"} if name else None
        return SimpleNamespace(index=i, text=text, status=status, entity=entity, reason=None,
                               error=None)

    steps = [step(0, "Remove the blue lid"), step(1, "Remove the green cell", "cell"),
             step(2, "Remove the green cell", status="failed"),
             step(3, "Remove the green cell", status="pending")]
    assert step_labels(steps) == ["blue lid", "green cell 1", "green cell 2", "green cell 3"]
    outcome = job_outcome("succeeded", steps)
    assert outcome["partial"] and [f["step"] for f in outcome["failed"]] == [2]
    assert not job_outcome("succeeded", steps[:2])["partial"]
    assert job_outcome("failed", steps)["label"] == "failed"


def test_events_stream_replays_from_any_point(server, sb_drawing):
    with server.client() as c:
        job_id = submit(c, sb_drawing)
        wait_for_job(c, job_id)
        full = c.get(f"/api/jobs/{job_id}/events").text
        seqs = [int(line[4:]) for line in full.splitlines() if line.startswith("id: ")]
        assert seqs == list(range(1, len(seqs) + 1))
        assert "event: job.succeeded" in full and full.rstrip().endswith("data: {}")
        tail = c.get(f"/api/jobs/{job_id}/events", params={"after": seqs[-3]}).text
        assert [int(x[4:]) for x in tail.splitlines() if x.startswith("id: ")] == seqs[-2:]
        resumed = c.get(f"/api/jobs/{job_id}/events",
                        headers={"Last-Event-ID": str(seqs[-2])}).text
        assert [int(x[4:]) for x in resumed.splitlines() if x.startswith("id: ")] == seqs[-1:]


def test_killed_worker_job_is_reclaimed_and_resumed(server_factory, sb_drawing):
    # Paced at real time so the kill lands between steps; a 3 s lease makes reclaiming quick.
    server = server_factory(ACTFLEX_WORKERS="1", ACTFLEX_LEASE_SECONDS="3",
                            ACTFLEX_SIM_PACE="1.0")
    with server.client() as c:
        job_id = submit(c, sb_drawing)
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            job = c.get(f"/api/jobs/{job_id}").json()
            if job["steps_done"] >= 1:
                break
            time.sleep(0.05)
        assert job["status"] == "running" and job["steps_done"] == 1, job
        [pid] = c.get("/api/health").json()["local_worker_pids"]
        os.kill(pid, signal.SIGKILL)
        # Read after the kill: the dead worker may still have been writing step 0's plan check
        # when steps_done turned 1, and the next claim waits out the 3 s lease.
        trace_before = c.get(f"/api/jobs/{job_id}/trace").json()

        job = wait_for_job(c, job_id, timeout=120)
        assert job["status"] == "succeeded", (job["reason"], job["error"])
        assert job["attempts"] == 2
        assert job["result"]["metrics"]["all"] >= 0.9
        health = c.get("/api/health").json()
        assert health["worker_restarts"] >= 1 and pid not in health["local_worker_pids"]
        events = c.get(f"/api/jobs/{job_id}/events").text
        assert "event: job.reclaimed" in events
        trace_after = c.get(f"/api/jobs/{job_id}/trace").json()
        # Step 0's rows survive untouched; the plan was not decoded again.
        step0_before = [t for t in trace_before if t["step_index"] in (None, 0)]
        assert [t for t in trace_after if t["step_index"] in (None, 0)] == step0_before
        assert [t["module"] for t in trace_after].count("goal") == 1
        # Fencing: each row names the claim that made it; what the dead claim left for the
        # steps the second claim redid is marked superseded, and replay leaves it out.
        assert {t["claim"] for t in trace_after} <= {1, 2}
        assert all(not t["superseded"] for t in step0_before)
        for t in trace_after:
            redone = t["claim"] == 1 and t["step_index"] is not None and t["step_index"] >= 1
            assert t["superseded"] == redone, t
        job_after, steps_after = job, job["steps"]
        assert all(s["status"] == "succeeded" for s in steps_after), job_after
