"""Worker processes for a benchmark: the service's own worker loop, quieter, with a memory probe.

Like `app.jobs.executor.LocalExecutor` (spawned interpreters running `serve_forever`), but its
workers log warnings only, so their lines do not break the progress bar, and the pool can read
each worker's peak resident memory (VmHWM) before it stops them.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import signal
import threading
from multiprocessing.process import BaseProcess

from app.bench.memory import peak_rss_mb
from app.config import Settings
from app.jobs.worker import serve_forever

# One BLAS thread per worker: the pool already runs one process per core, and the marker plane
# fit's SVD with OpenBLAS's default thread per core spins threads against the other worker
# (measured: 17% more CPU per SB job). Spawned children inherit the environment at start, before
# they import numpy; a value the user set wins.
SINGLE_THREAD_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def bench_worker_main(settings_json: str) -> None:
    """Entry point of a benchmark worker process."""
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s worker %(message)s")
    settings = Settings.model_validate_json(settings_json)
    stopping = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stopping.set())
    signal.signal(signal.SIGINT, lambda *_: stopping.set())
    serve_forever(settings, stopping)


class WorkerPool:
    """N spawned worker processes on the benchmark's store, restarted if one dies."""

    def __init__(self, settings: Settings, n: int):
        self.settings, self.n = settings, n
        self._ctx = mp.get_context("spawn")  # a fresh interpreter: no pybullet state inherited
        self.procs: list[BaseProcess] = []
        self.restarts = 0
        self.peaks_mb: dict[int, float] = {}

    def _spawn(self) -> BaseProcess:
        proc = self._ctx.Process(target=bench_worker_main,
                                 args=(self.settings.model_dump_json(),),
                                 name="actflex-bench-worker", daemon=True)
        added = [name for name in SINGLE_THREAD_ENV if name not in os.environ]
        os.environ.update(dict.fromkeys(added, "1"))
        try:
            proc.start()
        finally:  # only the child gets them; this process's environment is left as it was
            for name in added:
                os.environ.pop(name, None)
        return proc

    def start(self) -> None:
        """Start the workers."""
        self.procs = [self._spawn() for _ in range(self.n)]

    def check(self) -> None:
        """Remember each worker's peak memory and replace any that died (its job is
        reclaimed by lease expiry, as in the service)."""
        for i, proc in enumerate(self.procs):
            if proc.pid is not None and (peak := peak_rss_mb(proc.pid)) is not None:
                self.peaks_mb[proc.pid] = max(peak, self.peaks_mb.get(proc.pid, 0.0))
            if not proc.is_alive():
                self.procs[i] = self._spawn()
                self.restarts += 1

    def stop(self, timeout: float = 10.0) -> None:
        """Record peaks, ask every worker to stop (SIGTERM), wait, then kill stragglers."""
        for proc in self.procs:
            if proc.pid is not None and (peak := peak_rss_mb(proc.pid)) is not None:
                self.peaks_mb[proc.pid] = max(peak, self.peaks_mb.get(proc.pid, 0.0))
        for proc in self.procs:
            if proc.is_alive():
                proc.terminate()
        for proc in self.procs:
            proc.join(timeout)
            if proc.is_alive():
                proc.kill()
                proc.join(2)
