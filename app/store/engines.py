"""The store's engines: SQLite (embedded, the default) or PostgreSQL (shared by many hosts).

SQLite: two engines share one file in WAL mode. Writers take the write lock when their
transaction begins (BEGIN IMMEDIATE), so two processes never deadlock upgrading a read lock.
Readers use plain deferred transactions, which in WAL mode read a consistent snapshot without
waiting for writers.

PostgreSQL (`postgresql+psycopg://...`): one pooled engine at READ COMMITTED serves readers
and writers. Writers that change a job lock its row first (`SELECT ... FOR UPDATE`, see
`leases.lock_job`), claims skip rows another worker holds (`FOR UPDATE SKIP LOCKED`), and
every time a lease or heartbeat is compared with is the database's clock (`Database.now`), so
workers on hosts whose clocks disagree still agree on who holds a job.

This module knows neither the schema's migrations nor the event wake: `db.py` opens a store
with both wired in.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from sqlalchemy import Engine, event, text
from sqlmodel import Session, create_engine

from app.store import tables  # noqa: F401  (registers the tables on SQLModel.metadata)
from app.store.doorbell import folder_of
from app.store.urls import POSTGRESQL, SQLITE, backend_of, psycopg_url

if TYPE_CHECKING:  # the type only: notify imports nothing of the store but urls.py
    from app.store.notify import Wake

# How long a new connection waits for a PostgreSQL server that does not answer (restarting,
# failing over) before the error reaches the caller.
OUTAGE_WAIT_S = 30.0


def _sqlite_engine(url: str, busy_timeout_ms: int, begin: str) -> Engine:
    """An engine whose connections use WAL and whose transactions start with `begin`."""
    engine = create_engine(url, connect_args={"check_same_thread": False, "timeout": 30},
                           pool_size=10, max_overflow=20)

    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_conn, _record):  # type: ignore[no-untyped-def]
        dbapi_conn.isolation_level = None  # let us issue BEGIN ourselves
        cur = dbapi_conn.cursor()
        cur.execute("PRAGMA journal_mode=WAL")
        cur.execute(f"PRAGMA busy_timeout={int(busy_timeout_ms)}")
        cur.execute("PRAGMA synchronous=NORMAL")
        cur.execute("PRAGMA foreign_keys=ON")
        cur.close()

    @event.listens_for(engine, "begin")
    def _on_begin(conn):  # type: ignore[no-untyped-def]
        conn.exec_driver_sql(begin)

    return engine


def _postgres_engine(url: str, lock_timeout_ms: int) -> Engine:
    """A pooled READ COMMITTED engine. After a server restart the first statement on a
    pooled connection fails and the whole pool is discarded (SQLAlchemy's disconnect
    handling); the store function is run again (`survive_restarts`), and a new connection
    waits up to OUTAGE_WAIT_S for the server to come back. No ping before each checkout: it
    would double the round trips of the short transactions the heartbeats make."""
    engine = create_engine(psycopg_url(url), pool_size=10, max_overflow=20,
                           isolation_level="READ COMMITTED",
                           connect_args={"options": f"-c lock_timeout={int(lock_timeout_ms)}",
                                         "connect_timeout": 5})

    @event.listens_for(engine, "do_connect")
    def _wait_for_server(dialect, _record, cargs, cparams):  # type: ignore[no-untyped-def]
        import psycopg

        deadline = time.monotonic() + OUTAGE_WAIT_S
        while True:
            try:
                return dialect.connect(*cargs, **cparams)
            except psycopg.OperationalError:
                if time.monotonic() >= deadline:
                    raise
                time.sleep(0.5)

    return engine


@dataclass
class Database:
    """The store: a writer and a reader engine (the same one on PostgreSQL)."""

    url: str
    writer: Engine
    reader: Engine
    backend: str = SQLITE
    # Makes what wakes event-stream readers (`db.connect` sets it); `event_wake()` starts it.
    make_wake: Callable[[Database], Wake] | None = field(default=None, repr=False)
    _wake: Wake | None = field(default=None, repr=False)

    @property
    def is_postgres(self) -> bool:
        return self.backend == POSTGRESQL

    @property
    def doorbell(self) -> Path:
        """The folder of this machine's idle workers' doorbells (app/store/doorbell.py)."""
        return folder_of(self.url)

    @contextmanager
    def write(self) -> Iterator[Session]:
        """A session in a write transaction (BEGIN IMMEDIATE on SQLite), committed on
        success."""
        with Session(self.writer, expire_on_commit=False) as session:
            session.info["doorbell"] = self.doorbell  # rung when it queued a job (event_log)
            with session.begin():
                yield session

    @contextmanager
    def read(self) -> Iterator[Session]:
        """A read-only session on a consistent snapshot."""
        with Session(self.reader, expire_on_commit=False) as session:
            with session.begin():
                yield session

    def now(self, s: Session | None = None) -> float:
        """The store's clock in Unix seconds: the database server's on PostgreSQL (so every
        host compares leases and heartbeats against one clock), this machine's on SQLite
        (every process of a SQLite store shares one machine)."""
        if not self.is_postgres:
            return time.time()
        query = text("SELECT extract(epoch FROM clock_timestamp())")
        if s is not None:
            return float(s.execute(query).scalar_one())
        with self.reader.connect() as conn:
            return float(conn.execute(query).scalar_one())

    def event_wake(self) -> Wake:
        """What wakes this store's event streams (started on first use): the LISTEN/NOTIFY
        listener on PostgreSQL, one shared poll on SQLite."""
        if self._wake is None:
            if self.make_wake is None:
                raise RuntimeError("this store has no event wake: open it with "
                                   "app.store.db.connect or open_database")
            self._wake = self.make_wake(self)
            self._wake.start()
        return self._wake

    def dispose(self) -> None:
        """Close all pooled connections (before forking, and at shutdown)."""
        if self._wake is not None:
            self._wake.stop()
            self._wake = None
        self.writer.dispose()
        if self.reader is not self.writer:
            self.reader.dispose()


def open_engines(url: str, busy_timeout_ms: int = 10_000) -> Database:
    """Engines for `url`, without an event wake and without touching the schema (callers use
    `db.connect` or `db.open_database`)."""
    backend = backend_of(url)
    if backend == POSTGRESQL:
        engine = _postgres_engine(url, busy_timeout_ms)
        return Database(url=url, writer=engine, reader=engine, backend=POSTGRESQL)
    path = url.removeprefix("sqlite:///")
    if path and path != ":memory:":
        Path(path).parent.mkdir(parents=True, exist_ok=True)
    return Database(url=url, writer=_sqlite_engine(url, busy_timeout_ms, "BEGIN IMMEDIATE"),
                    reader=_sqlite_engine(url, busy_timeout_ms, "BEGIN"))
