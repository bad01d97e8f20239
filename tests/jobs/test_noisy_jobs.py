"""Whole jobs through the API and a worker against imperfect model servers (seeded faults):
wrong objects and broken JSON cost a second look, not the job; the fewer-calls layouts make
fewer calls; no action outside the cell's rules reaches the cell."""

from __future__ import annotations

import json
import math

import pytest
from fake_model_servers import FakeModelServer, Faults
from support import model_calls, wait_for_job

from app.pipeline.loop import MODULES

MODEL = "openai:fake-vlm-7b"
TASK = "Disassemble the battery pack"
# Harsher than the benchmark's model, so that a short job meets every fault.
HARSH = Faults(seed=3, keypoint_noise_px=20, wrong_object=0.5, bad_box=0.3, broken_json=0.3,
               quoted_numbers=0.3, list_wrapped=0.3, bad_action=0.3)
PANDA_DEPOSIT = (0.0, 0.6, 0.4)


@pytest.fixture(scope="module")
def servers():
    made = {"harsh": FakeModelServer("openai", faults=HARSH).start(),
            "perfect": FakeModelServer("openai").start()}
    yield made
    for server in made.values():
        server.stop()


@pytest.fixture(scope="module")
def service(server_factory, servers):
    options = {"openai:perfect": {"base_url": servers["perfect"].url}}
    return server_factory(ACTFLEX_WORKERS="1", ACTFLEX_OPENAI_BASE_URL=servers["harsh"].url,
                          ACTFLEX_MODEL_OPTIONS=json.dumps(options),
                          ACTFLEX_MODEL_BACKOFF_S="0.05")


def run(service, drawing: bytes, model: str, scene: str = "SB",
        pipeline: dict | None = None) -> tuple[dict, list[dict]]:
    form = {"task": TASK, "scene": scene, "models": json.dumps(dict.fromkeys(MODULES, model)),
            "placement": json.dumps({"x": 0.1, "y": -0.1, "z": 0.1})}
    if pipeline:
        form["pipeline"] = json.dumps(pipeline)
    with service.client() as c:
        response = c.post("/api/jobs", data=form,
                          files={"cad_image": ("d.png", drawing, "image/png")})
        assert response.status_code == 202, response.text
        job = wait_for_job(c, response.json()["id"], 180)
        trace = c.get(f"/api/jobs/{job['id']}/trace").json()
        return job, model_calls(trace)


def test_a_harshly_noisy_model_still_finishes_the_job(service, sb_drawing):
    job, trace = run(service, sb_drawing, MODEL)
    assert job["status"] == "succeeded", (job["reason"], job["error"])
    assert job["result"]["metrics"]["all"] >= 0.95
    rejected = [t for t in trace if not t["ok"]]
    assert rejected, "the harsh server should have been refused at least once"
    assert any(t["repairs"] for t in trace), "no repair was recorded"
    # A refused perception point is re-asked with a marked copy of the frame.
    frames = {s["frame_sha256"] for s in job["steps"]}
    marked = [t for t in trace if t["module"] == "perception"
              and t["image_hashes"] and t["image_hashes"][0] not in frames]
    refused_points = [t for t in rejected if t["module"] == "perception" and t["parsed"]]
    assert refused_points and len(marked) >= len(refused_points)
    for step in job["steps"]:  # only deposit pick-and-places reached the cell
        action = step["action"]
        assert action["type"] == "pick_and_place"
        assert math.dist(action["move_to"], PANDA_DEPOSIT) <= 0.05


def test_two_calls_a_step_with_plan_entities_and_presence_by_perception(service, sb_drawing):
    job, trace = run(service, sb_drawing, "openai:perfect",
                     pipeline={"entities": "plan", "presence": "perception"})
    assert job["status"] == "succeeded", (job["reason"], job["error"])
    chosen = {key: job["pipeline"][key] for key in ("entities", "presence")}
    assert chosen == {"entities": "plan", "presence": "perception"}
    per_step = [[t["module"] for t in trace if t["step_index"] == i] for i in (0, 1)]
    assert per_step == [["perception", "action"], ["perception", "action"]]
    assert job["result"]["metrics"]["all"] >= 0.95


def test_presence_by_perception_still_asks_a_person_for_a_missing_part(service, sb_drawing):
    form = {"task": TASK, "scene": "SB", "scene_options": json.dumps({"missing": ["cell"]}),
            "pipeline": json.dumps({"entities": "plan", "presence": "perception"})}
    with service.client() as c:
        job_id = c.post("/api/jobs", data=form,
                        files={"cad_image": ("d.png", sb_drawing, "image/png")}).json()["id"]
        job = wait_for_job(c, job_id, 120, states=("paused", "failed", "succeeded"))
        assert job["status"] == "paused" and job["reason"] == "missing_part", job
        c.post(f"/api/jobs/{job_id}/cancel")


def test_an_unknown_pipeline_option_is_refused(service, sb_drawing):
    with service.client() as c:
        response = c.post("/api/jobs", data={"task": TASK, "pipeline": '{"entities": "one"}'},
                          files={"cad_image": ("d.png", sb_drawing, "image/png")})
        assert response.status_code == 422 and "entities" in response.json()["detail"]


def test_cad_decode_takes_a_model(service, sb_drawing):
    with service.client() as c:
        files = {"image": ("sb.png", sb_drawing, "image/png")}
        plan = c.post("/api/cad/decode", data={"task": TASK, "model": "openai:perfect"},
                      files=files)
        assert plan.status_code == 200, plan.text
        assert plan.json()["components"] == ["lid", "cell", "case"]
        unknown = c.post("/api/cad/decode", data={"task": TASK, "model": "nosuch:model"},
                         files=files)
        assert unknown.status_code == 422 and "nosuch" in unknown.json()["detail"]


def test_eval_cad_compares_models_side_by_side(servers, tmp_path):
    from pathlib import Path

    from app.config import Settings
    from app.jobs.cad_eval import evaluate_dir, format_comparison

    folder = Path(__file__).resolve().parents[1] / "cad_style2"
    noisy = Faults(seed=5, broken_json=0.5, list_wrapped=0.5, quoted_numbers=0.5)
    server = FakeModelServer("openai", faults=noisy).start()
    try:
        settings = Settings(openai_base_url=server.url, database_url=f"sqlite:///{tmp_path}/x")
        results = {m: evaluate_dir(folder, m, settings=settings)
                   for m in ("symbolic", "openai:fake")}
    finally:
        server.stop()
    symbolic, fake = results["symbolic"], results["openai:fake"]
    assert [r["image"] for r in fake] == [r["image"] for r in symbolic] and len(fake) >= 9
    # The fake model reads drawings as the symbolic decoder does; its broken JSON is mended.
    assert [r["score"] for r in fake] == [r["score"] for r in symbolic]
    assert all(r["error"] is None and r["latency_ms"] > 0 for r in fake)
    table = format_comparison(results)
    assert table.splitlines()[0].split()[1:] == ["symbolic", "openai:fake"]
    assert "mean" in table and "failures" in table
