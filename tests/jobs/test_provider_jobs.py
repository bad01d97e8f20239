"""Whole SB jobs through the real API and worker with every module on a model server: an
OpenAI-compatible one and an Ollama one (fake, but real HTTP on 127.0.0.1, answering from the
images and prompts they are sent), replay re-runs, down and hung servers, the OTel export."""

from __future__ import annotations

import base64
import io
import json
import time

import httpx
import pytest
from conftest import free_port
from fake_model_servers import FakeModelServer
from PIL import Image
from support import model_calls, wait_for_job

from app.pipeline.loop import MODULES

KEY = "sk-test-do-not-leak-0815"
OPENAI = "openai:qwen2.5-vl-32b-instruct"
OLLAMA = "ollama:qwen2.5vl:7b"
TASK = "Disassemble the battery pack"


@pytest.fixture(scope="module")
def models():
    servers = {"openai": FakeModelServer("openai", api_key=KEY, style="mixed",
                                         served=("qwen2.5-vl-32b-instruct",)),
               "ollama": FakeModelServer("ollama", coords="norm1000", served=("qwen2.5vl:7b",)),
               "hung": FakeModelServer("openai", hang=True)}
    for server in servers.values():
        server.start()
    yield servers
    for server in servers.values():
        server.stop()


@pytest.fixture(scope="module")
def server(server_factory, models):
    options = {
        OPENAI: {"temperature": 0, "seed": 7},
        OLLAMA: {"coords": "norm1000", "max_side": 512, "temperature": 0, "seed": 1},
        "openai:down": {"base_url": f"http://127.0.0.1:{free_port()}/v1", "deadline_s": 2.5},
        "openai:hung": {"base_url": models["hung"].url, "deadline_s": 2.5},
    }
    return server_factory(ACTFLEX_WORKERS="1", ACTFLEX_OPENAI_BASE_URL=models["openai"].url,
                          ACTFLEX_OPENAI_API_KEY=KEY, ACTFLEX_OLLAMA_BASE_URL=models["ollama"].url,
                          ACTFLEX_MODEL_OPTIONS=json.dumps(options),
                          ACTFLEX_MODEL_BACKOFF_S="0.1", ACTFLEX_MODEL_PROBE_TIMEOUT_S="1")


# The paper's four calls a step, so that every module's request goes over the wire.
PAPER_LAYOUT = json.dumps({"entities": "per_step", "presence": "matching"})


def submit(client: httpx.Client, drawing: bytes, models: dict[str, str], **fields: str) -> str:
    form = {"task": TASK, "robot": "panda", "scene": "SB", "models": json.dumps(models),
            "pipeline": PAPER_LAYOUT, **fields}
    response = client.post("/api/jobs", data=form,
                           files={"cad_image": ("sb.png", drawing, "image/png")})
    assert response.status_code == 202, response.text
    return response.json()["id"]


def run_on(server, drawing: bytes, model_id: str) -> tuple[dict, list[dict]]:
    with server.client() as c:
        job = wait_for_job(c, submit(c, drawing, dict.fromkeys(MODULES, model_id)), 90)
        return job, model_calls(c.get(f"/api/jobs/{job['id']}/trace").json())


def assert_good_sb_run(job: dict, trace: dict, provider: str) -> None:
    assert job["status"] == "succeeded", (job["reason"], job["error"])
    assert [s["component"] for s in job["steps"]] == ["lid", "cell"]
    assert job["result"]["metrics"]["all"] >= 0.9, job["result"]
    accepted = [(t["step_index"], t["module"]) for t in trace if t["ok"]]
    assert accepted == [(None, "goal")] + [(i, m) for i in (0, 1) for m in
                                           ("entity", "matching", "perception", "action")]
    frames = {s["index"]: s["frame_sha256"] for s in job["steps"]}
    for row in trace:
        assert row["provider"] == provider and row["prompt"] and row["raw_response"]
        assert row["parsed"] is not None and row["template_version"]
        expected = {"goal": [job["cad_sha256"]], "perception": [frames.get(row["step_index"])],
                    "matching": [frames.get(row["step_index"])]}.get(row["module"], [])
        assert row["image_hashes"] == expected


@pytest.fixture(scope="module")
def openai_job(server, models, sb_drawing):
    return run_on(server, sb_drawing, OPENAI)


