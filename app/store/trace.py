"""The trace: one row per model call (prompt, raw response, what was parsed), fenced by the
worker's claim, and read back for the API and for replay."""

from __future__ import annotations

import time
from typing import Any

from sqlalchemy import func, update
from sqlmodel import select

from app.errors import NotFound
from app.store.engines import Database
from app.store.event_log import add_event
from app.store.leases import owned_job
from app.store.retry import make_restart_safe
from app.store.shared import get_row
from app.store.tables import Job, ModelCall


def add_model_call(db: Database, row: dict[str, Any], owner: str | None = None) -> int:
    """Store one trace row (and a `model_call` event when it belongs to a job).

    With `owner` the row is fenced: written only while that worker holds the job's lease
    (else LeaseLost), stamped with the claim it belongs to, and the first row of a claim for
    a step marks the rows earlier claims left for that step as superseded.
    """
    with db.write() as s:
        call = ModelCall(created_at=time.time(), **row)
        if owner is not None and call.job_id:
            call.claim = owned_job(s, call.job_id, owner).attempts
            s.exec(update(ModelCall)  # type: ignore[call-overload]
                   .where(ModelCall.job_id == call.job_id,
                          ModelCall.step_index.is_(None) if call.step_index is None  # type: ignore
                          else ModelCall.step_index == call.step_index,
                          ModelCall.claim < call.claim,  # type: ignore[operator]
                          ModelCall.superseded.is_(False))  # type: ignore[attr-defined]
                   .values(superseded=True))
        s.add(call)
        s.flush()
        if call.job_id:
            add_event(s, call.job_id, "model_call", {
                "call_id": call.id, "step": call.step_index, "module": call.module,
                "provider": call.provider, "model": call.model, "ok": call.ok,
                "attempt": call.attempt, "claim": call.claim, "latency_ms": call.latency_ms})
        assert call.id is not None
        return call.id


def job_trace(db: Database, job_id: str, *, module: str | None = None, ok: bool | None = None,
              after: int = 0, limit: int | None = None) -> list[ModelCall]:
    """A job's model calls in the order they were made: every one, or those of `module`,
    accepted or not (`ok`), from after row id `after`, at most `limit`."""
    where = [ModelCall.job_id == job_id, ModelCall.id > after]  # type: ignore[operator]
    if module is not None:
        where.append(ModelCall.module == module)
    if ok is not None:
        where.append(ModelCall.ok.is_(ok))  # type: ignore[attr-defined]
    with db.read() as s:
        return list(s.exec(select(ModelCall).where(*where).order_by(ModelCall.id)
                           .limit(limit)))


def recorded_calls(db: Database, job_id: str) -> list[dict[str, Any]]:
    """A job's live trace rows as dicts, in order (what replay answers from: rows a later
    claim superseded are left out); NotFound if no job."""
    with db.read() as s:
        if s.get(Job, job_id) is None:
            raise NotFound(f"no job {job_id}")
        calls = s.exec(select(ModelCall).where(ModelCall.job_id == job_id,
                                               ModelCall.superseded.is_(False))  # type: ignore
                       .order_by(ModelCall.id))
        return [c.model_dump() for c in calls]


USAGE = ("tokens_in", "tokens_out", "tokens_cached", "cost", "latency_ms")


def call_totals(db: Database, job_id: str, leave_out: tuple[str, ...] = ()) -> dict[str, Any]:
    """A job's model calls in sums, overall and `by_module`: attempts (`calls`), tokens in,
    out and cached, cost and latency (ms); rows of modules in `leave_out` are not counted.
    A sum is None when no row knew it (no server counted tokens, no price was set)."""
    sums = [func.sum(getattr(ModelCall, name)) for name in USAGE]
    where = [ModelCall.job_id == job_id]
    if leave_out:
        where.append(ModelCall.module.not_in(leave_out))  # type: ignore[attr-defined]
    with db.read() as s:
        rows = s.exec(select(ModelCall.module, func.count(), *sums).where(*where)
                      .group_by(ModelCall.module).order_by(ModelCall.module)).all()
    by_module = {module: _usage(count, values) for module, count, *values in rows}
    overall = {"calls": sum(m["calls"] for m in by_module.values())}
    for name in USAGE:
        known = [m[name] for m in by_module.values() if m[name] is not None]
        overall[name] = _rounded(name, sum(known)) if known else None
    return {**overall, "by_module": by_module}


def _usage(count: int, values: list[Any]) -> dict[str, Any]:
    return {"calls": int(count), **{name: None if v is None else _rounded(name, v)
                                    for name, v in zip(USAGE, values, strict=True)}}


def _rounded(name: str, value: float) -> float | int:
    """Counts as ints, the cost to a billionth, latency to a tenth of a millisecond."""
    if name.startswith("tokens"):
        return int(value)
    return round(float(value), 9 if name == "cost" else 1)


def get_model_call(db: Database, call_id: int) -> ModelCall:
    """One trace row, or NotFound."""
    return get_row(db, ModelCall, call_id, "model call")


make_restart_safe(globals())  # a PostgreSQL restart costs a retry, not an error
