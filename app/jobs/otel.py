"""A job's trace as OpenTelemetry spans in OTLP/JSON: one trace per job (the trace id is the job
id), a span for the job, one per step and one per model call, with the GenAI semantic
convention attributes (`gen_ai.operation.name`, `gen_ai.request.model`, `gen_ai.usage.*`).

Plain JSON, no OpenTelemetry dependency: the output can be posted to any OTLP/HTTP collector's
/v1/traces endpoint or read as is.
"""

from __future__ import annotations

import hashlib
import json
import re
from typing import Any

from app.store.tables import Job, ModelCall, Step

INTERNAL, CLIENT = 1, 3  # SpanKind
OK, ERROR = 1, 2  # StatusCode
# gen_ai.provider.name values: the convention's own names where it has one.
PROVIDER_NAMES = {"openai": "openai", "ollama": "ollama", "symbolic": "actflex.symbolic",
                  "replay": "actflex.replay"}
_REASON = re.compile(r"^([a-z_]+): ")
# Trace rows of checks that ask no model: the plan against the camera (app/pipeline/
# reconcile.py) and a model's plan against the drawing (app/pipeline/plan_check.py).
CHECKS = ("reconcile", "goal_check")


def otel_trace(job: Job, steps: list[Step], calls: list[ModelCall]) -> dict[str, Any]:
    """The OTLP/JSON `resourceSpans` document for one job."""
    trace_id = _trace_id(job.id)
    root = _span_id(job.id, "job")
    end = job.finished_at or max([c.created_at for c in calls] + [job.updated_at])
    job_attrs = {"actflex.job.id": job.id, "actflex.job.status": job.status,
                 "actflex.job.task": job.task, "actflex.job.robot": job.robot,
                 "actflex.job.scene": job.scene, "actflex.job.reason": job.reason,
                 "actflex.job.models": json.dumps(job.models or {}, sort_keys=True)}
    spans = [_span(trace_id, root, None, f"disassembly job {job.scene} on {job.robot}",
                   job.started_at or job.created_at, end, INTERNAL, job_attrs,
                   _status(job.status == "succeeded", job.error or job.reason,
                           job.status in ("succeeded", "failed")))]
    step_spans: dict[int, str] = {}
    for step in steps:
        if step.started_at is None:
            continue  # never reached
        span_id = step_spans[step.index] = _span_id(job.id, f"step/{step.index}")
        attrs = {"actflex.step.index": step.index, "actflex.step.text": step.text,
                 "actflex.step.status": step.status, "actflex.step.reason": step.reason}
        spans.append(_span(trace_id, span_id, root, f"step {step.index}: {step.text}",
                           step.started_at, step.finished_at or end, INTERNAL, attrs,
                           _status(step.status == "succeeded", step.error or step.reason,
                                   step.status in ("succeeded", "failed"))))
    for call in calls:
        parent = step_spans.get(call.step_index, root) if call.step_index is not None else root
        spans.append(_check_span(trace_id, job.id, parent, call) if call.module in CHECKS
                     else _call_span(trace_id, job.id, parent, call))
    return {"resourceSpans": [{
        "resource": {"attributes": _attributes({"service.name": "actflex"})},
        "scopeSpans": [{"scope": {"name": "actflex.trace", "version": "1"}, "spans": spans}],
    }]}


def _call_span(trace_id: str, job_id: str, parent: str, call: ModelCall) -> dict[str, Any]:
    """One model call attempt with GenAI attributes."""
    provider = PROVIDER_NAMES.get(call.provider, call.provider)
    errors = call.validation_errors or []
    attrs: dict[str, Any] = {
        "gen_ai.operation.name": "chat", "gen_ai.provider.name": provider,
        "gen_ai.system": provider, "gen_ai.request.model": call.model,
        "gen_ai.output.type": "json",
        "gen_ai.usage.input_tokens": call.tokens_in,
        "gen_ai.usage.output_tokens": call.tokens_out,
        "gen_ai.input.messages": json.dumps([{"role": "user", "parts": [
            {"type": "text", "content": call.prompt}]}]),
        "actflex.call.id": call.id, "actflex.module": call.module,
        "actflex.step_index": call.step_index, "actflex.attempt": call.attempt,
        "actflex.template": call.template,
        "actflex.template_version": call.template_version,
        "actflex.image_hashes": list(call.image_hashes or []),
        "actflex.validation_errors": list(errors),
    }
    options = call.options or {}
    for key, attr in (("temperature", "gen_ai.request.temperature"),
                      ("seed", "gen_ai.request.seed"),
                      ("max_tokens", "gen_ai.request.max_tokens")):
        if options.get(key) is not None:
            attrs[attr] = options[key]
    if call.raw_response is not None:
        attrs["gen_ai.output.messages"] = json.dumps([{"role": "assistant", "parts": [
            {"type": "text", "content": call.raw_response}]}])
    if not call.ok:
        reason = _REASON.match(errors[0]) if errors else None
        attrs["error.type"] = reason.group(1) if reason else "invalid_model_output"
    start = call.created_at - call.latency_ms / 1000
    return _span(trace_id, _span_id(job_id, f"call/{call.id}"), parent,
                 f"chat {call.model}", start, call.created_at, CLIENT, attrs,
                 _status(call.ok, "; ".join(errors)[:500], True))


def _check_span(trace_id: str, job_id: str, parent: str, call: ModelCall) -> dict[str, Any]:
    """A check of the plan (the camera's or the drawing's, `CHECKS`): no model, no chat."""
    parsed = call.parsed or {}
    attrs = {"actflex.call.id": call.id, "actflex.module": call.module,
             "actflex.step_index": call.step_index, "actflex.check.input": call.prompt,
             "actflex.check.decision": parsed.get("decision"),
             "actflex.check.result": json.dumps(parsed, sort_keys=True)}
    start = call.created_at - call.latency_ms / 1000
    return _span(trace_id, _span_id(job_id, f"call/{call.id}"), parent,
                 f"{call.module}: {parsed.get('decision', 'checked')}", start, call.created_at,
                 INTERNAL, attrs, _status(True, None, True))


def _span(trace_id: str, span_id: str, parent: str | None, name: str, start: float,
          end: float, kind: int, attributes: dict[str, Any],
          status: dict[str, Any]) -> dict[str, Any]:
    span = {"traceId": trace_id, "spanId": span_id, "name": name, "kind": kind,
            "startTimeUnixNano": str(int(start * 1e9)),
            "endTimeUnixNano": str(int(max(end, start) * 1e9)),
            "attributes": _attributes(attributes), "status": status}
    if parent:
        span["parentSpanId"] = parent
    return span


def _status(ok: bool, message: str | None, ended: bool) -> dict[str, Any]:
    if not ended:
        return {"code": 0}  # unset: still running, paused or cancelled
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


def _trace_id(job_id: str) -> str:
    """32 hex digits: the job id itself when it is one (uuid4 hex), else its hash."""
    if re.fullmatch(r"[0-9a-f]{32}", job_id):
        return job_id
    return hashlib.sha256(job_id.encode()).hexdigest()[:32]


def _span_id(job_id: str, key: str) -> str:
    """16 hex digits, stable for the same job and key (an export is reproducible)."""
    return hashlib.sha256(f"{job_id}/{key}".encode()).hexdigest()[:16]
