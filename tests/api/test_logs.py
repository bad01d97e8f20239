"""Structured logs: a real server at ACTFLEX_LOG_FORMAT=json writes one JSON object a line,
its access lines and its worker's lines naming the request, job, step and worker."""

from __future__ import annotations

import json
import logging

from support import wait_for_job

from app import logs

TASK = "Disassemble the battery pack"


def _json_lines(text: str) -> list[dict]:
    """Every log line that is JSON (pybullet's own banner is printed, not logged)."""
    return [json.loads(line) for line in text.splitlines() if line.startswith("{")]


def test_a_job_logged_as_json_lines(server_factory, sb_drawing):
    server = server_factory(ACTFLEX_WORKERS="1", ACTFLEX_LOG_FORMAT="json")
    with server.client() as c:
        response = c.post("/api/jobs", data={"task": TASK, "robot": "panda", "scene": "SB"},
                          files={"cad_image": ("sb.png", sb_drawing, "image/png")},
                          headers={"X-Request-ID": "submit-0001"})
        assert response.status_code == 202 and response.headers["x-request-id"] == "submit-0001"
        job_id = response.json()["id"]
        assert wait_for_job(c, job_id, 120)["status"] == "succeeded"
        fresh = c.get("/api/health")
        assert len(fresh.headers["x-request-id"]) == 16  # none given: one is made
    lines = _json_lines((server.db_path.parent / "server.log").read_text())
    assert len(lines) > 10 and all({"ts", "level", "logger", "message"} <= set(x) for x in lines)

    access = [x for x in lines if x["logger"] == "uvicorn.access"]
    submit = [x for x in access if x.get("request_id") == "submit-0001"]
    assert [(x["method"], x["path"], x["status"]) for x in submit] == [("POST", "/api/jobs", 202)]

    about_job = [x for x in lines if x.get("job_id") == job_id]
    events = {x["event"] for x in about_job if "event" in x}
    assert {"job.running", "plan.decoded", "step.started", "step.succeeded",
            "job.succeeded"} <= events
    worker_lines = [x for x in about_job if x.get("worker")]
    assert any(x.get("status") == "succeeded" for x in worker_lines)  # "job ... -> succeeded"
    assert {x["step"] for x in worker_lines if x.get("event") == "step.succeeded"} == {0, 1}


def test_text_lines_name_what_they_are_about():
    record = logging.makeLogRecord({"msg": "grip sealed", "name": "app.sim", "levelname": "INFO"})
    job, step = logs.JOB.set("job-1"), logs.STEP.set(2)
    try:
        text = logs.ContextText().format(record)
        line = json.loads(logs.JsonLines().format(record))
    finally:
        logs.JOB.reset(job)
        logs.STEP.reset(step)
    assert text.endswith("grip sealed [job_id=job-1 step=2]")
    assert (line["message"], line["job_id"], line["step"]) == ("grip sealed", "job-1", 2)
