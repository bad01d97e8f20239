"""A missing part pauses the job and asks a person; every answer, through the real API."""

from __future__ import annotations

import json
import threading
import time

import pytest
from support import wait_for_job

TASK = "Disassemble the battery pack"


@pytest.fixture(scope="module")
def server(server_factory):
    return server_factory(ACTFLEX_WORKERS="1")


def submit(c, drawing: bytes, **form) -> str:
    response = c.post("/api/jobs", data={"task": TASK, **form},
                      files={"cad_image": ("sb.png", drawing, "image/png")})
    assert response.status_code == 202, response.text
    return response.json()["id"]


def paused_with_prompt(c, job_id: str) -> dict:
    job = wait_for_job(c, job_id, states=("paused", "succeeded", "failed", "cancelled"))
    assert job["status"] == "paused" and job["reason"] == "missing_part", job
    [prompt] = [p for p in c.get(f"/api/jobs/{job_id}/prompts").json() if p["status"] == "open"]
    return prompt


def _next_prompt(c, job_id: str, after_id: int, timeout: float = 60) -> dict:
    """The open prompt of the job newer than `after_id`, once there is one."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        found = [p for p in c.get(f"/api/jobs/{job_id}/prompts").json()
                 if p["status"] == "open" and p["id"] != after_id]
        if found:
            return found[0]
        time.sleep(0.1)
    raise AssertionError(f"job {job_id} asked nothing new in {timeout:.0f} s")


def test_missing_cell_pauses_and_placed_lets_it_finish(server, sb_drawing):
    with server.client() as c:
        job_id = submit(c, sb_drawing, scene_options=json.dumps({"missing": ["cell"]}))
        prompt = paused_with_prompt(c, job_id)
        assert prompt["part"]["name"] == "cell" and prompt["step_index"] == 1
        assert "green cell" in prompt["question"]
        assert prompt["choices"] == ["placed", "skip", "abort"]
        assert c.get(f"/api/blobs/{prompt['frame_sha256']}").status_code == 200
        job = c.get(f"/api/jobs/{job_id}").json()
        assert [s["status"] for s in job["steps"]] == ["succeeded", "waiting"]
        assert c.post(f"/api/jobs/{job_id}/resume").status_code == 409  # answer first
        url = f"/api/jobs/{job_id}/prompts/{prompt['id']}"
        assert c.post(url, json={"choice": "maybe"}).status_code == 422
        assert c.post(url, json={"choice": "placed", "simulate": True}).status_code == 200
        assert c.post(url, json={"choice": "skip"}).status_code == 409  # first answer won
        job = wait_for_job(c, job_id)
        assert job["status"] == "succeeded", (job["reason"], job["error"], job["steps"])
        assert [s["status"] for s in job["steps"]] == ["succeeded", "succeeded"]
        assert job["result"]["metrics"]["all"] >= 0.9
        events = c.get(f"/api/jobs/{job_id}/events").text
        for kind in ("prompt.opened", "job.paused", "prompt.answered", "scene.part_placed"):
            assert f"event: {kind}" in events


def test_skip_goes_on_without_the_step(server, sb_drawing):
    with server.client() as c:
        job_id = submit(c, sb_drawing, scene_options=json.dumps({"missing": ["cell"]}))
        prompt = paused_with_prompt(c, job_id)
        c.post(f"/api/jobs/{job_id}/prompts/{prompt['id']}", json={"choice": "skip"})
        job = wait_for_job(c, job_id)
        assert job["status"] == "succeeded"
        lid, cell = job["steps"]
        assert (lid["status"], cell["status"], cell["reason"]) == (
            "succeeded", "skipped", "skipped_by_human")
        # Not a plain success: the outcome names the skipped step and why, and the cells-only
        # score (no cell was in the cell) is not applicable rather than 0.
        outcome = job["outcome"]
        assert outcome["partial"] and outcome["label"] == "succeeded (partial)"
        assert [(s["step"], s["label"], s["reason"]) for s in outcome["skipped"]] == [
            (1, cell["label"], "skipped_by_human")]
        assert "cell" in cell["label"]
        assert set(job["result"]["not_applicable"]) == {"cells"}
        assert job["result"]["left_out"] == ["cell"]
        [listed] = [j for j in c.get("/api/jobs").json() if j["id"] == job_id]
        assert listed["outcome"]["partial"] and listed["outcome"]["skipped"] == 1
        events = c.get(f"/api/jobs/{job_id}/events").text
        final = json.loads(events.split("event: job.succeeded\ndata: ")[1].split("\n")[0])
        assert final["data"]["outcome"]["partial"] is True


def test_abort_cancels_the_job(server, sb_drawing):
    with server.client() as c:
        job_id = submit(c, sb_drawing, scene_options=json.dumps({"missing": ["lid"]}))
        prompt = paused_with_prompt(c, job_id)
        assert prompt["step_index"] == 0
        c.post(f"/api/jobs/{job_id}/prompts/{prompt['id']}", json={"choice": "abort"})
        job = c.get(f"/api/jobs/{job_id}").json()
        assert (job["status"], job["reason"]) == ("cancelled", "aborted_by_human")
        # The steps it never ran say so (not "pending", not "waiting").
        assert [s["status"] for s in job["steps"]] == ["not_run", "not_run"]
        assert [s["step"] for s in job["outcome"]["not_run"]] == [0, 1]


def test_an_unknown_name_to_leave_out_is_refused_with_the_valid_names(server, sb_drawing):
    with server.client() as c:
        response = c.post("/api/jobs", data={"task": TASK, "scene_options": json.dumps(
            {"missing": ["cell", "sandwich"]})},
                          files={"cad_image": ("sb.png", sb_drawing, "image/png")})
        assert response.status_code == 422, response.text
        detail = response.json()["detail"]
        assert "sandwich" in detail and "valid names: cell, lid" in detail


def test_placed_while_still_missing_asks_again_saying_so(server, sb_drawing):
    with server.client() as c:
        job_id = submit(c, sb_drawing, scene_options=json.dumps({"missing": ["lid"]}))
        first = paused_with_prompt(c, job_id)
        assert not first["question"].startswith("Still missing")
        # "placed" without putting it back: the part is still not there.
        answered = c.post(f"/api/jobs/{job_id}/prompts/{first['id']}", json={"choice": "placed"})
        assert answered.status_code == 200, answered.text
        # The job runs again and pauses at once (the part is still missing): wait for the new
        # question itself, since polling may never catch the short "running" between the two.
        second = _next_prompt(c, job_id, first["id"])
        assert second["id"] != first["id"] and second["step_index"] == first["step_index"]
        assert second["question"].startswith("Still missing: you answered 'placed' once")
        c.post(f"/api/jobs/{job_id}/prompts/{second['id']}", json={"choice": "abort"})


def test_a_running_job_pauses_at_a_step_boundary_and_resumes(server_factory, sb_drawing):
    server = server_factory(ACTFLEX_WORKERS="1", ACTFLEX_SIM_PACE="1.0",
                            ACTFLEX_HEARTBEAT_SECONDS="0.5")
    with server.client() as c:
        job_id = submit(c, sb_drawing)
        wait_for_job(c, job_id, states=("running",))
        time.sleep(0.5)
        assert c.post(f"/api/jobs/{job_id}/pause").status_code == 200
        job = wait_for_job(c, job_id, states=("paused", "succeeded"))
        assert (job["status"], job["reason"]) == ("paused", "paused_by_user")
        assert c.get("/api/health").json()["jobs"].get("running", 0) == 0  # no worker held
        assert c.post(f"/api/jobs/{job_id}/resume").json()["status"] == "queued"
        job = wait_for_job(c, job_id)
        assert job["status"] == "succeeded" and job["result"]["metrics"]["all"] >= 0.9
        assert c.post(f"/api/jobs/{job_id}/pause").status_code == 409


def test_a_safety_stop_parks_the_job_mid_motion_and_resume_completes_it(server_factory,
                                                                        sb_drawing):
    server = server_factory(ACTFLEX_WORKERS="1", ACTFLEX_SIM_PACE="1.0")
    with server.client() as c:
        job_id = submit(c, sb_drawing)
        deadline = time.monotonic() + 60
        while not (c.get(f"/api/jobs/{job_id}").json()["steps"] or [{}])[0].get("action"):
            assert time.monotonic() < deadline
            time.sleep(0.1)
        time.sleep(2.0)  # into the first pick-and-place, paced at real time
        assert c.post(f"/api/jobs/{job_id}/stop").status_code == 200
        job = wait_for_job(c, job_id, states=("paused", "succeeded", "failed"))
        assert (job["status"], job["reason"]) == ("paused", "safety_stop"), job
        assert job["steps"][0]["status"] == "stopped"
        assert c.post(f"/api/jobs/{job_id}/resume").json()["status"] == "queued"
        job = wait_for_job(c, job_id)
        assert job["status"] == "succeeded", (job["reason"], job["error"], job["steps"])
        assert [s["status"] for s in job["steps"]] == ["succeeded", "succeeded"]
        assert job["result"]["metrics"]["all"] >= 0.9
        events = c.get(f"/api/jobs/{job_id}/events").text
        assert "event: job.stop_requested" in events and "event: job.resumed" in events


def test_a_paused_job_survives_a_server_restart(tmp_path, sb_drawing):
    from conftest import start_server

    first = start_server(tmp_path / "svc", ACTFLEX_WORKERS="1")
    try:
        with first.client() as c:
            job_id = submit(c, sb_drawing, scene_options=json.dumps({"missing": ["cell"]}))
            prompt = paused_with_prompt(c, job_id)
    finally:
        first.stop()
    second = start_server(tmp_path / "svc", ACTFLEX_WORKERS="1")  # same database file
    try:
        with second.client() as c:
            c.post(f"/api/jobs/{job_id}/prompts/{prompt['id']}",
                   json={"choice": "placed", "simulate": True})
            job = wait_for_job(c, job_id)
            assert job["status"] == "succeeded", (job["reason"], job["error"], job["steps"])
    finally:
        second.stop()


# What an expired prompt says, up to what the policy then does.
TIMED_OUT = ("step 2: the green cell was not seen in the work cell and nobody answered within "
             "1 s (ACTFLEX_PROMPT_TIMEOUT_S); ")


def test_an_unanswered_prompt_times_out_into_the_policy(server_factory, sb_drawing):
    """Skip: the job goes on without the step, whose reason and error say why. The API process
    expires nothing; the job's own worker applies the policy once it is idle."""
    server = server_factory(ACTFLEX_WORKERS="1", ACTFLEX_PROMPT_TIMEOUT_S="1",
                            ACTFLEX_PROMPT_TIMEOUT_POLICY="skip")
    with server.client() as c:
        job_id = submit(c, sb_drawing, scene_options=json.dumps({"missing": ["cell"]}))
        job = wait_for_job(c, job_id, timeout=60)
        assert job["status"] == "succeeded"
        cell = job["steps"][1]
        assert (cell["status"], cell["reason"]) == ("skipped", "prompt_timeout")
        assert cell["error"] == (TIMED_OUT + "the step is skipped "
                                 "(ACTFLEX_PROMPT_TIMEOUT_POLICY=skip)")
        assert [s["reason"] for s in job["outcome"]["skipped"]] == ["prompt_timeout"]
        [prompt] = c.get(f"/api/jobs/{job_id}/prompts").json()
        assert prompt["status"] == "expired" and prompt["answer"]["choice"] == "skip"


