"""The live trace push end to end: a real server and worker with OTEL_EXPORTER_OTLP_ENDPOINT
pointed at Arize Phoenix (started here on 127.0.0.1, offline, telemetry off), real SB jobs
with two modules on a fake OpenAI-compatible server, and the spans read back through
Phoenix's own REST API: parent links, names, the GenAI attributes and the job's call totals;
a max_tokens cut shows as finish reason "length" in the push, the pull export and the rows."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import time
from collections import Counter

import httpx
import pytest
from conftest import free_ports
from fake_model_servers import FakeModelServer
from support import model_calls, wait_for_job
from test_provider_jobs import submit

from app.jobs.telemetry import span_id

PROJECT = "actflex-e2e"  # named by the x-project-name header (OTEL_EXPORTER_OTLP_HEADERS)
OPENAI = "openai:qwen-vl"
CUT = "openai:qwen-vl-cut"  # the same server with max_tokens 8: every answer is cut short
SERVED = "qwen-vl-2026-12-01"  # the model the fake server says it ran
CACHED = 100
PRICE = {"input": 0.5, "output": 1.5, "cached_input": 0.25}
SYMBOLIC = {m: "symbolic" for m in ("goal", "entity", "perception", "matching", "action")}


@pytest.fixture(scope="module")
def phoenix(tmp_path_factory):
    """Phoenix serving on loopback ports of its own, its store in a temporary folder."""
    if importlib.util.find_spec("phoenix") is None:
        pytest.skip("arize-phoenix is not installed (the dev extra)")
    port, grpc_port = free_ports(2)
    work = tmp_path_factory.mktemp("phoenix")
    env = {**os.environ, "PHOENIX_PORT": str(port), "PHOENIX_GRPC_PORT": str(grpc_port),
           "PHOENIX_HOST": "127.0.0.1", "PHOENIX_WORKING_DIR": str(work),
           "PHOENIX_TELEMETRY_ENABLED": "false"}
    log = open(work / "phoenix.log", "wb")
    proc = subprocess.Popen([sys.executable, "-m", "phoenix.server.main", "serve"], env=env,
                            stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        _wait_healthy(proc, url, work / "phoenix.log")
        yield url
    finally:
        proc.kill()  # its store is a temporary folder: nothing to shut down cleanly
        proc.wait(10)
        log.close()


def _wait_healthy(proc: subprocess.Popen, url: str, log_path) -> None:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            pytest.skip(f"Phoenix did not start: {log_path.read_text()[-1500:]}")
        try:
            if httpx.get(f"{url}/healthz", timeout=1).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    pytest.fail(f"Phoenix was not healthy after 60 s: {log_path.read_text()[-1500:]}")


@pytest.fixture(scope="module")
def model_server():
    server = FakeModelServer("openai", reports_model=SERVED, cached_tokens=CACHED).start()
    yield server
    server.stop()


@pytest.fixture(scope="module")
def server(server_factory, phoenix, model_server):
    return server_factory(
        ACTFLEX_WORKERS="1", OTEL_EXPORTER_OTLP_ENDPOINT=phoenix,
        OTEL_EXPORTER_OTLP_HEADERS=f"x-project-name={PROJECT}",
        OTEL_SERVICE_NAME="actflex-e2e", OTEL_BSP_SCHEDULE_DELAY="200",
        ACTFLEX_OPENAI_BASE_URL=model_server.url, ACTFLEX_MODEL_BACKOFF_S="0.1",
        ACTFLEX_MODEL_OPTIONS=json.dumps({CUT: {"max_tokens": 8}}),
        ACTFLEX_MODEL_PRICES=json.dumps({OPENAI: PRICE, CUT: PRICE}))


def run(server, drawing: bytes, models: dict[str, str]) -> tuple[dict, list[dict], dict]:
    """An SB job (four calls a step), waited for; the job, its trace rows and pull export."""
    with server.client() as c:
        job = wait_for_job(c, submit(c, drawing, {**SYMBOLIC, **models}), 60)
        trace = c.get(f"/api/jobs/{job['id']}/trace").json()
        pulled = c.get(f"/api/jobs/{job['id']}/trace", params={"format": "otel"}).json()
    return job, trace, pulled


def phoenix_spans(url: str, trace_id: str, settle_s: float = 1.0) -> list[dict]:
    """The trace's spans as Phoenix stores them, once its root is in and no more arrive."""
    deadline, seen, stable_since = time.monotonic() + 20, -1, None
    while time.monotonic() < deadline:
        spans = [s for s in _all_spans(url) if s["context"]["trace_id"] == trace_id]
        has_root = any(s["parent_id"] is None for s in spans)
        if has_root and len(spans) == seen:
            if time.monotonic() - stable_since >= settle_s:
                return spans
        else:
            seen, stable_since = len(spans), time.monotonic()
        time.sleep(0.3)
    raise AssertionError(f"Phoenix has {seen} spans of trace {trace_id} and no settled root")


