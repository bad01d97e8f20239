"""Traces pushed live to an OTLP/HTTP collector (Phoenix, Langfuse, Jaeger, an OpenTelemetry
Collector) through opentelemetry-sdk, as the job runs: a step's span ends when the step does,
a model call's span when its trace row is stored, the cell's motions when the step reports
its outcome, and the job's span when the job ends.

On only when OTEL_EXPORTER_OTLP_ENDPOINT (or its _TRACES_ form) is set; the SDK reads that
and the other standard variables (OTEL_EXPORTER_OTLP_HEADERS, OTEL_SERVICE_NAME,
OTEL_RESOURCE_ATTRIBUTES, OTEL_BSP_*, OTEL_TRACES_SAMPLER) itself. Off, nothing of the SDK is
imported and a job's tracer does nothing.

One trace per job, its id derived from the job id (`telemetry.trace_id`), so a job resumed by
another worker, or on another host, continues it. The job's span has a fixed id
(`telemetry.span_id(job, "job")`) that every run's steps name as their parent; it is sent
once, by the run that ends the job, with the whole job's times and call totals.
"""

from __future__ import annotations

import logging
import os
import random
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from typing import Any

from app.jobs import telemetry
from app.jobs.telemetry import SpanSpec

log = logging.getLogger(__name__)
ENDPOINTS = ("OTEL_EXPORTER_OTLP_ENDPOINT", "OTEL_EXPORTER_OTLP_TRACES_ENDPOINT")
TERMINAL = ("succeeded", "failed", "cancelled")
# How long the end of a run waits for its spans to be sent. The SDK's flush ignores its
# timeout and its exporter retries a collector that is down for OTEL_EXPORTER_OTLP_TIMEOUT
# (10 s): measured, 7-8 s more per SB job with nothing listening. A healthy flush takes ~5 ms.
FLUSH_WAIT_S = 0.5
SHUTDOWN_WAIT_S = 3.0  # the same at a worker's or the API's end: 13.5 s with nothing listening
_active: Pusher | None = None


def wanted() -> bool:
    """Whether this process should push: an OTLP endpoint is set and the SDK is not off."""
    if os.environ.get("OTEL_SDK_DISABLED", "").strip().lower() == "true":
        return False
    return any(os.environ.get(name, "").strip() for name in ENDPOINTS)


def start() -> Pusher | None:
    """Start pushing from this process if `wanted()` (once; later calls return the same)."""
    global _active
    if _active is None and wanted():
        _active = Pusher()
        log.info("pushing traces to %s", next(os.environ[n] for n in reversed(ENDPOINTS)
                                                if os.environ.get(n)))
    return _active


def use(pusher: Pusher | None) -> None:
    """Make `pusher` this process's push, or turn it off (None) without shutting it down:
    for a benchmark that alternates jobs with and without it (app/bench/trace_push.py)."""
    global _active
    _active = pusher


def shutdown() -> None:
    """Send what is still queued and stop pushing (a worker or the API shutting down)."""
    global _active
    if _active is not None:
        ending = threading.Thread(target=_active.provider.shutdown, name="trace-shutdown",
                                  daemon=True)
        ending.start()
        ending.join(SHUTDOWN_WAIT_S)
        _active = None


def for_job(job_id: str) -> JobTrace:
    """The tracer of one run of a job: the push's, or one that does nothing."""
    return _active.job(job_id) if _active is not None else JobTrace()


def submitted(job: Any) -> None:
    """The API took a job: a span of its own in the job's trace (sent with the next batch)."""
    if _active is not None:
        _active.job(job.id).submitted(job)


def ended_here(job: Any, totals: Callable[[], Any]) -> None:
    """The API ended a job no worker held (a queued or paused job cancelled): its span."""
    if _active is not None and job.status in TERMINAL:
        _active.job(job.id).run_ended(job.status, lambda: (job, totals()))


