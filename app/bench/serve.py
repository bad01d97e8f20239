"""`actflex serve` started by a benchmark: on a free loopback port, waited for until it answers."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from typing import IO

import httpx


def poll_until(condition, timeout: float = 120.0, what: str = "condition"):
    """Call `condition` every 20 ms until it returns something true (returned); TimeoutError
    after `timeout` seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.02)
    raise TimeoutError(f"timed out waiting for {what}")


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_api(env: dict[str, str], *, log: IO[bytes] | int = subprocess.DEVNULL,
              workers: int = 0, timeout_s: float = 60.0) -> tuple[subprocess.Popen, str]:
    """The server process and its URL, once /api/health answers (listing `workers` workers).

    `env` is added to this process's environment; the server binds 127.0.0.1 and has no 3D
    view. RuntimeError if it exits or does not answer within `timeout_s`."""
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "app.cli", "serve"],
                            env={**os.environ, "ACTFLEX_HOST": "127.0.0.1",
                                 "ACTFLEX_PORT": str(port), "ACTFLEX_VISER_PORT": "0",
                                 "ACTFLEX_WORKERS": str(workers), **env},
                            stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            health = httpx.get(f"{url}/api/health", timeout=2)
            if health.status_code == 200 and len(health.json().get("workers", [])) >= workers:
                return proc, url
        except (httpx.HTTPError, ValueError):
            pass
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            raise RuntimeError(f"the API did not start (exit code {proc.poll()})")
        time.sleep(0.2)
