"""Waking event-stream readers with PostgreSQL's LISTEN/NOTIFY instead of polling.

Every transaction that appends a job event also notifies `actflex_events` with the job id
(`queries.add_event`; delivered when it commits). One thread per API process listens on its
own connection and wakes the streams of that job. A stream still reads the events from the
table, and still re-reads after a short timeout, so a notification lost while the listener
reconnects (a database restart) costs a second, never an event.
"""

from __future__ import annotations

import asyncio
import logging
import threading
from collections import defaultdict

from app.store.db import psycopg_url

log = logging.getLogger(__name__)


class Subscription:
    """One stream's wake-up: `clear()` before reading the table, then `wait()`."""

    def __init__(self, wake: EventWake, job_id: str, loop: asyncio.AbstractEventLoop):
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


class EventWake(threading.Thread):
    """The listener thread of one store."""

    def __init__(self, url: str, channel: str = "actflex_events"):
        super().__init__(name="event-wake", daemon=True)
        self.url, self.channel = url, channel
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

    def run(self) -> None:
        import psycopg
        from sqlalchemy.engine import make_url

        dsn = make_url(psycopg_url(self.url)).set(drivername="postgresql") \
            .render_as_string(hide_password=False)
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

    def stop(self) -> None:
        self._stopping.set()
        self.join(3)