class JobTrace:
    """What a run of a job tells the trace; this base does nothing (the push is off)."""

    def step_started(self, index: int, text: str) -> None:
        """A step began."""

    def step_progress(self, index: int, event: str, fields: Mapping[str, Any]) -> None:
        """A step's progress point: its outcome carries the cell's motions."""

    def step_finished(self, index: int, status: str, fields: Mapping[str, Any]) -> None:
        """A step ended (succeeded, skipped or failed)."""

    def model_call(self, row: Mapping[str, Any], call_id: int) -> None:
        """A trace row was stored (a model call's attempt, or a check's record)."""

    def run_ended(self, status: str, ended: Callable[[], tuple[Any, Any]]) -> None:
        """The run is over; with the job ended (`status` terminal), `ended()` gives the job's
        row and its call totals for the job's span."""


class Pusher:
    """This process's tracer provider, with a batch processor over the OTLP/HTTP exporter."""

    def __init__(self) -> None:
        from opentelemetry.exporter.otlp.proto.http.trace_exporter import OTLPSpanExporter
        from opentelemetry.sdk.resources import Resource
        from opentelemetry.sdk.trace import TracerProvider
        from opentelemetry.sdk.trace.export import BatchSpanProcessor

        resource = Resource.create()
        if str(resource.attributes.get("service.name", "")).startswith("unknown_service"):
            resource = resource.merge(Resource({"service.name": "actflex"}))
        self.ids = FixedIds()
        self.provider = TracerProvider(resource=resource, id_generator=self.ids)
        self.provider.add_span_processor(BatchSpanProcessor(OTLPSpanExporter()))
        self.tracer = self.provider.get_tracer("actflex.trace", "1")
        self._flushing: threading.Thread | None = None

    def flush(self) -> None:
        """Send what is queued, waiting at most FLUSH_WAIT_S; a slow flush goes on behind the
        worker, one at a time (the batch processor sends what comes after on its schedule)."""
        if self._flushing is not None and self._flushing.is_alive():
            return
        self._flushing = threading.Thread(target=self.provider.force_flush, name="trace-flush",
                                          daemon=True)
        self._flushing.start()
        self._flushing.join(FLUSH_WAIT_S)

    def job(self, job_id: str) -> JobTrace:
        return PushedTrace(self, job_id)

    def emit(self, spec: SpanSpec, parent: Any, fixed: tuple[int, int] | None = None) -> Any:
        """Send a span that is over already (times from `spec`); returns the context that
        names it as a parent."""
        from opentelemetry import trace

        span = self.begin(spec.name, spec.start, parent, spec.client, spec.attributes, fixed)
        self.finish(span, spec.end, spec.status)
        return trace.set_span_in_context(span)

    def begin(self, name: str, start: float, parent: Any, client: bool = False,
              attributes: Mapping[str, Any] | None = None,
              fixed: tuple[int, int] | None = None) -> Any:
        from opentelemetry.trace import SpanKind

        with self.ids.fixed(fixed):
            return self.tracer.start_span(
                name, context=parent, kind=SpanKind.CLIENT if client else SpanKind.INTERNAL,
                attributes=_attributes(attributes or {}), start_time=_ns(start))

    def finish(self, span: Any, end: float, status: Any) -> None:
        from opentelemetry.trace import Status, StatusCode

        if status is not None:
            ok, message = status
            span.set_status(Status(StatusCode.OK) if ok
                            else Status(StatusCode.ERROR, message or "failed"))
        span.end(end_time=_ns(end))


