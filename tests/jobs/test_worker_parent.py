"""Workers die with the API that started them, even when only the API is killed with SIGKILL."""

from __future__ import annotations

import time
from pathlib import Path

from conftest import start_server


def _alive(pid: int) -> bool:
    """Whether the process runs (a zombie waiting to be reaped does not count)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "\nState:\tZ" not in status


def test_workers_stop_when_their_api_is_killed(tmp_path):
    server = start_server(tmp_path / "svc", ACTFLEX_WORKERS="2")
    try:
        with server.client() as c:
            deadline = time.monotonic() + 30
            pids: list[int] = []
            while time.monotonic() < deadline and len(pids) < 2:
                pids = c.get("/api/health").json()["local_worker_pids"]
                time.sleep(0.2)
        assert len(pids) == 2 and all(_alive(p) for p in pids)
        server.proc.kill()  # the API process alone, not its process group
        server.proc.wait(10)
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and any(_alive(p) for p in pids):
            time.sleep(0.2)
        assert not any(_alive(p) for p in pids), "workers outlived their API"
    finally:
        server.stop()
