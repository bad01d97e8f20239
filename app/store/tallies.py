"""Counts and distributions over the whole store, for GET /metrics.

Everything is read from the store at the moment it is asked, so every worker on every host
counts (no per-process state to merge) and a restart loses nothing. Each figure is one
aggregate query; a distribution is cumulative bucket counts, a sum and a count, the way
Prometheus histograms are written.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sqlalchemy import case, func
from sqlmodel import select

from app.store.engines import Database
from app.store.retry import make_restart_safe
from app.store.tables import Event, Job, ModelCall, Step


@dataclass
class Distribution:
    """Cumulative counts at each upper bound (the last is +Inf), and the values' sum."""

    buckets: list[tuple[float, int]]
    total: float
    count: int


def _distribution(s: Any, value: Any, bounds: tuple[float, ...], *where: Any,
                  by: Any = None) -> dict[Any, Distribution]:
    """`value`'s distribution over the rows `where` selects, per `by` (None: one group)."""
    columns = [func.sum(case((value <= b, 1), else_=0)) for b in bounds]
    columns += [func.coalesce(func.sum(value), 0.0), func.count()]
    group = [by] if by is not None else []
    rows = s.exec(select(*group, *columns).where(value.is_not(None), *where)
                  .group_by(*group)).all()
    out: dict[Any, Distribution] = {}
    for row in rows:
        key, counts = (row[0], row[1:]) if by is not None else (None, row)
        *cumulative, total, count = counts
        buckets = [(b, int(c or 0)) for b, c in zip(bounds, cumulative, strict=True)]
        out[key] = Distribution(buckets + [(float("inf"), int(count))], float(total),
                                int(count))
    return out


def jobs_by_status(db: Database) -> dict[str, int]:
    """How many jobs are in each status."""
    with db.read() as s:
        return dict(s.exec(select(Job.status, func.count()).group_by(Job.status)).all())


def job_durations(db: Database, bounds: tuple[float, ...]) -> dict[Any, Distribution]:
    """Wall seconds from a job's start to its end, per final status."""
    with db.read() as s:
        return _distribution(s, Job.finished_at - Job.started_at, bounds,
                             Job.started_at.is_not(None), by=Job.status)


def step_durations(db: Database, bounds: tuple[float, ...]) -> dict[Any, Distribution]:
    """Wall seconds of each finished step, per step status."""
    with db.read() as s:
        return _distribution(s, Step.finished_at - Step.started_at, bounds,
                             Step.started_at.is_not(None), by=Step.status)


def model_calls(db: Database) -> list[tuple[str, str, str, bool, bool, int]]:
    """Trace rows per (module, provider, model, accepted, retried): an attempt after the
    first of one call is a retry (a re-ask or a failed HTTP attempt)."""
    retried = ModelCall.attempt > 1
    with db.read() as s:
        rows = s.exec(select(ModelCall.module, ModelCall.provider, ModelCall.model,
                             ModelCall.ok, retried, func.count())
                      .group_by(ModelCall.module, ModelCall.provider, ModelCall.model,
                                ModelCall.ok, retried)).all()
    return [(m, p, model, bool(ok), bool(again), int(n)) for m, p, model, ok, again, n in rows]


def model_latencies(db: Database, bounds: tuple[float, ...]) -> dict[Any, Distribution]:
    """Seconds per trace row, per module."""
    with db.read() as s:
        return _distribution(s, ModelCall.latency_ms / 1000.0, bounds, by=ModelCall.module)


def safety_stops(db: Database) -> int:
    """Safety stops that took effect (events job.halted)."""
    with db.read() as s:
        return int(s.exec(select(func.count()).where(Event.type == "job.halted")).one())


make_restart_safe(globals())  # a PostgreSQL restart costs a retry, not an error
