"""A job's event log: events appended with a per-job seq (notifying PostgreSQL's listeners),
and read back in order. The event types themselves are in `events.py`."""

from __future__ import annotations

import logging
import time

from sqlalchemy import event as sa_event
from sqlalchemy import func
from sqlalchemy import text as sql
from sqlmodel import Session, select

from app.store import doorbell
from app.store.engines import Database
from app.store.events import EVENT_TYPES
from app.store.retry import make_restart_safe
from app.store.shared import on_postgres
from app.store.tables import Event

log = logging.getLogger(__name__)
# The channel PostgreSQL notifies (payload: the job id) when a job's events change.
EVENTS_CHANNEL = "actflex_events"

_LOCK_LAST_NOTIFY = sql("SELECT (SELECT max(seq) FROM event WHERE job_id = :j), "
                        "pg_notify(:c, :j) FROM job WHERE id = :j FOR UPDATE")


def add_event(s: Session, job_id: str, type_: str, data: dict | None = None) -> int:
    """Append an event inside the caller's write transaction; returns its per-job seq."""
    if type_ not in EVENT_TYPES:  # clients subscribe by type: an unlisted one would be lost
        raise ValueError(f"unknown event type {type_!r}: add it to app/store/events.py")
    if on_postgres(s):
        # seq = max + 1 is safe only while one writer of the job holds its row: lock it, read
        # the last seq and notify the event streams (delivered at commit) in one round trip.
        s.flush()  # events added earlier in this transaction count
        row = s.execute(_LOCK_LAST_NOTIFY, {"c": EVENTS_CHANNEL, "j": job_id}).first()
        last = row[0] if row else None
    else:
        last = s.exec(select(func.max(Event.seq)).where(Event.job_id == job_id)).one()
    seq = (last or 0) + 1
    s.add(Event(job_id=job_id, seq=seq, type=type_, data=data or {}, created_at=time.time()))
    _log_at_commit(s, job_id, seq, type_)
    return seq


def _log_at_commit(s: Session, job_id: str, seq: int, type_: str) -> None:
    """One log line per event, once its transaction has committed (a rolled-back or retried
    transaction logs nothing of its own)."""
    pending = s.info.setdefault("events_to_log", [])
    if not pending:
        sa_event.listen(s, "after_commit", _log_committed, once=True)
    pending.append((job_id, seq, type_))


def _log_committed(s: Session) -> None:
    """Log the committed events; one that queued a job wakes this machine's idle workers."""
    committed = s.info.pop("events_to_log", [])
    for job_id, seq, type_ in committed:
        log.info("event %s of job %s", type_, job_id,
                 extra={"event": type_, "seq": seq, "job_id": job_id})
    if any(type_ in doorbell.WAKE_EVENTS for _, _, type_ in committed) and "doorbell" in s.info:
        doorbell.ring(s.info["doorbell"])


def add_job_event(db: Database, job_id: str, type_: str, data: dict | None = None) -> int:
    """Append one event in its own transaction."""
    with db.write() as s:
        return add_event(s, job_id, type_, data)


def events_after(db: Database, job_id: str, after: int = 0, limit: int = 500) -> list[Event]:
    """The job's events with seq > after, in order."""
    with db.read() as s:
        stmt = (select(Event).where(Event.job_id == job_id, Event.seq > after)
                .order_by(Event.seq).limit(limit))
        return list(s.exec(stmt))


make_restart_safe(globals())  # a PostgreSQL restart costs a retry, not an error
