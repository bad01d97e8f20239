"""Blobs: drawings, camera frames and robot packages, stored once under their SHA-256."""

from __future__ import annotations

import hashlib
import time

from sqlalchemy.dialects.postgresql import insert as pg_insert
from sqlmodel import Session

from app.store.engines import Database
from app.store.retry import make_restart_safe
from app.store.shared import get_row, on_postgres
from app.store.tables import Blob


def put_blob(s: Session, data: bytes, media_type: str) -> str:
    """Store `data` under its SHA-256 (once) inside the caller's transaction; return the hash."""
    sha = hashlib.sha256(data).hexdigest()
    if s.get(Blob, sha) is not None:
        return sha
    if on_postgres(s):  # two workers storing the same camera frame at once: one row wins
        s.execute(pg_insert(Blob).values(sha256=sha, media_type=media_type, size=len(data),
                                         data=data, created_at=time.time())
                  .on_conflict_do_nothing(index_elements=["sha256"]))
    else:
        s.add(Blob(sha256=sha, media_type=media_type, size=len(data), data=data,
                   created_at=time.time()))
    return sha


def save_blob(db: Database, data: bytes, media_type: str) -> str:
    """Store one blob in its own transaction."""
    with db.write() as s:
        return put_blob(s, data, media_type)


def get_blob(db: Database, sha: str) -> Blob:
    """The blob with this hash, or NotFound."""
    return get_row(db, Blob, sha, "blob")


make_restart_safe(globals())  # a PostgreSQL restart costs a retry, not an error
