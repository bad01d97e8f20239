"""Uploaded products: a scene's spec stored under its name."""

from __future__ import annotations

import time

from sqlmodel import select

from app.errors import Conflict
from app.store.engines import Database
from app.store.retry import make_restart_safe
from app.store.tables import Product


def save_product(db: Database, name: str, spec: dict) -> None:
    """Store an uploaded product spec; Conflict if the name is taken."""
    with db.write() as s:
        if s.get(Product, name) is not None:
            raise Conflict(f"a scene named {name!r} already exists")
        s.add(Product(name=name, spec=spec, created_at=time.time()))


def product_specs(db: Database) -> dict[str, dict]:
    """Every uploaded product spec by name, oldest first."""
    with db.read() as s:
        rows = s.exec(select(Product).order_by(Product.created_at))  # type: ignore[arg-type]
        return {r.name: r.spec for r in rows}


def product_spec(db: Database, name: str) -> dict | None:
    """One uploaded product spec, or None when no product of that name was uploaded."""
    with db.read() as s:
        row = s.get(Product, name)
    return row.spec if row else None


make_restart_safe(globals())  # a PostgreSQL restart costs a retry, not an error
