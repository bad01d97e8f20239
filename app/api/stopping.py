"""The API's side of the safety stop: the stop line first, the store's record when it can.

`POST /api/jobs/{id}/stop` reads the job (a snapshot read, which neither SQLite's write lock
nor a full disk holds up), raises the job's flag on the stop line (and, on PostgreSQL, sends
the notification remote workers relay), and only then records the request in the store. The
record runs on a thread of its own that tries again until the store takes it, so the answer
waits at most RECORD_WAIT_S for it: 200 when it is in, 202 when the flag is up and the record
still waits. None of this runs on the thread pool that event streams and other routes share.
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor

from app.errors import Conflict, NotFound
from app.store import control
from app.store import queries as q
from app.store.db import Database, libpq_dsn
from app.store.stop_line import StopLine, notify_stop
from app.store.tables import TERMINAL_STATES, Job

log = logging.getLogger(__name__)
RECORD_WAIT_S = 0.15  # how long the answer waits for the store's record
RECORD_GIVE_UP_S = 600.0  # a record the store has not taken by then is dropped (logged)
FLAGGED = ("running", "queued")  # a worker may hold these, or claim them before the record


class StopDesk:
    """Carries safety stops for one API process."""

    def __init__(self, db: Database, line: StopLine):
        self.db, self.line = db, line
        self._reads = ThreadPoolExecutor(4, thread_name_prefix="stop-read")
        self._dsn = libpq_dsn(db.url) if db.is_postgres else None
        self._pending: dict[str, Future] = {}
        self._lock = threading.Lock()

    async def stop(self, job_id: str) -> tuple[Job, bool]:
        """Stop the job: (the job as recorded, or as read when the record still waits;
        whether the store has the request)."""
        requested_at = time.time()
        try:
            job = await asyncio.get_running_loop().run_in_executor(self._reads, q.get_job,
                                                                    self.db, job_id)
        except NotFound:
            raise
        except Exception:  # the store cannot even be read: halt whatever runs under that id
            self.line.send(job_id, requested_at)
            raise
        if job.status in TERMINAL_STATES:
            raise Conflict(f"job {job_id} is {job.status}; it has ended and holds no arm")
        if job.status in FLAGGED:
            self.line.send(job_id, requested_at)
            if self._dsn is not None:
                self._reads.submit(notify_stop, self._dsn, job_id, requested_at)
        record = self._record(job_id, requested_at)
        try:
            return await asyncio.wait_for(asyncio.shield(asyncio.wrap_future(record)),
                                          RECORD_WAIT_S), True
        except TimeoutError:
            job.stop_requested, job.stop_requested_at = True, requested_at
            return job, False

    def _record(self, job_id: str, requested_at: float) -> Future:
        """The store's record of the request, on a thread of its own (one per job)."""
        with self._lock:
            pending = self._pending.get(job_id)
            if pending is not None and not pending.done():
                return pending  # the first press's record carries this one too
            future: Future = Future()
            self._pending[job_id] = future
        threading.Thread(target=self._keep_trying, args=(job_id, requested_at, future),
                         name=f"stop-record-{job_id[:8]}", daemon=True).start()
        return future

    def _keep_trying(self, job_id: str, requested_at: float, future: Future) -> None:
        deadline = time.monotonic() + RECORD_GIVE_UP_S
        while True:
            try:
                job = control.request_stop(self.db, job_id, requested_at)
                if job.status != "running":  # parked in the store: no worker needs the flag
                    self.line.clear(job_id)
                future.set_result(job)
                return
            except Conflict as exc:  # it ended meanwhile: nothing left to stop
                self.line.clear(job_id)
                future.set_exception(exc)
                return
            except Exception as exc:  # locked, full disk: the flag holds the arm meanwhile
                if time.monotonic() > deadline:
                    log.error("stop of %s never reached the store: %s", job_id, exc)
                    future.set_exception(exc)
                    return
                log.warning("stop of %s not recorded yet (%s); trying again", job_id,
                            str(exc).splitlines()[0][:120])
                time.sleep(0.5)
            finally:
                with self._lock:
                    if future.done() and self._pending.get(job_id) is future:
                        del self._pending[job_id]

    def close(self) -> None:
        self._reads.shutdown(wait=False, cancel_futures=True)
