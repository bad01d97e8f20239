"""The executor: starts and supervises worker processes on this machine.

It is the seam where a distributed engine would plug in later; today it is N local processes
started with `spawn` (a fresh interpreter, so no pybullet or SQLite state is inherited) and
restarted if one dies.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import socket
import threading
from collections.abc import Callable
from multiprocessing.process import BaseProcess

from app.config import Settings
from app.jobs.worker import process_main

log = logging.getLogger(__name__)

# One BLAS thread per worker: there is already one worker process per core, and a BLAS pool
# per worker spins threads against the other workers (measured: 17% more CPU per SB job).
# Children inherit the environment at start, before they import numpy; a value the user set
# wins.
SINGLE_THREAD_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


class LocalExecutor:
    """Keeps `workers` worker processes alive until `stop()`.

    `supervise` runs a thread that restarts dead workers every second; without it the owner
    calls `check()` itself (the benchmark does, between progress updates).
    """

    def __init__(self, settings: Settings, *, workers: int | None = None,
                 entry: Callable[[str], None] = process_main, name: str = "actflex-worker",
                 supervise: bool = True):
        self.settings = settings
        self.workers = settings.workers if workers is None else workers
        self._entry, self._name = entry, name
        self._ctx = mp.get_context("spawn")
        self._procs: list[BaseProcess] = []
        self._stop = threading.Event()
        self._monitor = (threading.Thread(target=self._supervise, name="executor", daemon=True)
                         if supervise else None)
        self.restarts = 0

    def start(self) -> None:
        """Start the workers (and the supervisor thread)."""
        self._procs = [self._spawn() for _ in range(self.workers)]
        if self._monitor:
            self._monitor.start()

    def _spawn(self) -> BaseProcess:
        proc = self._ctx.Process(target=self._entry, args=(self.settings.model_dump_json(),),
                                 name=self._name, daemon=True)
        added = [name for name in SINGLE_THREAD_ENV if name not in os.environ]
        os.environ.update(dict.fromkeys(added, "1"))
        try:
            proc.start()
        finally:  # only the child gets them; this process's environment stays as it was
            for name in added:
                os.environ.pop(name, None)
        return proc

    def check(self) -> None:
        """Replace any worker that died; its job is reclaimed when its lease expires."""
        for i, proc in enumerate(self._procs):
            if not proc.is_alive() and not self._stop.is_set():
                log.warning("worker pid %s exited with %s; starting another",
                            proc.pid, proc.exitcode)
                self._procs[i] = self._spawn()
                self.restarts += 1

    def _supervise(self) -> None:
        while not self._stop.wait(1.0):
            self.check()

    def pids(self) -> list[int]:
        """Process ids of the live workers."""
        return [p.pid for p in self._procs if p.is_alive() and p.pid is not None]

    def stop(self, timeout: float = 10.0) -> None:
        """Ask every worker to stop (SIGTERM), wait, then kill stragglers."""
        self._stop.set()
        for proc in self._procs:
            if proc.is_alive():
                proc.terminate()
        for proc in self._procs:
            proc.join(timeout)
            if proc.is_alive():
                proc.kill()
                proc.join(2)


def serve_processes(settings: Settings, concurrency: int, stopping: threading.Event) -> None:
    """`actflex worker --concurrency N`: N worker processes on this host, each claiming one
    job at a time, restarted if one dies, until `stopping` is set (then each hands its job
    back at its next step boundary)."""
    executor = LocalExecutor(settings, workers=concurrency)
    executor.start()
    log.info("%d workers on %s: pids %s", concurrency, socket.gethostname(), executor.pids())
    try:
        stopping.wait()
    finally:
        executor.stop(timeout=settings.lease_seconds)
