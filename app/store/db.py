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


def _add_missing_columns(engine: Engine) -> None:
    """Add columns that newer versions of the tables have to an older database file.

    create_all makes missing tables but never alters existing ones; new columns are always
    nullable or defaulted, so adding them in place keeps old jobs readable.
    """
    with engine.begin() as conn:
        for table in SQLModel.metadata.sorted_tables:
            info = conn.exec_driver_sql(f'PRAGMA table_info("{table.name}")')
            existing = {row[1] for row in info}
            for column in table.columns:
                if column.name in existing:
                    continue
                kind = column.type.compile(engine.dialect)
                default = column.default.arg if column.default is not None and \
                    column.default.is_scalar else None
                clause = f" DEFAULT {default!r}" if isinstance(default, int | float | str) else ""
                conn.exec_driver_sql(f'ALTER TABLE "{table.name}" ADD COLUMN "{column.name}" '
                                     f"{kind}{clause}")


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
    _add_missing_columns(db.writer)
    with db.writer.begin() as conn:
        # BM25 search over knowledge chunks; rowid is the chunk id.
        conn.exec_driver_sql("CREATE VIRTUAL TABLE IF NOT EXISTS chunk_fts USING fts5("
                             "text, title, tokenize='porter unicode61')")
    return db
