"""A worker process: claims queued jobs one at a time and runs them.

Each worker owns one pybullet client at a time (threads would gain nothing under the GIL).
SIGTERM asks it to stop: the running job is handed back to the queue at the next step boundary.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import logging
import os
import signal
import socket
import threading
import time
import uuid
from typing import Any

from sqlalchemy.exc import DBAPIError

from app import logs
from app.config import Settings
from app.jobs import tracing
from app.jobs.results import LOST
from app.jobs.runner import run_job
from app.llm.registry import build_registry
from app.store import queries as q
from app.store import questions
from app.store.db import Database, libpq_dsn, open_database
from app.store.doorbell import Doorbell
from app.store.stop_line import StopRelay, line_for

log = logging.getLogger(__name__)


def _libc() -> ctypes.CDLL | None:
    """The C library, where it has glibc's malloc_trim; None elsewhere."""
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name) if name else None
    except OSError:
        return None
    return libc if libc is not None and hasattr(libc, "malloc_trim") else None


_LIBC = _libc()


M_ARENA_MAX = -8  # glibc's mallopt parameter number
WORKER_ARENAS = 2


def limit_arenas() -> None:
    """At most WORKER_ARENAS malloc arenas: each model call runs on a thread of its own, and
    a thread's arena keeps its fragments. Measured over 200 realistic SB jobs: +5.6 % from
    the 20th job on with two arenas, +8.4 % with glibc's default (16 on two cores)."""
    if _LIBC is not None:
        _LIBC.mallopt(M_ARENA_MAX, WORKER_ARENAS)


def give_back_freed_memory() -> None:
    """Return the heap pages a finished job freed to the system (glibc's malloc_trim).

    The allocator keeps freed memory for reuse, in every thread's arena: a worker's resident
    size after a realistic-camera job was ~285 MiB with ~85 MiB of it free (measured: 201 MiB
    after the trim), and the next job's peaks reuse it anyway.
    """
    if _LIBC is not None:
        _LIBC.malloc_trim(0)


def worker_id() -> str:
    """A name unique to this process, shown as the lease owner."""
    return f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:6]}"


def serve_forever(settings: Settings, stopping: threading.Event | None = None,
                  max_jobs: int | None = None) -> int:
    """Claim and run jobs until `stopping` is set (or `max_jobs` ran); returns jobs run."""
    stopping = stopping or threading.Event()
    limit_arenas()
    tracing.start()  # only with OTEL_EXPORTER_OTLP_ENDPOINT set
    db = open_database(settings.database_url, settings.sqlite_busy_timeout_ms)
    registry = build_registry(settings, recorded=lambda job_id: q.recorded_calls(db, job_id))
    owner = worker_id()
    named = logs.WORKER.set(owner)
    done = 0
    log.info("worker %s polling %s", owner, settings.database_url)
    beat = WorkerHeartbeat(db, owner, settings.heartbeat_seconds)
    beat.start()
    bell = Doorbell(db.doorbell)
    # What start-up made lives as long as the worker: frozen, the per-job collection skips it.
    # Garbage first, or whatever start-up (or an earlier call) dropped in cycles stays forever.
    gc.collect()
    gc.freeze()
    # A PostgreSQL store's stops may come from an API on another host: relay them to this
    # machine's stop line, which the job's heartbeat watches.
    relay = StopRelay(libpq_dsn(db.url), line_for(settings.database_url, settings.stop_dir)) \
        if db.is_postgres else None
    if relay is not None:
        relay.start()
    try:
        next_expiry_check = 0.0
        while not stopping.is_set() and (max_jobs is None or done < max_jobs):
            try:
                if time.monotonic() >= next_expiry_check:  # unanswered prompts: the policy
                    questions.expire_prompts(db, settings.prompt_timeout_policy)
                    next_expiry_check = time.monotonic() + 5.0
                job = q.claim_job(db, owner, settings.lease_seconds, settings.max_job_attempts)
            except DBAPIError as exc:  # the store is away (a restart): keep polling, gently
                log.warning("store unavailable (%s); polling again in 1 s",
                            str(exc).splitlines()[0])
                stopping.wait(1.0)
                continue
            if job is None:
                bell.wait(settings.poll_seconds)  # a job queued here rings it at once
                continue
            beat.job_id = job.id
            _run_claimed(db, settings, registry, job, owner, stopping)
            done += 1
            beat.job_id, beat.jobs_done = None, done
    finally:
        logs.WORKER.reset(named)
        bell.close()
        beat.stop()
        if relay is not None:
            relay.stop()
        tracing.shutdown()  # what the batch still holds is sent before the worker goes
        db.dispose()
    return done


