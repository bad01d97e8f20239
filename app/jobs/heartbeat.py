"""The heartbeat of a running job: it renews the lease and notices requests and a safety stop."""

from __future__ import annotations

import logging
import threading
import time

from app.config import Settings
from app.errors import LeaseLost
from app.store import control
from app.store import queries as q
from app.store.db import Database
from app.store.stop_line import StopLine, line_for

log = logging.getLogger(__name__)


class Heartbeat(threading.Thread):
    """Renews the job's lease in the background and notices requests or a lost lease.

    The stop flag is read every `STOP_POLL_S`, the other requests every `POLL_S` (snapshot
    reads); the lease is renewed (a write) only every heartbeat. A safety stop is the halt:
    the moment this thread sees it, it sets `halt`, after which nothing commands the arm (the
    control loop brakes at its next tick; IK, planning, model calls and the loop give up), and
    records `job.halted` with the latency from the request and what the job was doing
    (`phase`, kept up to date by the cell and the module caller). The stop arrives by two
    paths: the stop line's flag (app/store/stop_line.py, watched on its own thread, never
    waiting on the store) and the store's stop flag (for a request recorded by another way).
    """

    STOP_POLL_S = 0.02
    POLL_S = 0.1

    def __init__(self, db: Database, job_id: str, owner: str, settings: Settings,
                 line: StopLine | None = None):
        super().__init__(name=f"heartbeat-{job_id[:8]}", daemon=True)
        self.db, self.job_id, self.owner, self.settings = db, job_id, owner, settings
        self.line = line or line_for(settings.database_url, settings.stop_dir)
        # The stop line is watched on a thread of its own: the store's reads and writes on
        # this one may wait on a lock, the line never does.
        self._watch = threading.Thread(target=self._watch_line, daemon=True,
                                       name=f"stop-watch-{job_id[:8]}")
        self._halting = threading.Lock()
        self.cancel_requested = False
        self.pause_requested = False
        self.lease_lost = False
        self.halt = threading.Event()  # safety stop, shared with the cell and the caller
        self.halt_recorded = threading.Event()  # the job.halted event is in the store
        self.phase = "setup"  # what the job is doing: model:<module>, ik, planning, ...
        self.step: int | None = None
        self._stop_event = threading.Event()

    def set_phase(self, phase: str) -> None:
        """What the job is doing now (for the record of a halt)."""
        self.phase = phase

    def start(self) -> None:
        super().start()
        self._watch.start()

    def _watch_line(self) -> None:
        while not self._stop_event.wait(self.STOP_POLL_S) and not self.halt.is_set():
            requested = self.line.requested_at(self.job_id)
            if requested is not None:
                self._halt(requested)

    def run(self) -> None:
        next_renewal = time.monotonic() + self.settings.heartbeat_seconds
        next_poll = time.monotonic()
        while not self._stop_event.wait(self.STOP_POLL_S):
            try:
                if not self.halt.is_set() and control.stop_requested(self.db, self.job_id):
                    self._halt()
                now = time.monotonic()
                if now >= next_renewal:
                    requests = q.renew_lease(self.db, self.job_id, self.owner,
                                             self.settings.lease_seconds)
                    next_renewal = time.monotonic() + self.settings.heartbeat_seconds
                elif now >= next_poll:
                    requests = q.job_requests(self.db, self.job_id)
                else:
                    continue
                next_poll = now + self.POLL_S
                self.cancel_requested, self.pause_requested = requests.cancel, requests.pause
                if requests.stop and not self.halt.is_set():
                    self._halt()
            except LeaseLost:
                self.lease_lost = True
                return
            except Exception:  # a busy database must not kill the heartbeat; retry next beat
                log.exception("lease renewal failed for %s", self.job_id)

    def _halt(self, requested_at: float | None = None) -> None:
        """Halt now, then record it: the store's write lock may keep the record waiting."""
        seen, phase = time.time(), self.phase
        with self._halting:  # the line and the store may both say stop: one halt
            if self.halt.is_set():
                return
            self.halt.set()
        requested_at = requested_at or self.line.requested_at(self.job_id)
        try:
            latency = control.record_halt(self.db, self.job_id, seen, phase, self.step,
                                          requested_at)
            log.info("job %s halted %s ms after the stop request, during %s", self.job_id,
                     latency, phase)
        finally:
            self.halt_recorded.set()

    def stop(self) -> None:
        self._stop_event.set()
