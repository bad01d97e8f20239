"""Model providers against real HTTP servers on 127.0.0.1: wire formats, answer checking,
coordinate conventions, faults (5xx, 429, hangs, refused ports, oversized replies) and replay.

Each test drives `ModuleCaller` (the recorder every pipeline call goes through) with the
registry the service builds from its settings, so what is asserted is what a job would see.
"""

from __future__ import annotations

import base64
import io
import json
import time

import numpy as np
import pytest
from conftest import free_port
from fake_model_servers import FakeModelServer
from PIL import Image

from app.config import Settings
from app.errors import ActFlexError, InvalidModelOutput, ModelUnavailable
from app.llm.base import ModelOptions, ModuleRequest
from app.llm.recorder import ModuleCaller
from app.llm.registry import Registry, build_registry
from app.llm.replay import ReplayProvider
from app.pipeline import prompting
from app.pipeline.job import image_input
from app.pipeline.schemas import Entity, Keypoint

KEY = "sk-test-do-not-leak-4711"
MODEL = "openai:vl-test"


@pytest.fixture
def frame():
    """A 640x480 camera-like image with a blue lid centred at (400, 300)."""
    rgb = np.full((480, 640, 3), 180, np.uint8)
    rgb[250:350, 340:460] = (40, 70, 210)
    return image_input(rgb)


@pytest.fixture
def openai():
    server = FakeModelServer("openai", api_key=KEY, served=("vl-test",)).start()
    yield server
    server.stop()


@pytest.fixture
def ollama():
    server = FakeModelServer("ollama", served=("qwen2.5vl:7b",)).start()
    yield server
    server.stop()


def make_caller(openai_url: str | None = None, ollama_url: str | None = None,
                options: dict | None = None, **settings):
    settings = {"model_backoff_s": 0.05, "model_deadline_s": 5.0, **settings}
    config = Settings(openai_base_url=openai_url, openai_api_key=KEY,
                      ollama_base_url=ollama_url or "http://127.0.0.1:9",
                      model_options=options or {}, **settings)
    rows: list[dict] = []
    caller = ModuleCaller(registry=build_registry(config), retries=2,
                          sink=lambda row: rows.append(row) or len(rows))
    return caller, rows


def entity(caller, model_id=MODEL):
    return caller.call(module="entity", model_id=model_id, schema=Entity, step_index=0,
                       prompt=prompting.render("entity", step="Remove the blue lid"))


def perceive(caller, frame, model_id=MODEL):
    def inside(kp: Keypoint, _view):
        u, v = kp.point_2d
        return None if 0 <= u < 640 and 0 <= v < 480 else f"{kp.point_2d} is outside the image"

    prompt = prompting.render("perception", name="lid", color="blue", type="lid", width=640,
                              height=480)
    return caller.call(module="perception", model_id=model_id, schema=Keypoint, prompt=prompt,
                       images=[frame], step_index=0, check=inside,
                       context={"target": {"name": "lid", "color": "blue", "type": "lid"}})


# ---- wire formats ----------------------------------------------------------------------


def test_openai_request_has_the_image_the_schema_the_options_and_the_key(openai, frame):
    caller, rows = make_caller(openai.url, options={MODEL: {"temperature": 0, "seed": 7}})
    kp = perceive(caller, frame)
    assert kp.point_2d == pytest.approx((399.5, 299.5), abs=1)
    [request] = openai.chat_requests()
    body, headers = request["body"], request["headers"]
    text, image = body["messages"][0]["content"]
    assert text["type"] == "text" and "blue lid" in text["text"]
    assert image["image_url"]["url"] == ("data:image/png;base64,"
                                         + base64.b64encode(frame.png).decode())
    schema = body["response_format"]["json_schema"]["schema"]
    assert body["response_format"]["type"] == "json_schema" and "point_2d" in schema["properties"]
    assert body["temperature"] == 0 and body["seed"] == 7 and body["stream"] is False
    assert headers["Authorization"] == f"Bearer {KEY}"
    [row] = rows
    assert row["ok"] and row["image_hashes"] == [frame.sha256] and row["tokens_in"] > 0
    assert KEY not in json.dumps(rows) and openai.problems == []