def test_a_lone_worker_fails_a_job_whose_prompt_nobody_answers(tmp_path):
    """Fail, with no API process at all: the worker loop alone expires the prompt, and the
    job's error names the question, the timeout and both settings."""
    from app.config import Settings
    from app.jobs.worker import serve_forever
    from app.sim.cad import render_exploded
    from app.sim.products import SB
    from app.store import queries as q
    from app.store.db import open_database

    settings = Settings(database_url=f"sqlite:///{tmp_path / 'store.db'}", viser_port=0,
                        prompt_timeout_s=1.0, prompt_timeout_policy="fail")
    db = open_database(settings.database_url)
    job = q.create_job(db, cad_bytes=render_exploded(SB), media_type="image/png", task=SB.task,
                       robot="panda", scene="SB", placement={},
                       models=dict.fromkeys(("goal", "entity", "perception", "matching",
                                             "action"), "symbolic"),
                       scene_options={"missing": ["cell"]})
    stopping = threading.Event()
    worker = threading.Thread(target=serve_forever, args=(settings, stopping), daemon=True)
    worker.start()
    try:
        deadline = time.monotonic() + 90
        while (ended := q.get_job(db, job.id)).status not in ("succeeded", "failed", "cancelled"):
            assert time.monotonic() < deadline, ended.status
            time.sleep(0.2)
    finally:
        stopping.set()
        worker.join(60)
        db.dispose()
    assert (ended.status, ended.reason) == ("failed", "prompt_timeout")
    assert ended.error == TIMED_OUT + "the job fails (ACTFLEX_PROMPT_TIMEOUT_POLICY=fail)"
