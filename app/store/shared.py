"""What the store's query modules share: which backend a session is on, the store's clock
inside a transaction, and one row by primary key."""

from __future__ import annotations

import time
from typing import TypeVar

from sqlalchemy import func
from sqlalchemy import text as sql
from sqlmodel import Session

from app.errors import NotFound
from app.store.engines import Database
from app.store.retry import make_restart_safe

T = TypeVar("T")


def on_postgres(s: Session) -> bool:
    """Whether the session's engine is PostgreSQL's."""
    bind = s.get_bind()
    return bind.dialect.name == "postgresql"


def clock(s: Session) -> float:
    """The store's clock inside a transaction: the database server's on PostgreSQL (lease,
    heartbeat and prompt-expiry times all come from it, so hosts with skewed clocks agree)."""
    if not on_postgres(s):
        return time.time()
    return float(s.execute(sql("SELECT extract(epoch FROM clock_timestamp())")).scalar_one())


DB_EPOCH = func.extract("epoch", func.clock_timestamp())  # the server's clock, in SQL


def get_row(db: Database, table: type[T], key: object, what: str) -> T:
    """One row by primary key, or NotFound naming it."""
    with db.read() as s:
        row = s.get(table, key)
    if row is None:
        raise NotFound(f"no {what} {key}")
    return row


make_restart_safe(globals())  # a PostgreSQL restart costs a retry, not an error
