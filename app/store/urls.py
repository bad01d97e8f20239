"""The store's URLs: which backend one names, and the forms the drivers take."""

from __future__ import annotations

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


def psycopg_url(url: str) -> str:
    """The SQLAlchemy URL with the psycopg (3) driver named."""
    return url.replace("postgresql://", "postgresql+psycopg://", 1) \
        if url.startswith("postgresql://") else url


def libpq_dsn(url: str) -> str:
    """The store's URL as psycopg.connect takes it (for listeners on connections of their own)."""
    from sqlalchemy.engine import make_url

    return make_url(psycopg_url(url)).set(drivername="postgresql") \
        .render_as_string(hide_password=False)
