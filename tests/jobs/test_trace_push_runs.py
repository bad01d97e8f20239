"""The live trace push inside a worker's runs, against an OTLP/HTTP receiver on 127.0.0.1:
off without an endpoint (the SDK is never loaded), and one trace for a job that a second
worker resumes after a person answered."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import pytest
from conftest import free_port

from app.bench.inprocess import SYMBOLIC
from app.bench.trace_push import Receiver
from app.jobs import tracing
from app.jobs.runner import run_job
from app.jobs.telemetry import span_id
from app.sim.cad import render_exploded
from app.sim.products import SB
from app.store import queries as q
from app.store import questions

OFF = """
import os, sys
from app.jobs import runner, tracing, worker
from app.main import create_app
assert not tracing.wanted() and tracing.start() is None
assert type(tracing.for_job("j")) is tracing.JobTrace
os.environ["OTEL_EXPORTER_OTLP_ENDPOINT"] = "http://127.0.0.1:9"
os.environ["OTEL_SDK_DISABLED"] = "true"
assert tracing.start() is None
print(sorted(m for m in sys.modules if m.startswith("opentelemetry.sdk")))
"""


def test_without_an_endpoint_the_push_is_off_and_the_sdk_never_loaded():
    env = {k: v for k, v in os.environ.items() if not k.startswith("OTEL_")}
    out = subprocess.run([sys.executable, "-c", OFF], env=env, capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


@pytest.fixture
def receiver(monkeypatch):
    receiver = Receiver(keep=True)
    monkeypatch.setenv("OTEL_EXPORTER_OTLP_ENDPOINT", receiver.url)
    assert tracing.start() is not None
    yield receiver
    tracing.shutdown()
    receiver.stop()


def test_a_job_resumed_by_another_worker_continues_one_trace(store, receiver):
    db, settings, registry = store
    job = q.create_job(db, cad_bytes=render_exploded(SB), media_type="image/png", task=SB.task,
                       robot="panda", scene="SB", placement={}, models=SYMBOLIC,
                       scene_options={"missing": ["cell"]})
    first = q.claim_job(db, "worker-1", 600, 3)
    assert run_job(db, settings, registry, first, "worker-1", threading.Event()) == "paused"
    after_first = len(receiver.kept)  # flushed when the run ended
    [prompt] = questions.list_prompts(db, job.id)
    questions.answer_prompt(db, job.id, prompt.id, "skip")
    second = q.claim_job(db, "worker-2", 600, 3)
    assert run_job(db, settings, registry, second, "worker-2", threading.Event()) == "succeeded"
    spans = receiver.kept
    assert 0 < after_first < len(spans)
    assert {s.trace_id.hex() for s in spans} == {job.id}
    roots = [s for s in spans if not s.parent_span_id]
    assert [r.span_id.hex() for r in roots] == [span_id(job.id, "job")]  # sent once, at the end
    root = roots[0].span_id
    steps = [s for s in spans[:after_first] if s.name.startswith("step ")]
    assert [s.name for s in steps] == ["step 0: Remove the blue lid",
                                       "step 1: Remove the green cell"]
    assert all(s.parent_span_id == root for s in steps)  # the root of before it was sent
    waited = {a.key: a.value.string_value for a in steps[1].attributes}
    assert (waited["actflex.step.status"], waited["actflex.step.reason"]) == \
        ("waiting", "missing_part")
    # The second worker's spans (the camera's look after the skip, the job) join the trace.
    assert [s.name for s in spans[after_first:]][-1] == "disassembly job SB on panda"
    assert all(s.parent_span_id == root for s in spans[after_first:-1])
    ended = q.get_job(db, job.id)
    attrs = {a.key: a.value for a in roots[0].attributes}
    assert attrs["actflex.job.status"].string_value == "succeeded"
    assert attrs["actflex.calls.count"].int_value == ended.result["model_calls"]["calls"] > 0


def test_a_collector_that_is_down_holds_neither_a_job_nor_the_worker_long(monkeypatch):
    """Nothing listens at the endpoint: the exporter would retry for 10 s at each job's end
    (7-8 s more per SB job, measured); the end of a run waits FLUSH_WAIT_S at most, the end
    of the process SHUTDOWN_WAIT_S, and the spans are dropped, not the job."""
    monkeypatch.setenv("OTEL_EXPORTER_OTLP_ENDPOINT", f"http://127.0.0.1:{free_port()}")
    assert tracing.start() is not None
    try:
        run = tracing.for_job("0" * 31 + "1")
        run.step_started(0, "Remove the blue lid")
        started = time.perf_counter()
        run.run_ended("paused", lambda: (None, None))
        assert time.perf_counter() - started < tracing.FLUSH_WAIT_S + 0.3
    finally:
        started = time.perf_counter()
        tracing.shutdown()
    assert time.perf_counter() - started < tracing.SHUTDOWN_WAIT_S + 0.5
