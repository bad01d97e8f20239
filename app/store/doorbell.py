"""Waking idle workers the moment a job is queued, instead of at their next look.

Every worker process on this machine binds a datagram socket in a folder of the store's
(beside the stop line's flags, in shared memory: `.wake/` of `stop_line.default_folder`). When
a transaction that queued a job commits (`job.queued`, `job.resumed`, `job.requeued`: see
`event_log`), one byte goes to every socket there; a worker waiting between its looks at the
queue wakes at once and claims. The looks stay (`ACTFLEX_POLL_SECONDS`): they find what a
worker on another machine, or a lost datagram, would otherwise leave waiting.
"""

from __future__ import annotations

import logging
import os
import select
import socket
import uuid
from pathlib import Path

from app.store.stop_line import default_folder

log = logging.getLogger(__name__)
WAKE_EVENTS = ("job.queued", "job.resumed", "job.requeued")


def folder_of(database_url: str) -> Path:
    """The store's doorbell folder (`.wake` cannot name a job's stop flag)."""
    return default_folder(database_url) / ".wake"


def ring(folder: Path) -> int:
    """One byte to every worker's socket in `folder`; returns how many took it. A socket file
    whose worker is gone is removed."""
    rung = 0
    try:
        paths = list(folder.glob("w-*"))
    except OSError:
        return 0
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as out:
        out.setblocking(False)
        for path in paths:
            try:
                out.sendto(b"1", str(path))
                rung += 1
            except (ConnectionRefusedError, FileNotFoundError):
                path.unlink(missing_ok=True)  # its worker died without cleaning up
            except OSError:  # a full queue: that worker is awake already
                pass
    return rung


class Doorbell:
    """A worker's socket: `wait(timeout)` returns early when someone rings."""

    def __init__(self, folder: Path):
        self.path = folder / f"w-{os.getpid()}-{uuid.uuid4().hex[:6]}"
        self.sock: socket.socket | None = None
        try:
            folder.mkdir(parents=True, exist_ok=True, mode=0o700)
            sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
            sock.bind(str(self.path))
            sock.setblocking(False)
            self.sock = sock
        except OSError as exc:  # no doorbell: the worker still looks every poll interval
            log.warning("no doorbell at %s (%s); polling only", self.path, exc)

    def wait(self, timeout: float) -> bool:
        """Sleep up to `timeout` s; True if rung (every ring so far is taken at once)."""
        if self.sock is None:
            return False
        ready, _, _ = select.select([self.sock], [], [], timeout)
        if not ready:
            return False
        try:
            while self.sock.recv(64):
                pass
        except BlockingIOError:
            pass
        return True

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close()
            self.path.unlink(missing_ok=True)
