"""A throw-away PostgreSQL cluster (`TempCluster`: initdb and pg_ctl in a temp dir, listening
on 127.0.0.1 and a unix socket there) for the test suite and the benchmarks alike."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from app.bench.serve import free_port

PG_BIN_DIRS = ("/usr/lib/postgresql/15/bin", "/usr/lib/postgresql/16/bin",
               "/usr/lib/postgresql/17/bin")


def pg_bin(name: str) -> str | None:
    """The path of a PostgreSQL server program (initdb, pg_ctl), or None."""
    for d in PG_BIN_DIRS:
        if (Path(d) / name).is_file():
            return str(Path(d) / name)
    return shutil.which(name)


class TempCluster:
    """A PostgreSQL cluster in a temporary directory, for tests and benchmarks.

    The server refuses to run as root, so as root its programs run as the `postgres` user
    (Debian's package makes it) through runuser."""

    def __init__(self, base: Path | None = None, port: int | None = None):
        self.base = Path(base or tempfile.mkdtemp(prefix="actflex-pg-"))
        self.data = self.base / "data"
        self.sock = self.base / "sock"
        self.log = self.base / "server.log"
        self.port = port or free_port()
        self.user = "actflex"

    def _run(self, *argv: str, check: bool = True) -> subprocess.CompletedProcess:
        prefix = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
        done = subprocess.run([*prefix, *argv], capture_output=True, text=True)
        if check and done.returncode:
            raise RuntimeError(f"{Path(argv[0]).name} failed: {done.stderr.strip()[-800:]}")
        return done

    def init(self) -> TempCluster:
        initdb = pg_bin("initdb")
        if initdb is None:
            raise RuntimeError("PostgreSQL's initdb is not installed (Debian: apt-get install "
                               "postgresql)")
        self.base.mkdir(parents=True, exist_ok=True)
        self.sock.mkdir(exist_ok=True)
        if os.geteuid() == 0:
            shutil.chown(self.base, "postgres")
            shutil.chown(self.sock, "postgres")
        self._run(initdb, "-D", str(self.data), "-U", self.user, "--auth=trust",
                  "--encoding=UTF8", "--no-sync")
        conf = self.data / "postgresql.conf"
        with conf.open("a") as f:
            f.write(f"\nlisten_addresses = '127.0.0.1'\nport = {self.port}\n"
                    f"unix_socket_directories = '{self.sock}'\nmax_connections = 300\n"
                    "shared_buffers = 64MB\n"
                    # Fast, and still durable across a crash of the server (an immediate stop):
                    # what it wrote is in the OS's cache. Commits stay synchronous: with
                    # synchronous_commit off a crash loses the last commits (measured: a
                    # finished job came back as running after a restart).
                    "fsync = off\nfull_page_writes = off\n")
        return self

    def start(self) -> TempCluster:
        self._run(pg_bin("pg_ctl") or "pg_ctl", "-D", str(self.data), "-l", str(self.log),
                  "-w", "-t", "60", "start")
        return self

    def stop(self, mode: str = "fast") -> None:
        self._run(pg_bin("pg_ctl") or "pg_ctl", "-D", str(self.data), "-m", mode, "-w",
                  "stop", check=False)

    def restart(self, mode: str = "immediate") -> float:
        """Stop the server (immediate: as a crash would) and start it again; seconds down."""
        start = time.monotonic()
        self.stop(mode)
        self.start()
        return time.monotonic() - start

    def create_database(self, name: str) -> str:
        """A new database; its SQLAlchemy URL."""
        psql = pg_bin("psql") or "psql"
        self._run(psql, "-h", str(self.sock), "-p", str(self.port), "-U", self.user,
                  "-d", "postgres", "-c", f'CREATE DATABASE "{name}"')
        return self.url(name)

    def url(self, name: str = "postgres") -> str:
        return f"postgresql+psycopg://{self.user}@127.0.0.1:{self.port}/{name}"

    def remove(self) -> None:
        self.stop("immediate")
        shutil.rmtree(self.base, ignore_errors=True)
