"""GET /metrics after real jobs on a real server: the Prometheus text parses, and its figures
agree with what the API says of the same jobs."""

from __future__ import annotations

import json
import time

from prometheus_client.parser import text_string_to_metric_families
from support import wait_for_job

TASK = "Disassemble the battery pack"


def _samples(text: str) -> dict[tuple[str, tuple], float]:
    """(sample name, sorted labels) -> value."""
    return {(s.name, tuple(sorted(s.labels.items()))): s.value
            for family in text_string_to_metric_families(text) for s in family.samples}


def test_a_scrape_after_jobs_counts_them(server_factory, sb_drawing):
    server = server_factory(ACTFLEX_WORKERS="1")
    with server.client() as c:
        ids = []
        for _ in range(2):
            response = c.post("/api/jobs", data={"task": TASK, "robot": "panda", "scene": "SB"},
                              files={"cad_image": ("sb.png", sb_drawing, "image/png")})
            assert response.status_code == 202, response.text
            ids.append(response.json()["id"])
        jobs = [wait_for_job(c, job_id, 120) for job_id in ids]
        assert all(job["status"] == "succeeded" for job in jobs)
        traces = [c.get(f"/api/jobs/{job_id}/trace").json() for job_id in ids]

        deadline = time.monotonic() + 10  # a worker tells its job count with its heartbeat
        while True:
            scrape = c.get("/metrics")
            assert scrape.status_code == 200
            assert scrape.headers["content-type"].startswith("text/plain")
            got = _samples(scrape.text)
            done = [v for (name, _), v in got.items() if name == "actflex_worker_jobs_total"]
            if done == [2] or time.monotonic() > deadline:
                break
            time.sleep(0.2)

    assert got[("actflex_jobs", (("status", "succeeded"),))] == 2
    assert got[("actflex_queue_depth", ())] == 0
    assert got[("actflex_job_duration_seconds_count", (("status", "succeeded"),))] == 2
    steps = sum(len(job["steps"]) for job in jobs)
    assert got[("actflex_step_duration_seconds_count", (("status", "succeeded"),))] == steps
    walls = sum(job["finished_at"] - job["started_at"] for job in jobs)
    assert abs(got[("actflex_job_duration_seconds_sum", (("status", "succeeded"),))]
               - walls) < 1e-3
    # Every trace row is one attempt, counted under its module, provider, model and outcome.
    rows = [row for trace in traces for row in trace]
    for module, provider, model in {(r["module"], r["provider"], r["model"]) for r in rows}:
        labels = (("model", model), ("module", module), ("outcome", "accepted"),
                  ("provider", provider))
        assert got[("actflex_model_calls_total", labels)] == sum(
            1 for r in rows if (r["module"], r["provider"], r["model"], r["ok"])
            == (module, provider, model, True))
        assert got[("actflex_model_call_latency_seconds_count", (("module", module),))] == \
            sum(1 for r in rows if r["module"] == module)
    assert got[("actflex_safety_stops_total", ())] == 0
    assert got[("actflex_workers", ())] == 1
    (worker,) = [labels for name, labels in got if name == "actflex_worker_jobs_total"]
    assert got[("actflex_worker_jobs_total", worker)] == 2, json.dumps(worker)