class PushedTrace(JobTrace):
    """One run of one job, pushed: its step spans under the job's fixed root span."""

    def __init__(self, pusher: Pusher, job_id: str):
        from opentelemetry import trace
        from opentelemetry.trace import NonRecordingSpan, SpanContext, TraceFlags

        self.pusher, self.job_id = pusher, job_id
        self.trace_id = int(telemetry.trace_id(job_id), 16)
        self.root_id = int(telemetry.span_id(job_id, "job"), 16)
        root = SpanContext(self.trace_id, self.root_id, is_remote=True,
                           trace_flags=TraceFlags(TraceFlags.SAMPLED))
        self._set = trace.set_span_in_context
        self.root = self._set(NonRecordingSpan(root))
        self.open: dict[int, Any] = {}  # step index -> its span, while it runs
        self.contexts: dict[int, Any] = {}  # step index -> the context its children name
        self._motions: set[tuple[float, str]] = set()  # segments sent (an outcome told twice)

    def step_started(self, index: int, text: str) -> None:
        self._end_step(index, None)  # started over (a reorder): the earlier pass ends here
        span = self.pusher.begin(telemetry.step_name(index, text), _now(), self.root,
                                 attributes=telemetry.step_attributes(index, text))
        self.open[index], self.contexts[index] = span, self._set(span)

    def step_progress(self, index: int, event: str, fields: Mapping[str, Any]) -> None:
        if event == "outcome":
            self._send_motions(index, fields.get("outcome"))
        elif event in ("stopped", "waiting"):  # the step parks; a later run carries on
            self._end_step(index, None, {"actflex.step.status": event,
                                         "actflex.step.reason": fields.get("reason")})

    def step_finished(self, index: int, status: str, fields: Mapping[str, Any]) -> None:
        self._send_motions(index, fields.get("outcome"))
        reason = fields.get("reason")
        self._end_step(index, telemetry.ended_status(status, fields.get("error") or reason),
                       {"actflex.step.status": status, "actflex.step.reason": reason})

    def submitted(self, job: Any) -> None:
        attrs = {"actflex.job.id": job.id, "actflex.job.scene": job.scene,
                 "actflex.job.robot": job.robot, "actflex.job.submitted_by": job.submitted_by}
        now = _now()
        self.pusher.emit(SpanSpec("job submitted", job.created_at, now, attrs,
                                  status=(True, None)), self.root)

    def model_call(self, row: Mapping[str, Any], call_id: int) -> None:
        step = row.get("step_index")
        parent = self.contexts.get(step, self.root) if step is not None else self.root
        self.pusher.emit(telemetry.call_span({**row, "id": call_id}, _now()), parent)

    def run_ended(self, status: str, ended: Callable[[], tuple[Any, Any]]) -> None:
        for index in list(self.open):
            self._end_step(index, None)  # the job parked, went back to the queue or was lost
        if status in TERMINAL:
            job, totals = ended()
            spec = telemetry.job_span(job, totals, job.finished_at or _now())
            self.pusher.emit(spec, None, fixed=(self.trace_id, self.root_id))
        self.pusher.flush()

    def _send_motions(self, index: int, outcome: Mapping[str, Any] | None) -> None:
        parent = self.contexts.get(index, self.root)
        for motion, plan in telemetry.motion_spans(outcome):
            key = (motion.start, motion.name)
            if key in self._motions:
                continue
            self._motions.add(key)
            context = self.pusher.emit(motion, parent)
            if plan is not None:
                self.pusher.emit(plan, context)

    def _end_step(self, index: int, status: Any, attributes: Mapping[str, Any] | None = None
                  ) -> None:
        span = self.open.pop(index, None)
        if span is None:
            return
        span.set_attributes(_attributes(attributes or {}))
        self.pusher.finish(span, _now(), status)


class FixedIds:
    """Random ids, except for the span made inside `fixed((trace, span))`: the job's root
    span, whose ids every run and the pull export derive from the job id."""

    def __init__(self) -> None:
        self._next = threading.local()

    @contextmanager
    def fixed(self, ids: tuple[int, int] | None) -> Iterator[None]:
        self._next.ids = ids
        try:
            yield
        finally:
            self._next.ids = None

    def generate_span_id(self) -> int:
        ids = getattr(self._next, "ids", None)
        return ids[1] if ids else _random_bits(64)

    def generate_trace_id(self) -> int:
        ids = getattr(self._next, "ids", None)
        return ids[0] if ids else _random_bits(128)

    def is_trace_id_random(self) -> bool:
        """The SDK's question (for the W3C random flag): a job's trace id is derived from its
        id, random only when the job id was."""
        return False


def _random_bits(bits: int) -> int:
    value = 0
    while value == 0:  # 0 is the invalid id
        value = random.getrandbits(bits)
    return value


def _attributes(values: Mapping[str, Any]) -> dict[str, Any]:
    """Attributes as OpenTelemetry takes them: None left out, lists of one kind."""
    return {k: v for k, v in values.items() if v is not None}


def _now() -> float:
    return time.time()


def _ns(seconds: float) -> int:
    return int(seconds * 1e9)
