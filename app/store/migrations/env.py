"""Alembic's environment for the store: run by `app.store.migrate` (and so by `actflex db
upgrade`, `actflex serve` and `open_database`) on a connection it opened and locked, or by the
`alembic` command with `-x url=...` for a new revision (`alembic revision --autogenerate`)."""

from __future__ import annotations

from alembic import context
from sqlalchemy import create_engine
from sqlmodel import SQLModel

from app.store import tables  # noqa: F401  (the tables, for --autogenerate)

config = context.config
connection = config.attributes.get("connection")


def _ours(obj, name, type_, reflected, compare_to) -> bool:  # type: ignore[no-untyped-def]
    """What autogenerate compares: not the search index, which no model describes (SQLite's
    FTS5 tables, PostgreSQL's expression index; both made by revision 0001)."""
    return not (name or "").startswith(("chunk_fts", "ix_knowledgechunk_fts"))


def _run(conn) -> None:  # type: ignore[no-untyped-def]
    # SQLite cannot ALTER most things in place: batch mode copies the table instead.
    context.configure(connection=conn, target_metadata=SQLModel.metadata,
                      render_as_batch=conn.dialect.name == "sqlite",
                      transaction_per_migration=False, include_object=_ours)
    with context.begin_transaction():
        context.run_migrations()


if connection is not None:
    _run(connection)
else:  # the alembic command line: alembic -c app/store/migrations/alembic.ini -x url=...
    url = context.get_x_argument(as_dictionary=True).get("url", "sqlite:///./actflex.db")
    with create_engine(url).connect() as conn:
        _run(conn)
        conn.commit()