def _run_claimed(db: Database, settings: Settings, registry: Any, job: Any, owner: str,
                 stopping: threading.Event) -> str:
    """Run one claimed job with its id in every log line, then free what it left behind."""
    job_context = logs.JOB.set(job.id)
    try:
        status = run_job(db, settings, registry, job, owner, stopping)
    except DBAPIError as exc:
        # The store went away while the job ended: its lease runs out and a worker (maybe
        # this one) claims it again and resumes from its last finished step.
        log.warning("job %s: store unavailable while ending it (%s); it will be reclaimed",
                    job.id, str(exc).splitlines()[0])
        status = LOST
    log.info("job %s -> %s", job.id, status, extra={"status": status})
    logs.JOB.reset(job_context)
    logs.STEP.set(None)
    # A job leaves reference cycles that hold large native buffers (frames, depth maps); the
    # collector's oldest generation runs too seldom to free them, so a worker grew by
    # hundreds of MiB over tens of jobs. Collect once per job.
    gc.collect()
    give_back_freed_memory()
    return status


class WorkerHeartbeat(threading.Thread):
    """Tells the store this worker is alive every heartbeat, so /api/health can list the
    workers of every host, not only the API's own children."""

    def __init__(self, db: Database, owner: str, every_s: float):
        super().__init__(name="worker-heartbeat", daemon=True)
        self.db, self.owner, self.every_s = db, owner, every_s
        self.job_id: str | None = None
        self.jobs_done = 0
        self._stop_event = threading.Event()

    def run(self) -> None:
        while True:
            try:
                q.worker_beat(self.db, self.owner, host=socket.gethostname(), pid=os.getpid(),
                              job_id=self.job_id, jobs_done=self.jobs_done)
            except Exception:  # a busy store must not stop the beat; try again next time
                log.exception("worker heartbeat failed")
            if self._stop_event.wait(self.every_s):
                return

    def stop(self) -> None:
        """Stop beating and remove this worker's row (it stopped cleanly)."""
        self._stop_event.set()
        self.join(5)
        try:
            q.worker_gone(self.db, self.owner)
        except Exception:
            log.exception("could not remove the worker row")


def process_main(settings_json: str) -> None:
    """Entry point of a worker process started by the API (settings passed as JSON)."""
    settings = Settings.model_validate_json(settings_json)
    logs.setup(settings.log_format, settings.log_level)
    # Workers yield the CPU to the API process, so reads stay fast while jobs run (p99 of job
    # reads with 4 jobs on 2 cores: 62 ms at equal priority, 30 ms niced).
    os.nice(settings.worker_nice)
    stopping = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stopping.set())
    signal.signal(signal.SIGINT, lambda *_: stopping.set())
    die_with_parent(stopping)
    serve_forever(settings, stopping)


PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with_parent(stopping: threading.Event, every_s: float = 0.5) -> None:
    """Stop this worker when the process that started it (the API) dies, even by SIGKILL:
    a worker nobody supervises would go on claiming jobs unseen. The kernel sends SIGTERM on
    the parent's death where it can (Linux); a thread watching the parent pid covers the rest
    (and a parent that died before this line ran: multiprocessing knows its pid)."""
    import multiprocessing

    started_by = multiprocessing.parent_process()
    parent = started_by.pid if started_by is not None and started_by.pid else os.getppid()
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass  # not Linux: the watcher alone

    def watch() -> None:
        while not stopping.wait(every_s):
            if os.getppid() != parent:
                log.warning("the process that started this worker is gone; stopping")
                stopping.set()

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()
