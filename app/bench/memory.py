"""Memory of a live process, read from /proc (Linux)."""

from __future__ import annotations

from pathlib import Path


def _status_kib(pid: int, field: str) -> int | None:
    """One `VmXXX:` figure of /proc/PID/status in KiB; None once the process is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(f"{field}:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def peak_rss_mb(pid: int) -> float | None:
    """A live process's peak resident set size (VmHWM) in MiB; None if it is gone."""
    kib = _status_kib(pid, "VmHWM")
    return None if kib is None else kib / 1024


def rss_mb(pid: int) -> float | None:
    """A live process's resident set size now (VmRSS) in MiB; None if it is gone."""
    kib = _status_kib(pid, "VmRSS")
    return None if kib is None else kib / 1024
