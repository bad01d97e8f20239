"""Trying a store function's transaction again when the database was away or locked (a
PostgreSQL restart, SQLite's write lock held past the busy timeout, a full disk)."""

from __future__ import annotations

import functools
import inspect
import logging
import time
from collections.abc import Callable
from typing import Any, TypeVar

from app.store.engines import OUTAGE_WAIT_S, Database

T = TypeVar("T")
log = logging.getLogger("app.store.db")  # the logger these warnings always went to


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
