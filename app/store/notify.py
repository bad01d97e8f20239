"""Waking event-stream readers: PostgreSQL's LISTEN/NOTIFY, or one shared poll on SQLite.

Every transaction that appends a job event also notifies `actflex_events` with the job id
(`event_log.add_event`; delivered when it commits). One thread per API process listens on its
own connection and wakes the streams of that job. A stream still reads the events from the
table, and still re-reads after a short timeout, so a notification lost while the listener
reconnects (a database restart) costs a second, never an event. On SQLite one thread per API
process reads which jobs have new event rows five times a second and wakes their streams, so
hundreds of idle streams cost one small read, not hundreds.
"""

from __future__ import annotations

import asyncio
import logging
import threading
from collections import defaultdict

from sqlalchemy import Engine, text

from app.store.urls import libpq_dsn

log = logging.getLogger(__name__)


class Subscription:
    """One stream's wake-up: `clear()` before reading the table, then `wait()`."""

    def __init__(self, wake: Wake, job_id: str, loop: asyncio.AbstractEventLoop):
        self.wake, self.job_id, self.loop = wake, job_id, loop
        self.event = asyncio.Event()

    def clear(self) -> None:
        self.event.clear()

    async def wait(self, timeout: float) -> bool:
        """Whether the job's events changed (False: the timeout passed)."""
        try:
            await asyncio.wait_for(self.event.wait(), timeout)
            return True
        except TimeoutError:
            return False

    def close(self) -> None:
        self.wake._drop(self)


class Wake(threading.Thread):
    """One thread per store that wakes the streams whose job has new events."""

    REREAD_S = 1.0  # how long a stream waits before it reads the table anyway

    def __init__(self, name: str):
        super().__init__(name=name, daemon=True)
        self._subs: dict[str, set[Subscription]] = defaultdict(set)
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        self.connected = threading.Event()
        self.notified = 0  # notifications received, for tests

    def subscribe(self, job_id: str) -> Subscription:
        sub = Subscription(self, job_id, asyncio.get_running_loop())
        with self._lock:
            self._subs[job_id].add(sub)
        return sub

    def _drop(self, sub: Subscription) -> None:
        with self._lock:
            subs = self._subs.get(sub.job_id)
            if subs is not None:
                subs.discard(sub)
                if not subs:
                    del self._subs[sub.job_id]

    def _wake(self, job_id: str) -> None:
        with self._lock:
            subs = list(self._subs.get(job_id, ()))
        for sub in subs:
            sub.loop.call_soon_threadsafe(sub.event.set)

    def _wake_all(self) -> None:
        with self._lock:
            job_ids = list(self._subs)
        for job_id in job_ids:
            self._wake(job_id)

    @property
    def streams(self) -> int:
        """How many streams wait on this store now."""
        with self._lock:
            return sum(len(subs) for subs in self._subs.values())

    def stop(self) -> None:
        self._stopping.set()
        self.join(3)


class EventWake(Wake):
    """PostgreSQL: a listener on its own connection, woken by the commits' notifications."""

    def __init__(self, url: str, channel: str = "actflex_events"):
        super().__init__("event-wake")
        self.url, self.channel = url, channel

    def run(self) -> None:
        import psycopg

        dsn = libpq_dsn(self.url)
        while not self._stopping.is_set():
            try:
                with psycopg.connect(dsn, autocommit=True, connect_timeout=5) as conn:
                    conn.execute(f"LISTEN {self.channel}")
                    self.connected.set()
                    self._wake_all()  # whatever happened while we were away: read again
                    while not self._stopping.is_set():
                        for note in conn.notifies(timeout=1.0):
                            self.notified += 1
                            self._wake(note.payload)
            except Exception as exc:  # the server restarted or went away: try again
                self.connected.clear()
                if not self._stopping.is_set():
                    log.warning("event listener lost its connection (%s); reconnecting", exc)
                    self._stopping.wait(1.0)


class PollingWake(Wake):
    """SQLite (no notifications): one read of the newest event rows for every stream of the
    process, every POLL_S, instead of two reads per stream; idle streams cost nothing else."""

    POLL_S = 0.2
    REREAD_S = 10.0  # a poll cannot miss a commit; the re-read only keeps streams honest

    def __init__(self, engine: Engine):
        super().__init__("event-poll")
        self.engine = engine

    def run(self) -> None:
        last: int | None = None
        while not self._stopping.wait(self.POLL_S):
            if not self.streams:  # nobody waits: no read (the next stream starts afresh)
                last = None
                continue
            try:
                with self.engine.connect() as conn:
                    if last is None:  # streams again: a baseline, and each reads once
                        last = conn.execute(text("SELECT coalesce(max(id), 0) FROM event")
                                            ).scalar_one()
                        self._wake_all()
                        continue
                    rows = conn.execute(text("SELECT job_id, max(id) FROM event WHERE id > :a "
                                             "GROUP BY job_id"), {"a": last}).all()
                for job_id, newest in rows:
                    last = max(last, newest)
                    self.notified += 1
                    self._wake(job_id)
            except Exception as exc:  # a busy or missing file: the streams re-read anyway
                log.warning("event poll failed (%s); trying again", exc)
