"""A job's trace as OpenTelemetry spans in OTLP/JSON, read from the stored rows: one trace per
job (the trace id is the job id), a span for the job, one per step, one per model call with
the GenAI semantic-convention attributes, and the cell's motions under their step. The spans
are the ones the live push sends (`telemetry.py` builds both).

Plain JSON, no OpenTelemetry dependency: the output can be posted to any OTLP/HTTP collector's
/v1/traces endpoint or read as is.
"""

from __future__ import annotations

from typing import Any

from app.jobs.telemetry import (
    SpanSpec,
    call_span,
    ended_status,
    job_span,
    motion_spans,
    span_id,
    step_attributes,
    step_name,
    trace_id,
)
from app.store.tables import Job, ModelCall, Step

INTERNAL, CLIENT = 1, 3  # SpanKind
OK, ERROR = 1, 2  # StatusCode


def otel_trace(job: Job, steps: list[Step], calls: list[ModelCall],
               totals: dict[str, Any]) -> dict[str, Any]:
    """The OTLP/JSON `resourceSpans` document for one job; `totals` are its model calls in
    sums (app.store.trace.call_totals), which the job's span carries."""
    tid = trace_id(job.id)
    root = span_id(job.id, "job")
    end = job.finished_at or max([c.created_at for c in calls] + [job.updated_at])
    spans = [_encode(tid, root, None, job_span(job, totals, end))]
    step_spans: dict[int, str] = {}
    for step in steps:
        if step.started_at is None:
            continue  # never reached
        sid = step_spans[step.index] = span_id(job.id, f"step/{step.index}")
        spec = SpanSpec(step_name(step.index, step.text), step.started_at,
                        step.finished_at or end,
                        step_attributes(step.index, step.text, step.status, step.reason),
                        status=ended_status(step.status, step.error or step.reason))
        spans.append(_encode(tid, sid, root, spec))
        for k, (motion, plan) in enumerate(motion_spans(step.outcome)):
            mid = span_id(job.id, f"step/{step.index}/motion/{k}")
            spans.append(_encode(tid, mid, sid, motion))
            if plan is not None:
                spans.append(_encode(tid, span_id(job.id, f"{mid}/plan"), mid, plan))
    for call in calls:
        parent = step_spans.get(call.step_index, root) if call.step_index is not None else root
        spans.append(_encode(tid, span_id(job.id, f"call/{call.id}"), parent,
                             call_span(call.model_dump(), call.created_at)))
    return {"resourceSpans": [{
        "resource": {"attributes": _attributes({"service.name": "actflex"})},
        "scopeSpans": [{"scope": {"name": "actflex.trace", "version": "1"}, "spans": spans}],
    }]}


def _encode(tid: str, sid: str, parent: str | None, spec: SpanSpec) -> dict[str, Any]:
    span = {"traceId": tid, "spanId": sid, "name": spec.name,
            "kind": CLIENT if spec.client else INTERNAL,
            "startTimeUnixNano": str(int(spec.start * 1e9)),
            "endTimeUnixNano": str(int(max(spec.end, spec.start) * 1e9)),
            "attributes": _attributes(spec.attributes), "status": _status(spec)}
    if parent:
        span["parentSpanId"] = parent
    return span


def _status(spec: SpanSpec) -> dict[str, Any]:
    if spec.status is None:
        return {"code": 0}  # unset: still running, paused or cancelled
    ok, message = spec.status
    return {"code": OK} if ok else {"code": ERROR, "message": message or "failed"}


def _attributes(values: dict[str, Any]) -> list[dict[str, Any]]:
    """OTLP key-value pairs; None values are left out, as the convention asks."""
    return [{"key": k, "value": _value(v)} for k, v in values.items() if v is not None]


def _value(v: Any) -> dict[str, Any]:
    if isinstance(v, bool):
        return {"boolValue": v}
    if isinstance(v, int):
        return {"intValue": str(v)}  # int64 is a string in OTLP/JSON
    if isinstance(v, float):
        return {"doubleValue": v}
    if isinstance(v, list):
        return {"arrayValue": {"values": [_value(x) for x in v]}}
    return {"stringValue": str(v)}
