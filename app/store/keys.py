"""API keys: create (shown once), look up by hash, list and revoke.

A key is 32 random bytes, so a plain SHA-256 of it is as good as a slow password hash: nobody
can guess a preimage, and a lookup by hash costs one indexed read per request.
"""

from __future__ import annotations

import hashlib
import re
import secrets
import time

from sqlmodel import select

from app.errors import BadInput, Conflict, NotFound
from app.store.engines import Database
from app.store.retry import make_restart_safe
from app.store.tables import ApiKey

ROLES = ("operator", "admin")
KEY_PREFIX = "afx_"


def _hash(key: str) -> str:
    return hashlib.sha256(key.encode()).hexdigest()


def create_key(db: Database, name: str, role: str) -> str:
    """Store a new key under `name` and return it; the plain key is never stored."""
    if role not in ROLES:
        raise BadInput(f"role must be one of {', '.join(ROLES)}, not {role!r}")
    if not re.fullmatch(r"[A-Za-z0-9_.@-]{1,64}", name):
        raise BadInput("a key name is 1-64 letters, digits, '_', '.', '@' or '-'")
    key = KEY_PREFIX + secrets.token_urlsafe(32)
    with db.write() as s:
        old = s.get(ApiKey, name)
        if old is not None and old.revoked_at is None:
            raise Conflict(f"a key named {name!r} exists; revoke it first")
        if old is not None:  # a revoked name may be given to a new key
            s.delete(old)
            s.flush()
        s.add(ApiKey(name=name, role=role, key_hash=_hash(key), prefix=key[:8],
                     created_at=time.time()))
    return key


def find_key(db: Database, key: str) -> ApiKey | None:
    """The live key with this value, or None (unknown or revoked)."""
    with db.read() as s:
        row = s.exec(select(ApiKey).where(ApiKey.key_hash == _hash(key))).first()
    return row if row is not None and row.revoked_at is None else None


def closed(db: Database) -> bool:
    """Whether every request needs a key: once any key was made, until `reopen`. Revoking
    the last key leaves the service closed (fail closed), not open to anyone."""
    with db.read() as s:
        return s.exec(select(ApiKey.name).limit(1)).first() is not None


def reopen(db: Database) -> int:
    """Open the service again (no key needed) by forgetting the revoked keys; Conflict while
    a live key exists. Returns how many revoked keys were forgotten."""
    with db.write() as s:
        rows = list(s.exec(select(ApiKey)))
        live = [r.name for r in rows if r.revoked_at is None]
        if live:
            raise Conflict(f"live keys remain ({', '.join(live)}): revoke them first")
        for row in rows:
            s.delete(row)
    return len(rows)


def list_keys(db: Database) -> list[ApiKey]:
    """Every key, live and revoked, oldest first."""
    with db.read() as s:
        return list(s.exec(select(ApiKey).order_by(ApiKey.created_at)))


def revoke_key(db: Database, name: str) -> ApiKey:
    """Revoke a key at once; its next request gets a 401 (and the service stays closed)."""
    with db.write() as s:
        row = s.get(ApiKey, name)
        if row is None:
            raise NotFound(f"no key named {name!r}")
        if row.revoked_at is None:
            row.revoked_at = time.time()
            s.add(row)
        return row


make_restart_safe(globals())  # a PostgreSQL restart costs a retry, not an error
