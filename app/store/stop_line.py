"""The safety stop's own path to a worker, beside the store.

A stop must reach the arm even when the store cannot take a write (another process holds
SQLite's lock, the disk is full, PostgreSQL is slow). So `POST /api/jobs/{id}/stop` first
drops a flag here and only then records the request in the store:

- On one machine the flag is a small file named after the job in a folder of shared memory
  (`/dev/shm`, RAM: a full disk does not touch it), one folder per store. Each running job's
  heartbeat looks for its file every 20 ms (a `stat`, microseconds).
- On PostgreSQL the API also sends `NOTIFY actflex_stop` with the job id and the request's
  time. Every worker process listens (`StopRelay`) and drops the same flag in its own
  machine's folder, so a worker on another host halts as fast as a local one. NOTIFY takes no
  row lock, so a locked job row does not delay it.

The flag holds the request's time (for the halt's latency when the store has not recorded it
yet). It is removed when the job parks, ends or is resumed.
"""

from __future__ import annotations

import hashlib
import logging
import os
import re
import tempfile
import threading
from pathlib import Path

log = logging.getLogger(__name__)
CHANNEL = "actflex_stop"
SHARED_MEMORY = Path("/dev/shm")
_JOB_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")  # what may name a flag file


def default_folder(database_url: str) -> Path:
    """The flags' folder of one store: in shared memory when the machine has it."""
    base = SHARED_MEMORY if SHARED_MEMORY.is_dir() and os.access(SHARED_MEMORY, os.W_OK) \
        else Path(tempfile.gettempdir())
    store = hashlib.sha256(database_url.encode()).hexdigest()[:16]
    return base / "actflex-stop" / store


class StopLine:
    """Stop flags for the jobs of one store on this machine."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)

    def _path(self, job_id: str) -> Path | None:
        return self.folder / job_id if _JOB_ID.match(job_id) else None

    def send(self, job_id: str, requested_at: float) -> bool:
        """Raise the job's flag (written whole, then renamed: a reader never sees half)."""
        path = self._path(job_id)
        if path is None:
            return False
        try:
            self.folder.mkdir(parents=True, exist_ok=True, mode=0o700)
            partial = path.with_name(f".{job_id}.{os.getpid()}.{threading.get_ident()}")
            partial.write_text(repr(requested_at))
            os.replace(partial, path)
            return True
        except OSError as exc:  # the store's record still stops it, at the store's pace
            log.warning("stop flag for %s not written: %s", job_id, exc)
            return False

    def requested_at(self, job_id: str) -> float | None:
        """The time of the job's stop request, if its flag is up."""
        path = self._path(job_id)
        try:
            return float(path.read_text()) if path is not None else None
        except (OSError, ValueError):
            return None

    def clear(self, job_id: str) -> None:
        """Lower the job's flag (parked, ended or resumed)."""
        path = self._path(job_id)
        if path is not None:
            path.unlink(missing_ok=True)


def notify_stop(dsn: str, job_id: str, requested_at: float, timeout_s: float = 2.0) -> bool:
    """Tell every listening worker of a PostgreSQL store (NOTIFY, on a connection of its own)."""
    import psycopg

    try:
        with psycopg.connect(dsn, autocommit=True, connect_timeout=max(1, int(timeout_s))) as c:
            c.execute("SELECT pg_notify(%s, %s)", (CHANNEL, f"{job_id} {requested_at!r}"))
        return True
    except psycopg.Error as exc:
        log.warning("stop notification for %s not sent: %s", job_id, exc)
        return False


class StopRelay(threading.Thread):
    """A worker's listener on a PostgreSQL store: each stop notification becomes a local flag."""

    def __init__(self, dsn: str, line: StopLine):
        super().__init__(name="stop-relay", daemon=True)
        self.dsn, self.line = dsn, line
        self._stopping = threading.Event()
        self.connected = threading.Event()

    def run(self) -> None:
        import psycopg

        while not self._stopping.is_set():
            try:
                with psycopg.connect(self.dsn, autocommit=True, connect_timeout=5) as conn:
                    conn.execute(f"LISTEN {CHANNEL}")
                    self.connected.set()
                    while not self._stopping.is_set():
                        for note in conn.notifies(timeout=1.0):
                            self._relay(note.payload)
            except Exception as exc:  # the server went away: listen again
                self.connected.clear()
                if not self._stopping.is_set():
                    log.warning("stop relay lost its connection (%s); reconnecting", exc)
                    self._stopping.wait(1.0)

    def _relay(self, payload: str) -> None:
        job_id, _, at = payload.partition(" ")
        try:
            self.line.send(job_id, float(at))
        except ValueError:
            log.warning("stop notification %r is not '<job> <time>'", payload[:80])

    def stop(self) -> None:
        self._stopping.set()
        self.join(3)


def line_for(database_url: str, stop_dir: str = "") -> StopLine:
    """The stop line of a store: `stop_dir` when set, else the store's default folder."""
    return StopLine(Path(stop_dir) if stop_dir else default_folder(database_url))