def test_a_job_runs_on_an_openai_compatible_server(server, models, openai_job):
    job, trace = openai_job
    assert_good_sb_run(job, trace, "openai")
    assert job["models"] == dict.fromkeys(MODULES, OPENAI)
    requests = models["openai"].chat_requests()
    assert models["openai"].problems == [] and len(requests) >= len(trace)
    for request in requests:
        body = request["body"]
        assert body["response_format"]["type"] == "json_schema" and body["seed"] == 7
        assert request["headers"]["Authorization"] == f"Bearer {KEY}"
    assert all(row["options"] == {"temperature": 0, "seed": 7} for row in trace)
    # Fenced and prose answers came back and were read (the fake wraps goal, perception, action).
    assert any("```json" in t["raw_response"] for t in trace if t["module"] == "goal")
    assert any(t["raw_response"].startswith("The answer is") for t in trace
               if t["module"] == "perception")
    with server.client() as c:
        everything = (json.dumps(trace) + c.get(f"/api/jobs/{job['id']}").text
                      + c.get(f"/api/jobs/{job['id']}/events").text)
    assert KEY not in everything


def test_a_job_runs_on_an_ollama_server_with_normalised_coordinates(server, models,
                                                                      sb_drawing):
    job, trace = run_on(server, sb_drawing, OLLAMA)
    assert_good_sb_run(job, trace, "ollama")
    assert models["ollama"].problems == []
    assert all(row["options"] == {"coords": "norm1000", "max_side": 512, "temperature": 0,
                                  "seed": 1} for row in trace)
    perception = [t for t in trace if t["module"] == "perception" and t["ok"]]
    for row in perception:
        raw = json.loads(row["raw_response"])["point_2d"]
        assert "normalised to 0-1000" in row["prompt"]
        # The model answered in 0-1000 of a 512x384 image; the parsed point is in frame pixels.
        assert row["parsed"]["point_2d"] == pytest.approx([raw[0] * 0.64, raw[1] * 0.48],
                                                          abs=0.01)
    sizes = set()
    for request in models["ollama"].chat_requests():
        body = request["body"]
        assert body["stream"] is False and body["format"]["type"] == "object"
        assert body["options"] == {"temperature": 0, "seed": 1}
        for image in body["messages"][0].get("images", []):
            sizes.add(Image.open(io.BytesIO(base64.b64decode(image))).size)
    assert sizes == {(512, 384)}  # the 1024x768 drawing and the 640x480 frames, resized


def test_a_rerun_replays_the_recorded_answers_to_the_same_actions(server, models, openai_job):
    job, _ = openai_job
    asked_before = len(models["openai"].chat_requests())
    with server.client() as c:
        created = c.post(f"/api/jobs/{job['id']}/rerun")
        assert created.status_code == 202, created.text
        rerun = wait_for_job(c, created.json()["id"], 90)
        trace = model_calls(c.get(f"/api/jobs/{rerun['id']}/trace").json())
        events = c.get(f"/api/jobs/{rerun['id']}/events").text
    assert rerun["status"] == "succeeded", (rerun["reason"], rerun["error"])
    assert rerun["models"] == dict.fromkeys(MODULES, f"replay:{job['id']}")
    assert [s["action"] for s in rerun["steps"]] == [s["action"] for s in job["steps"]]
    assert {t["provider"] for t in trace} == {"replay"}
    assert len(models["openai"].chat_requests()) == asked_before  # no model was asked
    assert f'"rerun_of": "{job["id"]}"' in events


def test_a_rerun_can_swap_one_module(server, openai_job):
    job, _ = openai_job
    with server.client() as c:
        created = c.post(f"/api/jobs/{job['id']}/rerun",
                         json={"models": {"perception": "symbolic"}})
        assert created.status_code == 202, created.text
        rerun = wait_for_job(c, created.json()["id"], 90)
        trace = model_calls(c.get(f"/api/jobs/{rerun['id']}/trace").json())
    assert rerun["status"] == "succeeded", (rerun["reason"], rerun["error"])
    assert rerun["models"]["perception"] == "symbolic"
    assert {t["provider"] for t in trace if t["module"] == "perception"} == {"symbolic"}
    assert {t["provider"] for t in trace if t["module"] != "perception"} == {"replay"}


