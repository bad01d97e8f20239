"""Opening the store: the entry point callers use (`connect`, `open_database`, `Database`).

The modules below it, from the bottom up, each importing only ones listed before it:

- `urls.py`: which backend a URL names, and the forms the drivers take (`libpq_dsn`).
- `notify.py`: what wakes event streams (LISTEN/NOTIFY on PostgreSQL, one poll on SQLite).
- `engines.py`: `Database`, its SQLite or PostgreSQL engines, and the store's clock.
- `retry.py`: running a store function again when the database was away or locked.
- `migrate.py`: the schema's Alembic revisions (`app/store/migrations/`).

This module wires them together: `connect` gives a `Database` whose event wake fits its
backend, and `open_database` also upgrades the database to the newest revision (under a
lock, so processes starting together do it once).
"""

from __future__ import annotations

from app.store.engines import OUTAGE_WAIT_S, Database, open_engines
from app.store.migrate import check_current, upgrade_database
from app.store.notify import EventWake, PollingWake, Wake
from app.store.retry import (
    DISK_FULL,
    LOCKED,
    make_restart_safe,
    sqlite_says,
    survive_restarts,
)
from app.store.urls import POSTGRESQL, SQLITE, backend_of, libpq_dsn, psycopg_url

__all__ = [
    "DISK_FULL",
    "LOCKED",
    "OUTAGE_WAIT_S",
    "POSTGRESQL",
    "SQLITE",
    "Database",
    "backend_of",
    "connect",
    "libpq_dsn",
    "make_restart_safe",
    "open_database",
    "psycopg_url",
    "sqlite_says",
    "survive_restarts",
]


def _wake_for(db: Database) -> Wake:
    """The LISTEN/NOTIFY listener on PostgreSQL, one shared poll on SQLite (not started)."""
    return EventWake(db.url) if db.is_postgres else PollingWake(db.reader)


def connect(url: str, busy_timeout_ms: int = 10_000) -> Database:
    """Engines for `url` without touching the schema (see `open_database`)."""
    db = open_engines(url, busy_timeout_ms)
    db.make_wake = _wake_for
    return db


def open_database(url: str, busy_timeout_ms: int = 10_000, upgrade: bool = True) -> Database:
    """Open the store at `url`, creating it or bringing its schema to the newest revision
    (`upgrade=False` only checks that it is there: a worker of an older release must not
    run on a newer schema it does not know)."""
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