def _all_spans(url: str) -> list[dict]:
    spans, cursor = [], None
    while True:
        params = {"limit": 1000, **({"cursor": cursor} if cursor else {})}
        page = httpx.get(f"{url}/v1/projects/{PROJECT}/spans", params=params, timeout=10)
        if page.status_code == 404:  # no span has reached the project yet
            return []
        page.raise_for_status()
        body = page.json()
        spans += body["data"]
        cursor = body.get("next_cursor")
        if not cursor:
            return spans


@pytest.fixture(scope="module")
def pushed(server, phoenix, sb_drawing):
    job, trace, pulled = run(server, sb_drawing, {"perception": OPENAI, "action": OPENAI})
    return job, trace, pulled, phoenix_spans(phoenix, job["id"])


def test_a_jobs_spans_arrive_in_phoenix_with_their_parents(pushed):
    job, trace, _pulled, spans = pushed
    assert job["status"] == "succeeded", (job["reason"], job["error"])
    by_id = {s["context"]["span_id"]: s for s in spans}
    [root] = [s for s in spans if s["parent_id"] is None]
    assert root["context"]["span_id"] == span_id(job["id"], "job")
    assert root["name"] == "disassembly job SB on panda" and root["status_code"] == "OK"
    steps = sorted((s for s in spans if s["name"].startswith("step ")), key=lambda s: s["name"])
    assert [s["parent_id"] for s in steps] == [root["context"]["span_id"]] * 2
    assert [s["attributes"]["actflex.step.status"] for s in steps] == ["succeeded"] * 2
    [submitted] = [s for s in spans if s["name"] == "job submitted"]  # the API's own span
    assert submitted["parent_id"] == root["context"]["span_id"]
    calls = [s for s in spans if s["name"].startswith("chat ")]
    rows = model_calls(trace)
    assert sorted(int(s["attributes"]["actflex.call.id"]) for s in calls) == \
        sorted(r["id"] for r in rows)
    for span in calls:  # model call -> step -> job
        row = next(r for r in rows if r["id"] == int(span["attributes"]["actflex.call.id"]))
        parent = by_id[span["parent_id"]]
        if row["step_index"] is None:
            assert parent is root
        else:
            assert parent["attributes"]["actflex.step.index"] == row["step_index"]
            assert by_id[parent["parent_id"]] is root
    motions = [s for s in spans if s["name"].startswith("motion ")]
    assert {m["name"] for m in motions} >= {"motion approach", "motion descend", "motion lift",
                                            "motion transit", "motion release", "motion retreat"}
    assert all(by_id[m["parent_id"]] in steps for m in motions)
    plans = [s for s in spans if s["name"].startswith("plan ")]
    assert plans and all(by_id[p["parent_id"]] in motions for p in plans)


def test_model_call_spans_carry_the_genai_attributes(pushed):
    _job, trace, _pulled, spans = pushed
    rows = {r["id"]: r for r in model_calls(trace)}
    served = [s for s in spans if s["name"] == "chat qwen-vl"]
    assert {rows[int(s["attributes"]["actflex.call.id"])]["module"] for s in served} == \
        {"perception", "action"}
    for span in served:
        attrs, row = span["attributes"], rows[int(span["attributes"]["actflex.call.id"])]
        assert span["span_kind"] == "LLM" and span["status_code"] == "OK"
        assert attrs["gen_ai.provider.name"] == attrs["gen_ai.system"] == "openai"
        assert attrs["gen_ai.operation.name"] == "chat"
        assert attrs["gen_ai.request.model"] == "qwen-vl"
        assert attrs["gen_ai.response.model"] == SERVED == row["response_model"]
        assert attrs["gen_ai.response.finish_reasons"] == ["stop"]
        assert attrs["gen_ai.usage.input_tokens"] == row["tokens_in"] > CACHED
        assert attrs["gen_ai.usage.output_tokens"] == row["tokens_out"] > 0
        assert attrs["gen_ai.usage.cache_read.input_tokens"] == CACHED == row["tokens_cached"]
        cost = ((row["tokens_in"] - CACHED) * 0.5 + CACHED * 0.25 + row["tokens_out"] * 1.5) / 1e6
        assert attrs["actflex.call.cost"] == pytest.approx(cost) == row["cost"]
    symbolic = [s for s in spans if s["name"] == "chat symbolic"]
    assert symbolic and all(s["attributes"]["gen_ai.provider.name"] == "actflex.symbolic"
                            for s in symbolic)


