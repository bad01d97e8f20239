"""The executor: starts and supervises worker processes on this machine.

It is the seam where a distributed engine would plug in later; today it is N local processes
started with `spawn` (a fresh interpreter, so no pybullet or SQLite state is inherited) and
restarted if one dies.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import threading
from multiprocessing.process import BaseProcess

from app.config import Settings
from app.jobs.worker import process_main

log = logging.getLogger(__name__)


class LocalExecutor:
    """Keeps `settings.workers` worker processes alive until `stop()`."""

    def __init__(self, settings: Settings):
        self.settings = settings
        self._ctx = mp.get_context("spawn")
        self._procs: list[BaseProcess] = []
        self._stop = threading.Event()
        self._monitor = threading.Thread(target=self._supervise, name="executor", daemon=True)
        self.restarts = 0

    def start(self) -> None:
        """Start the workers and the supervisor thread."""
        self._procs = [self._spawn() for _ in range(self.settings.workers)]
        self._monitor.start()

    def _spawn(self) -> BaseProcess:
        proc = self._ctx.Process(target=process_main, args=(self.settings.model_dump_json(),),
                                 name="actflex-worker", daemon=True)
        proc.start()
        return proc

    def _supervise(self) -> None:
        # A killed worker leaves its job with an expiring lease; a new worker reclaims it.
        while not self._stop.wait(1.0):
            for i, proc in enumerate(self._procs):
                if not proc.is_alive() and not self._stop.is_set():
                    log.warning("worker pid %s exited with %s; starting another",
                                proc.pid, proc.exitcode)
                    self._procs[i] = self._spawn()
                    self.restarts += 1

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
