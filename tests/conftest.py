"""Shared fixtures: real uvicorn servers on 127.0.0.1 with their own SQLite file and TMPDIR."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest

ROOT = Path(__file__).resolve().parent.parent


def free_port() -> int:
    return free_ports(1)[0]


def free_ports(n: int) -> list[int]:
    """`n` distinct loopback ports nothing listens on now. Held open together while they are
    picked: one at a time, the system may hand the same port out twice (the API and its 3D
    view then collide)."""
    sockets = [socket.socket() for _ in range(n)]
    try:
        for s in sockets:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in sockets]
    finally:
        for s in sockets:
            s.close()


@dataclass
class Server:
    """A running `actflex serve` subprocess and where its files live."""

    url: str
    db_path: Path
    tmp_dir: Path
    proc: subprocess.Popen

    def client(self, **kw) -> httpx.Client:
        return httpx.Client(base_url=self.url, timeout=30, **kw)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)


def start_server(base: Path, **env: str) -> Server:
    """Start the service on a free loopback port and wait until /api/health answers."""
    base.mkdir(parents=True, exist_ok=True)
    tmp_dir = base / "tmp"
    tmp_dir.mkdir(exist_ok=True)
    db_path = base / "actflex.db"
    port, viser_port = free_ports(2)
    full_env = {**os.environ, "ACTFLEX_DATABASE_URL": f"sqlite:///{db_path}",
                "ACTFLEX_PORT": str(port), "ACTFLEX_HOST": "127.0.0.1", "TMPDIR": str(tmp_dir),
                "ACTFLEX_LEASE_SECONDS": "4", "ACTFLEX_HEARTBEAT_SECONDS": "1",
                # Each server's 3D view on its own port, so parallel servers never share 8080.
                "ACTFLEX_VISER_PORT": str(viser_port), **env}
    log = open(base / "server.log", "wb")
    proc = subprocess.Popen([sys.executable, "-m", "app.cli", "serve"], cwd=ROOT, env=full_env,
                            stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"server exited: {(base / 'server.log').read_text()[-2000:]}")
        try:
            if httpx.get(f"{url}/api/health", timeout=1).status_code == 200:
                return Server(url, db_path, tmp_dir, proc)
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    proc.kill()
    raise RuntimeError("server did not start in 60 s")


@pytest.fixture(scope="module")
def server_factory(tmp_path_factory) -> Iterator[Callable[..., Server]]:
    """Start servers with custom settings; all are stopped at the end of the module."""
    servers: list[Server] = []

    def make(**env: str) -> Server:
        server = start_server(tmp_path_factory.mktemp("server"), **env)
        servers.append(server)
        return server

    yield make
    for server in servers:
        server.stop()


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """A SQLite store of its own for the module's in-process jobs (app.bench.inprocess.run_one),
    with its settings and the model registry: (db, settings, registry)."""
    from app.config import Settings
    from app.llm.registry import build_registry
    from app.store.db import open_database

    url = f"sqlite:///{tmp_path_factory.mktemp('jobs') / 'store.db'}"
    settings = Settings(database_url=url, workers=0, viser_port=0)
    db = open_database(url)
    yield db, settings, build_registry(settings)
    db.dispose()


@pytest.fixture(scope="session")
def sb_drawing() -> bytes:
    """The SB product's exploded-view drawing, as the API serves it."""
    from app.sim.cad import render_exploded
    from app.sim.products import SB

    return render_exploded(SB)


# ---- PostgreSQL: a throw-away cluster for the tests that run on both backends -------------

BACKENDS = ["sqlite", "postgresql"]


@pytest.fixture(scope="session")
def pg_cluster():
    """A PostgreSQL server of our own (initdb + pg_ctl in a temp dir, on 127.0.0.1 and a unix
    socket there), stopped at the end of the session. Skipped when PostgreSQL is not installed,
    unless ACTFLEX_REQUIRE_POSTGRES=1 (`make test`), which makes that a failure."""
    from app.bench.store import TempCluster, pg_bin

    if pg_bin("initdb") is None:
        if os.environ.get("ACTFLEX_REQUIRE_POSTGRES") == "1":
            pytest.fail("PostgreSQL's initdb is missing (make test installs postgresql)")
        pytest.skip("PostgreSQL is not installed")
    # Not under pytest's temp dir: that is private to root, and the server runs as postgres.
    cluster = TempCluster().init().start()
    yield cluster
    cluster.remove()


_pg_databases = iter(range(1, 1_000_000))


@pytest.fixture
def pg_url(pg_cluster) -> str:
    """The URL of a new, empty PostgreSQL database (one per test)."""
    return pg_cluster.create_database(f"t{next(_pg_databases)}")


@pytest.fixture
def store_url(request, tmp_path) -> str:
    """A new store's URL on the backend the test is parametrised with (`backend`), SQLite when
    it is not."""
    backend = getattr(request, "param", None) or "sqlite"
    if backend == "postgresql":
        return request.getfixturevalue("pg_url")
    return f"sqlite:///{tmp_path / 'store.db'}"


@pytest.fixture
def pg_db(pg_url):
    """An opened store on a new PostgreSQL database (migrated), disposed after the test."""
    from app.store.db import open_database

    database = open_database(pg_url)
    yield database
    database.dispose()