def test_ollama_request_has_base64_images_the_schema_as_format_and_options(ollama, frame):
    caller, rows = make_caller(ollama_url=ollama.url,
                               options={"ollama": {"temperature": 0, "seed": 1}})
    kp = perceive(caller, frame, "ollama:qwen2.5vl:7b")
    assert kp.point_2d == pytest.approx((399.5, 299.5), abs=1)
    [request] = ollama.chat_requests()
    body = request["body"]
    assert request["path"] == "/api/chat" and body["stream"] is False
    assert body["messages"][0]["images"] == [base64.b64encode(frame.png).decode()]
    assert body["format"]["properties"]["point_2d"] and body["model"] == "qwen2.5vl:7b"
    assert body["options"] == {"temperature": 0, "seed": 1}
    assert rows[0]["provider"] == "ollama" and rows[0]["tokens_out"] > 0


@pytest.mark.parametrize("coords, max_side, sent", [("pixels", 320, (320, 240)),
                                                    ("norm1000", None, (640, 480)),
                                                    ("norm1", 400, (400, 300))])
def test_coordinates_come_back_in_original_pixels(ollama, frame, coords, max_side, sent):
    ollama.coords = coords
    model = "ollama:qwen2.5vl:7b"
    caller, rows = make_caller(ollama_url=ollama.url,
                               options={model: {"coords": coords, "max_side": max_side}})
    kp = perceive(caller, frame, model)
    assert kp.point_2d == pytest.approx((399.5, 299.5), abs=1.5)
    assert kp.bbox_2d == pytest.approx((340, 250, 460, 350), abs=2)
    [request] = ollama.chat_requests()
    image = Image.open(io.BytesIO(base64.b64decode(request["body"]["messages"][0]["images"][0])))
    assert image.size == sent
    raw = json.loads(rows[0]["raw_response"])["point_2d"]
    expected_raw = {"pixels": 199.5, "norm1000": 624.2, "norm1": 0.624}[coords]
    assert raw[0] == pytest.approx(expected_raw, rel=0.01)
    assert "Note:" in rows[0]["prompt"] and rows[0]["image_hashes"] == [frame.sha256]


# ---- answers are checked -----------------------------------------------------------------


@pytest.mark.parametrize("answer", ['Sure.\n```json\n{"name": "lid", "color": "blue"}\n```',
                                    'I think {"name": "lid", "color": "blue"} is right.'],
                         ids=["fenced", "prose"])
def test_fenced_and_prose_answers_are_accepted(openai, answer):
    openai.script = [{"text": answer}]
    caller, rows = make_caller(openai.url)
    assert entity(caller).name == "lid"
    assert rows[0]["raw_response"] == answer and rows[0]["parsed"]["color"] == "blue"


def test_invalid_json_is_re_asked_then_fails_with_every_raw_answer_kept(openai):
    openai.script = [{"text": "{not json"}, {"text": "name: lid"}, {"text": "```\n{,}\n```"}]
    caller, rows = make_caller(openai.url)
    with pytest.raises(InvalidModelOutput) as failure:
        entity(caller)
    assert failure.value.reason == "invalid_model_output"
    assert [r["raw_response"] for r in rows] == ["{not json", "name: lid", "```\n{,}\n```"]
    assert [r["attempt"] for r in rows] == [1, 2, 3] and not any(r["ok"] for r in rows)
    second = openai.chat_requests()[1]["body"]["messages"][0]["content"]
    assert "rejected" in second


def test_a_schema_valid_but_impossible_point_is_re_asked_with_the_reason(openai, frame):
    openai.script = [{"text": '{"point_2d": [900, 700], "label": "lid"}'}]
    caller, rows = make_caller(openai.url)
    kp = perceive(caller, frame)
    assert [r["ok"] for r in rows] == [False, True]
    assert "outside the image" in rows[0]["validation_errors"][0]
    assert rows[0]["parsed"]["point_2d"] == [900, 700]
    retry_prompt = openai.chat_requests()[1]["body"]["messages"][0]["content"][0]["text"]
    assert "outside the image" in retry_prompt and kp.point_2d[0] == pytest.approx(399.5, abs=1)


# ---- faults --------------------------------------------------------------------------------


