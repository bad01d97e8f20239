"""What a job's trace says as OpenTelemetry spans, in one place for both exports: the pull
(`otel.py`, OTLP/JSON built from stored rows) and the live push (`tracing.py`, through the
SDK). Each builder turns a stored row (or the dict a worker is about to store) into a
`SpanSpec`: name, kind, times, the GenAI semantic-convention attributes and a status; the
exports only encode it.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

# gen_ai.provider.name values: the convention's own names where it has one.
PROVIDER_NAMES = {"openai": "openai", "ollama": "ollama", "symbolic": "actflex.symbolic",
                  "replay": "actflex.replay"}
_REASON = re.compile(r"^([a-z_]+): ")
# Trace rows of checks that ask no model: the plan against the camera (app/pipeline/
# reconcile.py) and a model's plan against the drawing (app/pipeline/plan_check.py). They
# get spans of their own and are not counted among a job's model calls.
CHECKS = ("reconcile", "goal_check")
# A status of a span: None while unset (running, paused, cancelled), else (ok, message).
Status = tuple[bool, str | None] | None


@dataclass
class SpanSpec:
    """One span as both exports write it; times are wall-clock seconds."""

    name: str
    start: float
    end: float
    attributes: dict[str, Any]
    client: bool = False  # SpanKind CLIENT (a call to a model server), else INTERNAL
    status: Status = None


def trace_id(job_id: str) -> str:
    """32 hex digits: the job id itself when it is one (uuid4 hex), else its hash. Every
    worker that runs a part of the job, and the pull export, derive the same one."""
    if re.fullmatch(r"[0-9a-f]{32}", job_id):
        return job_id
    return hashlib.sha256(job_id.encode()).hexdigest()[:32]


def span_id(job_id: str, key: str) -> str:
    """16 hex digits, stable for the same job and key (the job's root span: key "job")."""
    return hashlib.sha256(f"{job_id}/{key}".encode()).hexdigest()[:16]


def ended_status(status: str, message: str | None) -> Status:
    """A job's or step's status as a span's: set once it succeeded or failed."""
    if status not in ("succeeded", "failed"):
        return None
    return (True, None) if status == "succeeded" else (False, message or "failed")


def job_span(job: Any, totals: Mapping[str, Any], end: float) -> SpanSpec:
    """The job's root span: what it was asked, how it ended and its model calls in sums."""
    attrs = {"actflex.job.id": job.id, "actflex.job.status": job.status,
             "actflex.job.task": job.task, "actflex.job.robot": job.robot,
             "actflex.job.scene": job.scene, "actflex.job.reason": job.reason,
             "actflex.job.models": json.dumps(job.models or {}, sort_keys=True),
             **totals_attributes(totals)}
    return SpanSpec(f"disassembly job {job.scene} on {job.robot}",
                    job.started_at or job.created_at, end, attrs,
                    status=ended_status(job.status, job.error or job.reason))


def totals_attributes(totals: Mapping[str, Any]) -> dict[str, Any]:
    """A job's call totals (app.store.trace.call_totals) as span attributes: the sums under
    the GenAI usage names, and per module under actflex.calls.<module>.*."""
    attrs: dict[str, Any] = {"actflex.calls.count": totals.get("calls", 0),
                             "gen_ai.usage.input_tokens": totals.get("tokens_in"),
                             "gen_ai.usage.output_tokens": totals.get("tokens_out"),
                             "gen_ai.usage.cache_read.input_tokens": totals.get("tokens_cached"),
                             "actflex.calls.cost": totals.get("cost"),
                             "actflex.calls.latency_ms": totals.get("latency_ms")}
    for module, sums in (totals.get("by_module") or {}).items():
        for name, value in sums.items():
            attrs[f"actflex.calls.{module}.{name}"] = value
    return attrs


def step_name(index: int, text: str) -> str:
    return f"step {index}: {text}"


def step_attributes(index: int, text: str, status: str | None = None,
                    reason: str | None = None) -> dict[str, Any]:
    return {"actflex.step.index": index, "actflex.step.text": text,
            "actflex.step.status": status, "actflex.step.reason": reason}


def call_span(call: Mapping[str, Any], end: float) -> SpanSpec:
    """A trace row (one attempt of a module call) that ended at `end`: a chat span with the
    GenAI attributes, or a check's span for the rows of `CHECKS`."""
    start = end - (call.get("latency_ms") or 0.0) / 1000
    if call["module"] in CHECKS:
        return _check_span(call, start, end)
    provider = PROVIDER_NAMES.get(call["provider"], call["provider"])
    errors = call.get("validation_errors") or []
    attrs: dict[str, Any] = {
        "gen_ai.operation.name": "chat", "gen_ai.provider.name": provider,
        "gen_ai.system": provider, "gen_ai.request.model": call["model"],
        "gen_ai.response.model": call.get("response_model"),
        "gen_ai.response.finish_reasons": [call["finish_reason"]]
        if call.get("finish_reason") else None,
        "gen_ai.output.type": "json",
        "gen_ai.usage.input_tokens": call.get("tokens_in"),
        "gen_ai.usage.output_tokens": call.get("tokens_out"),
        "gen_ai.usage.cache_read.input_tokens": call.get("tokens_cached"),
        "gen_ai.input.messages": json.dumps([{"role": "user", "parts": [
            {"type": "text", "content": call["prompt"]}]}]),
        "actflex.call.id": call.get("id"), "actflex.call.cost": call.get("cost"),
        "actflex.module": call["module"], "actflex.step_index": call.get("step_index"),
        "actflex.attempt": call.get("attempt", 1), "actflex.template": call["template"],
        "actflex.template_version": call["template_version"],
        "actflex.image_hashes": list(call.get("image_hashes") or []),
        "actflex.validation_errors": list(errors),
    }
    options = call.get("options") or {}
    for key, attr in (("temperature", "gen_ai.request.temperature"),
                      ("seed", "gen_ai.request.seed"),
                      ("max_tokens", "gen_ai.request.max_tokens")):
        if options.get(key) is not None:
            attrs[attr] = options[key]
    if call.get("raw_response") is not None:
        attrs["gen_ai.output.messages"] = json.dumps([{"role": "assistant", "parts": [
            {"type": "text", "content": call["raw_response"]}],
            **({"finish_reason": call["finish_reason"]} if call.get("finish_reason") else {})}])
    ok = bool(call.get("ok"))
    if not ok:
        reason = _REASON.match(errors[0]) if errors else None
        attrs["error.type"] = reason.group(1) if reason else "invalid_model_output"
    return SpanSpec(f"chat {call['model']}", start, end, attrs, client=True,
                    status=(ok, None if ok else "; ".join(errors)[:500] or "failed"))


def _check_span(call: Mapping[str, Any], start: float, end: float) -> SpanSpec:
    """A check of the plan (the camera's or the drawing's, `CHECKS`): no model, no chat."""
    parsed = call.get("parsed") or {}
    attrs = {"actflex.call.id": call.get("id"), "actflex.module": call["module"],
             "actflex.step_index": call.get("step_index"), "actflex.check.input": call["prompt"],
             "actflex.check.decision": parsed.get("decision"),
             "actflex.check.result": json.dumps(parsed, sort_keys=True)}
    return SpanSpec(f"{call['module']}: {parsed.get('decision', 'checked')}", start, end, attrs,
                    status=(True, None))


def motion_spans(outcome: Mapping[str, Any] | None) -> list[tuple[SpanSpec, SpanSpec | None]]:
    """The cell's motions in a step's outcome: one span per segment (approach, descend, ...)
    from when its planning began to when the arm came to rest, each with its planning as a
    child span when a planner ran. Segments of releases before the wall times were recorded
    have none and give no span."""
    spans = []
    for seg in (outcome or {}).get("segments") or []:
        if seg.get("started_at") is None or seg.get("ended_at") is None:
            continue
        start, end = seg["started_at"], seg["ended_at"]
        attrs = {"actflex.motion.segment": seg.get("name"),
                 "actflex.motion.planner": seg.get("planner"),
                 "actflex.motion.planning_time_s": seg.get("planning_time_s"),
                 "actflex.motion.path_length_rad": seg.get("path_length_rad"),
                 "actflex.motion.waypoints": seg.get("waypoints"),
                 "actflex.motion.sim_duration_s": seg.get("duration_s")}
        motion = SpanSpec(f"motion {seg.get('name')}", start, end, attrs,
                          status=(True, None))
        planning = seg.get("planning_time_s") or 0.0
        plan = SpanSpec(f"plan {seg.get('name')}", start, min(end, start + planning),
                        {"actflex.motion.planner": seg.get("planner")}, status=(True, None)) \
            if planning > 0 and seg.get("planner") not in (None, "none") else None
        spans.append((motion, plan))
    return spans