def test_the_job_span_sums_the_calls_as_the_result_and_the_pull_export_do(pushed):
    job, trace, pulled, spans = pushed
    rows = model_calls(trace)
    totals = job["result"]["model_calls"]
    assert totals["calls"] == len(rows)
    assert totals["tokens_in"] == sum(r["tokens_in"] or 0 for r in rows)
    assert totals["cost"] == pytest.approx(sum(r["cost"] or 0 for r in rows))
    assert totals["by_module"]["perception"]["calls"] == \
        sum(r["module"] == "perception" for r in rows)
    assert totals["by_module"]["goal"]["cost"] is None  # symbolic: no tokens, no price
    [root] = [s for s in spans if s["parent_id"] is None]
    [pull_root] = [s for s in pulled["resourceSpans"][0]["scopeSpans"][0]["spans"]
                   if "parentSpanId" not in s]
    pull_attrs = {a["key"]: next(iter(a["value"].values())) for a in pull_root["attributes"]}
    push_attrs = root["attributes"]
    assert push_attrs["actflex.calls.count"] == totals["calls"] == int(
        pull_attrs["actflex.calls.count"])
    assert push_attrs["gen_ai.usage.input_tokens"] == totals["tokens_in"]
    assert push_attrs["actflex.calls.cost"] == pytest.approx(totals["cost"])
    assert float(pull_attrs["actflex.calls.cost"]) == pytest.approx(totals["cost"])
    assert push_attrs["actflex.calls.perception.calls"] == \
        totals["by_module"]["perception"]["calls"]
    assert {k for k in push_attrs if k.startswith("actflex.calls.")} == \
        {k for k in pull_attrs if k.startswith("actflex.calls.")}


def test_a_max_tokens_cut_shows_finish_reason_length(server, phoenix, sb_drawing):
    job, trace, pulled = run(server, sb_drawing, {"action": CUT})
    assert job["status"] == "failed" and job["reason"] == "invalid_model_output", job
    cut = [r for r in trace if r["module"] == "action"]
    # Three asks (two re-asks) in each of the step's two attempts, every answer cut short.
    assert len(cut) == 6 and all(r["finish_reason"] == "length" and not r["ok"] for r in cut)
    assert all(r["tokens_out"] == 8 for r in cut)
    pull_reasons = [next(a["value"] for a in s["attributes"]
                         if a["key"] == "gen_ai.response.finish_reasons")
                    for s in pulled["resourceSpans"][0]["scopeSpans"][0]["spans"]
                    if s["name"] == "chat qwen-vl-cut"]
    assert pull_reasons == [{"arrayValue": {"values": [{"stringValue": "length"}]}}] * 6
    spans = phoenix_spans(phoenix, job["id"])
    pushed = [s for s in spans if s["name"] == "chat qwen-vl-cut"]
    assert len(pushed) == 6
    assert all(s["attributes"]["gen_ai.response.finish_reasons"] == ["length"]
               and s["status_code"] == "ERROR" for s in pushed)
    [root] = [s for s in spans if s["parent_id"] is None]
    assert root["status_code"] == "ERROR"
    assert root["attributes"]["actflex.job.reason"] == "invalid_model_output"


def test_a_parked_job_the_api_cancels_gets_its_span_from_the_api(server, phoenix, sb_drawing):
    with server.client() as c:
        job_id = submit(c, sb_drawing, SYMBOLIC, scene_options=json.dumps({"missing": ["cell"]}))
        wait_for_job(c, job_id, 60, states=("paused",))
        assert c.post(f"/api/jobs/{job_id}/cancel").json()["status"] == "cancelled"
    spans = phoenix_spans(phoenix, job_id)
    [root] = [s for s in spans if s["parent_id"] is None]
    assert root["attributes"]["actflex.job.status"] == "cancelled"
    assert root["status_code"] == "UNSET"  # cancelled: neither a success nor a failure
    steps = [s for s in spans if s["name"].startswith("step ")]
    assert len(steps) == 2 and all(s["parent_id"] == root["context"]["span_id"] for s in steps)
    assert root["attributes"]["actflex.calls.count"] == \
        sum(s["name"].startswith("chat ") for s in spans)

def test_the_push_and_the_pull_export_say_the_same(pushed):
    """The same spans by name, and each model call with the same attributes, whether the
    worker pushed them or the API built them from the store afterwards."""
    _job, _trace, pulled, spans = pushed
    exported = pulled["resourceSpans"][0]["scopeSpans"][0]["spans"]
    assert Counter(s["name"] for s in exported) == \
        Counter(s["name"] for s in spans if s["name"] != "job submitted")
    by_call = {int(_attrs(s)["actflex.call.id"]): _attrs(s) for s in exported
               if s["name"].startswith("chat ")}
    for span in (s for s in spans if s["name"].startswith("chat ")):
        pushed_attrs = span["attributes"]
        pulled_attrs = by_call[int(pushed_attrs["actflex.call.id"])]
        assert {k for k in pushed_attrs if not k.startswith(PHOENIX_OWN)} == set(pulled_attrs)
        assert pushed_attrs["gen_ai.input.messages"] == pulled_attrs["gen_ai.input.messages"]


# What Phoenix adds to a span's attributes, read off the GenAI ones: OpenInference's names.
PHOENIX_OWN = ("llm.", "input.", "output.", "openinference.")


def _attrs(span: dict) -> dict:
    return {a["key"]: next(iter(a["value"].values())) for a in span["attributes"]}
