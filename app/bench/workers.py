"""Worker processes for a benchmark: the service's own executor and worker loop, quieter, with
a memory probe."""

from __future__ import annotations

from app.bench.memory import peak_rss_mb
from app.config import Settings
from app.jobs.executor import LocalExecutor
from app.jobs.worker import process_main


def bench_worker_main(settings_json: str) -> None:
    """The service's worker, logging warnings only so its lines do not break the progress
    bar."""
    settings = Settings.model_validate_json(settings_json)
    process_main(settings.model_copy(update={"log_level": "WARNING"}).model_dump_json())


class WorkerPool(LocalExecutor):
    """N workers on the benchmark's store that also track each one's peak resident memory."""

    def __init__(self, settings: Settings, n: int):
        super().__init__(settings, workers=n, entry=bench_worker_main,
                         name="actflex-bench-worker", supervise=False)
        self.peaks_mb: dict[int, float] = {}

    def _record_peaks(self) -> None:
        for proc in self._procs:
            if proc.pid is not None and (peak := peak_rss_mb(proc.pid)) is not None:
                self.peaks_mb[proc.pid] = max(peak, self.peaks_mb.get(proc.pid, 0.0))

    def check(self) -> None:
        """Remember peak memory (VmHWM), then replace dead workers."""
        self._record_peaks()
        super().check()

    def stop(self, timeout: float = 10.0) -> None:
        """Record the peaks one last time, then stop the workers."""
        self._record_peaks()
        super().stop(timeout)