def test_a_500_is_retried_and_both_attempts_are_in_the_trace(openai):
    openai.script = [{"status": 500, "error": "CUDA out of memory"}]
    caller, rows = make_caller(openai.url)
    assert entity(caller).name == "lid"
    assert [(r["attempt"], r["ok"]) for r in rows] == [(1, False), (2, True)]
    assert rows[0]["validation_errors"][0].startswith("model_unavailable: HTTP 500")
    assert "CUDA out of memory" in rows[0]["validation_errors"][1]
    assert len(openai.chat_requests()) == 2


def test_a_429_waits_as_long_as_retry_after_says(openai):
    openai.script = [{"status": 429, "retry_after": 1}]
    caller, rows = make_caller(openai.url)
    assert entity(caller).name == "lid"
    first, second = openai.chat_requests()
    assert second["at"] - first["at"] >= 0.95
    assert "HTTP 429" in rows[0]["validation_errors"][0] and rows[1]["ok"]


def test_a_retry_after_past_the_deadline_gives_up_at_once(openai):
    openai.script = [{"status": 429, "retry_after": 60}]
    caller, rows = make_caller(openai.url, model_deadline_s=3.0)
    start = time.monotonic()
    with pytest.raises(ModelUnavailable, match="past the deadline"):
        entity(caller)
    assert time.monotonic() - start < 1.0 and len(rows) == 1


def test_a_4xx_is_not_retried(openai):
    openai.script = [{"status": 404, "error": "model 'vl-test' not found"}]
    caller, rows = make_caller(openai.url)
    with pytest.raises(ModelUnavailable, match="HTTP 404"):
        entity(caller)
    assert len(openai.chat_requests()) == 1 and len(rows) == 1


def test_a_wrong_api_key_is_refused_without_retrying(openai):
    openai.api_key = "another-key"
    caller, rows = make_caller(openai.url)
    with pytest.raises(ModelUnavailable, match="HTTP 401"):
        entity(caller)
    assert len(openai.chat_requests()) == 1 and KEY not in json.dumps(rows)


def test_a_hung_server_fails_the_call_at_the_deadline():
    hung = FakeModelServer("openai", hang=True).start()
    try:
        caller, rows = make_caller(hung.url, model_deadline_s=1.5)
        start = time.monotonic()
        with pytest.raises(ModelUnavailable, match="deadline") as failure:
            entity(caller)
        elapsed = time.monotonic() - start
    finally:
        hung.stop()
    assert 1.4 <= elapsed <= 2.5 and failure.value.reason == "model_unavailable"
    assert len(rows) == 1 and "1.5 s deadline" in rows[0]["validation_errors"][0]


def test_a_refused_port_fails_after_the_retries():
    caller, rows = make_caller(f"http://127.0.0.1:{free_port()}/v1")
    start = time.monotonic()
    with pytest.raises(ModelUnavailable, match="gave up after 4 attempt"):
        entity(caller)
    assert time.monotonic() - start < 2.0
    assert [r["attempt"] for r in rows] == [1, 2, 3, 4]
    assert all("cannot reach" in r["validation_errors"][0] for r in rows)


def test_an_oversized_answer_is_cut_off_and_not_retried(openai):
    openai.script = [{"oversize": 200_000}]
    caller, rows = make_caller(openai.url, model_max_response_bytes=50_000)
    with pytest.raises(ModelUnavailable, match="50000-byte limit"):
        entity(caller)
    assert len(openai.chat_requests()) == 1 and len(rows) == 1


def test_a_server_refusing_json_schema_gets_json_object_from_then_on(frame):
    server = FakeModelServer("openai", refuse_schema=True).start()
    try:
        caller, rows = make_caller(server.url)
        assert entity(caller).name == "lid"
        assert entity(caller).name == "lid"
        formats = [r["body"]["response_format"]["type"] for r in server.chat_requests()]
    finally:
        server.stop()
    assert formats == ["json_schema", "json_object", "json_object"]
    assert [r["ok"] for r in rows] == [False, True, True]


# ---- configuration -------------------------------------------------------------------------


def test_model_options_are_checked_when_the_registry_is_built():
    with pytest.raises(ValueError, match="coords"):
        build_registry(Settings(model_options={"ollama:x": {"coords": "inches"}}))
    with pytest.raises(ValueError, match="unknown provider"):
        build_registry(Settings(model_options={"vllm:x": {}}))
    registry = build_registry(Settings(model_options={"ollama": {"temperature": 0.2},
                                                      "ollama:x": {"seed": 3}}))
    assert registry.options("ollama:x") == ModelOptions(temperature=0.2, seed=3)
    assert registry.options("ollama:y") == ModelOptions(temperature=0.2)


