"""SQLite engines: WAL mode, a busy timeout, and write transactions that start with BEGIN IMMEDIATE.

Two engines share one file. Writers take the write lock when their transaction begins (BEGIN
IMMEDIATE), so two processes never deadlock upgrading a read lock. Readers use plain deferred
transactions, which in WAL mode read a consistent snapshot without waiting for writers.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy import Engine, event
from sqlmodel import Session, SQLModel, create_engine

from app.store import tables  # noqa: F401  (registers the tables on SQLModel.metadata)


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


@dataclass
class Database:
    """The store's two engines over one SQLite file."""

    url: str
    writer: Engine
    reader: Engine

    @contextmanager
    def write(self) -> Iterator[Session]:
        """A session in a BEGIN IMMEDIATE transaction, committed on success."""
        with Session(self.writer, expire_on_commit=False) as session:
            with session.begin():
                yield session

    @contextmanager
    def read(self) -> Iterator[Session]:
        """A read-only session on a consistent snapshot."""
        with Session(self.reader, expire_on_commit=False) as session:
            with session.begin():
                yield session

    def dispose(self) -> None:
        """Close all pooled connections (before forking, and at shutdown)."""
        self.writer.dispose()
        self.reader.dispose()


def open_database(url: str, busy_timeout_ms: int = 10_000) -> Database:
    """Open (and create if needed) the database at `url`; only sqlite URLs are supported today."""
    if not url.startswith("sqlite:///"):
        raise ValueError(f"only sqlite:/// database URLs are supported, got {url!r}")
    path = url.removeprefix("sqlite:///")
    if path and path != ":memory:":
        Path(path).parent.mkdir(parents=True, exist_ok=True)
    db = Database(url=url,
                  writer=_sqlite_engine(url, busy_timeout_ms, "BEGIN IMMEDIATE"),
                  reader=_sqlite_engine(url, busy_timeout_ms, "BEGIN"))
    SQLModel.metadata.create_all(db.writer)
    return db
