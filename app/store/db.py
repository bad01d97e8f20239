"""The store's engines: SQLite (embedded, the default) or PostgreSQL (shared by many hosts).

SQLite: two engines share one file in WAL mode. Writers take the write lock when their
transaction begins (BEGIN IMMEDIATE), so two processes never deadlock upgrading a read lock.
Readers use plain deferred transactions, which in WAL mode read a consistent snapshot without
waiting for writers.

PostgreSQL (`postgresql+psycopg://...`): one pooled engine at READ COMMITTED serves readers
and writers. Writers that change a job lock its row first (`SELECT ... FOR UPDATE`, see
`queries.lock_job`), claims skip rows another worker holds (`FOR UPDATE SKIP LOCKED`), and
every time a lease or heartbeat is compared with is the database's clock (`Database.now`), so
workers on hosts whose clocks disagree still agree on who holds a job.

The schema is Alembic's (`app/store/migrations/`): `open_database` upgrades the database to
the newest revision (under a lock, so processes starting together do it once).
"""

from __future__ import annotations

import functools
import inspect
import logging
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from sqlalchemy import Engine, event, text
from sqlmodel import Session, create_engine

from app.store import tables  # noqa: F401  (registers the tables on SQLModel.metadata)

if TYPE_CHECKING:
    from app.store.notify import Wake

T = TypeVar("T")
log = logging.getLogger(__name__)
SQLITE = "sqlite"
POSTGRESQL = "postgresql"


def backend_of(url: str) -> str:
    """`sqlite` or `postgresql`; ValueError names what is supported for anything else."""
    if url.startswith("sqlite:///"):
        return SQLITE
    if url.startswith(("postgresql+psycopg://", "postgresql://")):
        return POSTGRESQL
    raise ValueError("the database URL must be sqlite:///PATH or postgresql+psycopg://..., "
                     f"got {url.split('://')[0]!r}")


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


def psycopg_url(url: str) -> str:
    """The SQLAlchemy URL with the psycopg (3) driver named."""
    return url.replace("postgresql://", "postgresql+psycopg://", 1) \
        if url.startswith("postgresql://") else url


def libpq_dsn(url: str) -> str:
    """The store's URL as psycopg.connect takes it (for listeners on connections of their own)."""
    from sqlalchemy.engine import make_url

    return make_url(psycopg_url(url)).set(drivername="postgresql") \
        .render_as_string(hide_password=False)


# How long a new connection waits for a PostgreSQL server that does not answer (restarting,
# failing over) before the error reaches the caller.
OUTAGE_WAIT_S = 30.0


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
    # Wakes event-stream readers when a job's events change. Started by `event_wake()`.
    _wake: Wake | None = field(default=None, repr=False)

    @property
    def is_postgres(self) -> bool:
        return self.backend == POSTGRESQL

    @contextmanager
    def write(self) -> Iterator[Session]:
        """A session in a write transaction (BEGIN IMMEDIATE on SQLite), committed on
        success."""
        with Session(self.writer, expire_on_commit=False) as session:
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
            from app.store.notify import EventWake, PollingWake

            self._wake = EventWake(self.url) if self.is_postgres else PollingWake(self.reader)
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


def _server_gone(exc: BaseException) -> bool:
    """Whether `exc` says the PostgreSQL server went away (a restart, a failover), not that
    the statement was wrong."""
    from sqlalchemy.exc import DBAPIError

    if not isinstance(exc, DBAPIError):
        return False
    if exc.connection_invalidated:
        return True
    try:
        import psycopg
    except ImportError:
        return False
    orig = exc.orig
    return isinstance(orig, psycopg.OperationalError) and not isinstance(
        orig, psycopg.errors.LockNotAvailable | psycopg.errors.QueryCanceled)


def sqlite_says(exc: BaseException, *phrases: str) -> bool:
    """Whether `exc` is SQLite's OperationalError with one of `phrases` in its message."""
    import sqlite3

    from sqlalchemy.exc import OperationalError

    orig = exc.orig if isinstance(exc, OperationalError) else exc
    return isinstance(orig, sqlite3.OperationalError) and any(p in str(orig) for p in phrases)


LOCKED = ("database is locked",)  # another process held SQLite's write lock past busy_timeout
DISK_FULL = ("database or disk is full", "disk I/O error")


def _transient(db: Database, exc: BaseException) -> bool:
    """Whether trying the transaction again may succeed: the PostgreSQL server came back,
    another process let go of SQLite's write lock, or someone freed space on a full disk."""
    return _server_gone(exc) if db.is_postgres else sqlite_says(exc, *LOCKED, DISK_FULL[0])


def survive_restarts(fn: Callable[..., T]) -> Callable[..., T]:
    """Run a store function (first argument a `Database`, one transaction per call) again
    when a PostgreSQL server restart broke its transaction, or SQLite's write lock stayed
    taken past the busy timeout, or its disk was full: the transaction was rolled back, so
    trying again is safe;
    for up to OUTAGE_WAIT_S (a job must not fail for good on a lock held 14 s)."""

    @functools.wraps(fn)
    def call(db: Database, *args: Any, **kwargs: Any) -> T:
        deadline = time.monotonic() + OUTAGE_WAIT_S
        while True:
            try:
                return fn(db, *args, **kwargs)
            except Exception as exc:
                if not _transient(db, exc) or time.monotonic() > deadline:
                    raise
                log.warning("%s: the database is away or locked (%s); trying again", fn.__name__,
                            str(exc).splitlines()[0][:120])
                time.sleep(0.5)

    return call


def make_restart_safe(namespace: dict[str, Any]) -> None:
    """Wrap every public function of a store module whose first parameter is `db`."""
    for name, value in list(namespace.items()):
        if name.startswith("_") or not inspect.isfunction(value):
            continue
        if value.__module__ != namespace["__name__"]:
            continue
        params = list(inspect.signature(value).parameters)
        if params and params[0] == "db":
            namespace[name] = survive_restarts(value)


def connect(url: str, busy_timeout_ms: int = 10_000) -> Database:
    """Engines for `url` without touching the schema (see `open_database`)."""
    backend = backend_of(url)
    if backend == POSTGRESQL:
        engine = _postgres_engine(url, busy_timeout_ms)
        return Database(url=url, writer=engine, reader=engine, backend=POSTGRESQL)
    path = url.removeprefix("sqlite:///")
    if path and path != ":memory:":
        Path(path).parent.mkdir(parents=True, exist_ok=True)
    return Database(url=url, writer=_sqlite_engine(url, busy_timeout_ms, "BEGIN IMMEDIATE"),
                    reader=_sqlite_engine(url, busy_timeout_ms, "BEGIN"))


def open_database(url: str, busy_timeout_ms: int = 10_000, upgrade: bool = True) -> Database:
    """Open the store at `url`, creating it or bringing its schema to the newest revision
    (`upgrade=False` only checks that it is there: a worker of an older release must not
    run on a newer schema it does not know)."""
    from app.store.migrate import check_current, upgrade_database

    db = connect(url, busy_timeout_ms)
    try:
        if upgrade:
            upgrade_database(db)
        else:
            check_current(db)
    except Exception:
        db.dispose()
        raise
    return db