# ---- replay ---------------------------------------------------------------------------------


def test_replay_answers_by_module_step_and_occurrence_and_repeats_failures():
    def row(module, step, attempt, ok, raw=None, parsed=None, errors=None):
        return {"module": module, "step_index": step, "attempt": attempt, "ok": ok,
                "raw_response": raw, "parsed": parsed, "validation_errors": errors}

    rows = [row("entity", 0, 1, False, raw="junk", errors=["bad"]),
            row("entity", 0, 2, True, raw="x", parsed={"name": "lid"}),
            row("entity", 0, 1, True, raw="y", parsed={"name": "cell"}),
            row("perception", 1, 1, False, errors=["part_not_found: no green pixels"])]
    replay = Registry([ReplayProvider(lambda job_id: rows)])
    provider, model = replay.resolve("replay:job1")

    def ask(module, step, occurrence):
        request = ModuleRequest(module=module, prompt="", images=[], schema={},
                                step_index=step, occurrence=occurrence)
        return provider.execute(request, model).text

    assert json.loads(ask("entity", 0, 0)) == {"name": "lid"}
    assert json.loads(ask("entity", 0, 1)) == {"name": "cell"}
    with pytest.raises(ActFlexError) as refused:
        ask("perception", 1, 0)
    assert refused.value.reason == "part_not_found"
    with pytest.raises(ModelUnavailable) as missing:
        ask("action", 0, 0)
    assert missing.value.reason == "replay_missing"


# ---- the API on a real server (no workers) -----------------------------------------------------


def test_models_endpoint_says_which_endpoints_answer_and_bad_ids_are_refused(
        server_factory, openai, sb_drawing):
    down = f"http://127.0.0.1:{free_port()}/v1"
    ollama_url = f"http://127.0.0.1:{free_port()}"
    server = server_factory(
        ACTFLEX_WORKERS="0", ACTFLEX_OPENAI_BASE_URL=openai.url, ACTFLEX_OPENAI_API_KEY=KEY,
        ACTFLEX_OLLAMA_BASE_URL=ollama_url,
        ACTFLEX_MODEL_OPTIONS=json.dumps({MODEL: {"seed": 1}, "openai:gone": {"base_url": down}}))
    with server.client() as client:
        listing = client.get("/api/models").json()
        by_id = {m["id"]: m for m in listing["models"]}
        assert by_id[MODEL]["reachable"] and by_id[MODEL]["served"]
        assert by_id[MODEL]["options"] == {"seed": 1}
        assert by_id["openai:gone"]["reachable"] is False and by_id["symbolic"]["reachable"]
        endpoints = {(e["provider"], e["url"]): e for e in listing["endpoints"]}
        assert endpoints[("openai", openai.url)]["models"] == ["vl-test"]
        assert not endpoints[("ollama", ollama_url)]["reachable"]
        assert listing["defaults"]["perception"] == "symbolic"
        assert KEY not in json.dumps(listing)

        form = {"task": "Disassemble the battery pack", "robot": "panda", "scene": "SB"}
        files = {"cad_image": ("sb.png", sb_drawing, "image/png")}
        for models, detail in ((({"perception": "openai:"}), "name the model"),
                               ({"perception": "replay:nope"}, "no job nope"),
                               ({"perception": "mystery:x"}, "unknown model provider")):
            refused = client.post("/api/jobs", data={**form, "models": json.dumps(models)},
                                  files=files)
            assert refused.status_code == 422 and detail in refused.json()["detail"]
        queued = client.post("/api/jobs", data={**form, "models": json.dumps(
            {"default": MODEL, "goal": "symbolic"})}, files=files)
        job = client.get(f"/api/jobs/{queued.json()['id']}").json()
        assert job["models"] == {"goal": "symbolic", "entity": MODEL, "perception": MODEL,
                                 "matching": MODEL, "action": MODEL}
        assert client.post(f"/api/jobs/{job['id']}/rerun").status_code == 409
        assert client.post("/api/jobs/nope/rerun").status_code == 404
