"""Workers' heartbeats: which workers, on any host, are alive and what each runs now."""

from __future__ import annotations

from sqlmodel import select

from app.store.engines import Database
from app.store.retry import make_restart_safe
from app.store.shared import clock
from app.store.tables import WorkerBeat


def worker_beat(db: Database, worker: str, *, host: str, pid: int, job_id: str | None,
                jobs_done: int) -> None:
    """Record that a worker is alive (upsert), with the job it runs now, at the store's
    clock."""
    with db.write() as s:
        now = clock(s)
        row = s.get(WorkerBeat, worker) or WorkerBeat(id=worker, host=host, pid=pid,
                                                       started_at=now, beat_at=now)
        row.beat_at, row.job_id, row.jobs_done = now, job_id, jobs_done
        s.add(row)


def worker_gone(db: Database, worker: str) -> None:
    """Forget a worker that stopped cleanly (a dead one just stops beating)."""
    with db.write() as s:
        row = s.get(WorkerBeat, worker)
        if row is not None:
            s.delete(row)


def live_workers(db: Database, within_s: float) -> tuple[list[WorkerBeat], float]:
    """Every worker, on any host, whose last heartbeat is at most `within_s` old by the
    store's clock, and that clock's time (to tell each beat's age)."""
    with db.read() as s:
        now = clock(s)
        rows = list(s.exec(select(WorkerBeat).where(WorkerBeat.beat_at >= now - within_s)
                           .order_by(WorkerBeat.started_at)))
    return rows, now


make_restart_safe(globals())  # a PostgreSQL restart costs a retry, not an error
