"""/api/health lists every worker of the store by heartbeat, not only the API's children."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from conftest import ROOT


def _listed(client, pid: int) -> bool:
    return any(w["pid"] == pid for w in client.get("/api/health").json()["workers"])


def _wait(predicate, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.2)
    return False


def test_standalone_workers_are_listed_while_they_beat(server_factory):
    server = server_factory(ACTFLEX_WORKERS="0", ACTFLEX_VISER_PORT="0")
    env = {**os.environ, "ACTFLEX_DATABASE_URL": f"sqlite:///{server.db_path}",
           "ACTFLEX_HEARTBEAT_SECONDS": "0.5", "ACTFLEX_LEASE_SECONDS": "2"}
    start = [sys.executable, "-m", "app.cli", "worker"]
    killed = subprocess.Popen(start, cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    stopped = subprocess.Popen(start, cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    try:
        with server.client() as c:
            assert _wait(lambda: _listed(c, killed.pid) and _listed(c, stopped.pid), 60)
            worker = next(w for w in c.get("/api/health").json()["workers"]
                          if w["pid"] == killed.pid)
            assert worker["id"].split(":")[1] == str(killed.pid) and worker["host"]
            assert c.get("/api/health").json()["local_worker_pids"] == []
            # A clean stop removes the row at once; a killed worker drops out once its
            # heartbeat is older than a lease (4 s on this test server).
            stopped.send_signal(signal.SIGTERM)
            stopped.wait(30)
            assert not _listed(c, stopped.pid)
            killed.kill()
            killed.wait(10)
            gone_at = time.monotonic()
            assert _wait(lambda: not _listed(c, killed.pid), 15)
            assert time.monotonic() - gone_at <= 10
    finally:
        for proc in (killed, stopped):
            if proc.poll() is None:
                proc.kill()