def test_a_down_server_fails_the_step_with_model_unavailable(server, sb_drawing):
    with server.client() as c:
        start = time.monotonic()
        job = wait_for_job(c, submit(c, sb_drawing, {"perception": "openai:down"}), 60)
        elapsed = time.monotonic() - start
        trace = c.get(f"/api/jobs/{job['id']}/trace").json()
    assert job["status"] == "failed" and job["reason"] == "model_unavailable", job
    assert job["steps"][0]["status"] == "failed"
    assert job["steps"][0]["reason"] == "model_unavailable"
    tried = [t for t in trace if t["module"] == "perception"]
    assert [t["attempt"] for t in tried] == [1, 2, 3, 4] and not any(t["ok"] for t in tried)
    assert "cannot reach" in tried[0]["validation_errors"][0]
    assert elapsed < 20


def test_a_hung_server_fails_within_the_deadline_and_the_api_stays_responsive(server,
                                                                              sb_drawing):
    with server.client() as c:
        job_id = submit(c, sb_drawing, {"action": "openai:hung"})
        health_ms, waited_for_action = [], None
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            t0 = time.perf_counter()
            assert c.get("/api/health").json()["status"] == "ok"
            health_ms.append((time.perf_counter() - t0) * 1000)
            job = c.get(f"/api/jobs/{job_id}").json()
            steps = job.get("steps") or []
            if waited_for_action is None and steps and steps[0].get("point_3d"):
                waited_for_action = time.monotonic()  # perception done: the action call began
            if job["status"] in ("failed", "succeeded"):
                break
            time.sleep(0.1)
        ended = time.monotonic()
        trace = c.get(f"/api/jobs/{job_id}/trace").json()
    assert job["status"] == "failed" and job["reason"] == "model_unavailable", job
    assert "2.5 s deadline" in job["error"]
    assert waited_for_action is not None and ended - waited_for_action < 2.5 + 1.5
    assert len(health_ms) >= 5 and max(health_ms) < 500, health_ms
    [action] = [t for t in trace if t["module"] == "action"]
    assert not action["ok"] and action["latency_ms"] >= 2400


def test_models_lists_configured_ids_and_reachability(server):
    with server.client() as c:
        listing = c.get("/api/models").json()
    by_id = {m["id"]: m for m in listing["models"]}
    assert by_id[OPENAI]["reachable"] and by_id[OPENAI]["served"]
    assert by_id[OLLAMA]["reachable"] and by_id[OLLAMA]["options"]["coords"] == "norm1000"
    assert by_id["openai:down"]["reachable"] is False
    assert by_id["openai:hung"]["reachable"] is False
    assert KEY not in json.dumps(listing)


def test_the_trace_exports_as_opentelemetry_genai_spans(server, openai_job):
    job, trace = openai_job
    with server.client() as c:
        otel = c.get(f"/api/jobs/{job['id']}/trace", params={"format": "otel"}).json()
    [resource] = otel["resourceSpans"]
    spans = resource["scopeSpans"][0]["spans"]
    assert {s["traceId"] for s in spans} == {job["id"]}
    [root] = [s for s in spans if "parentSpanId" not in s]
    steps = [s for s in spans if s.get("parentSpanId") == root["spanId"]
             and s["name"].startswith("step ")]
    calls = [s for s in spans if s["name"].startswith("chat ")]
    assert len(steps) == 2 and len(calls) == len(trace)
    step_ids = {s["spanId"] for s in steps}
    for span, row in zip(calls, trace, strict=True):
        attrs = {a["key"]: next(iter(a["value"].values())) for a in span["attributes"]}
        assert attrs["gen_ai.operation.name"] == "chat"
        assert attrs["gen_ai.request.model"] == "qwen2.5-vl-32b-instruct"
        assert attrs["gen_ai.provider.name"] == "openai"
        assert int(attrs["gen_ai.usage.input_tokens"]) == row["tokens_in"] > 0
        assert int(attrs["gen_ai.usage.output_tokens"]) == row["tokens_out"] > 0
        assert attrs["actflex.module"] == row["module"]
        assert int(attrs["gen_ai.request.seed"]) == 7
        assert float(attrs["gen_ai.request.temperature"]) == 0.0
        parent_is_step = span["parentSpanId"] in step_ids
        assert parent_is_step == (row["step_index"] is not None)
        assert int(span["endTimeUnixNano"]) >= int(span["startTimeUnixNano"])
    assert root["status"]["code"] == 1
