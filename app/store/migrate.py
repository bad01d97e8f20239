"""Schema migrations (Alembic, `app/store/migrations/`): upgrade a store to the newest
revision, or check that it is there.

Every process that opens a store may call `upgrade_database` at once (an API and its workers
starting together): the upgrade runs in one write transaction that holds the store's lock
(SQLite's BEGIN IMMEDIATE, a PostgreSQL advisory lock), and whoever gets it second finds the
work done. A database made by the release before migrations has the tables but no
`alembic_version`: revision 0001 then creates only what is missing, so its rows are kept.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import Connection, inspect, text

from app.errors import SchemaMismatch
from app.store.engines import Database

MIGRATIONS = Path(__file__).resolve().parent / "migrations"
# Any constant: the key of the advisory lock PostgreSQL upgraders take.
ADVISORY_KEY = 7_140_718


def _config(conn: Connection | None = None) -> Config:
    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    cfg.attributes["connection"] = conn
    return cfg


@lru_cache
def head() -> str:
    """The newest revision this code knows."""
    rev = ScriptDirectory.from_config(_config()).get_current_head()
    assert rev is not None
    return rev


@lru_cache
def known_revisions() -> frozenset[str]:
    return frozenset(s.revision for s in ScriptDirectory.from_config(_config()).walk_revisions())


def current_revision(db: Database) -> str | None:
    """The database's revision; None for an empty database or one made before migrations."""
    with db.reader.connect() as conn:
        return MigrationContext.configure(conn).get_current_revision()


def upgrade_database(db: Database, target: str = "head") -> str:
    """Bring the schema to `target` (the newest revision by default); returns the revision."""
    if target == "head" and current_revision(db) == head():
        return head()  # the common case, without a lock
    with db.writer.connect() as conn:
        with conn.begin():  # BEGIN IMMEDIATE on SQLite: one upgrader at a time
            if db.is_postgres:
                conn.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": ADVISORY_KEY})
            _refuse_unknown(MigrationContext.configure(conn).get_current_revision())
            command.upgrade(_config(conn), target)
    return current_revision(db) or ""


def downgrade_database(db: Database, target: str) -> None:
    """Take the schema back to `target` ("base": nothing; a revision drops what came after).
    Rows in dropped tables are gone."""
    with db.writer.connect() as conn:
        with conn.begin():
            if db.is_postgres:
                conn.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": ADVISORY_KEY})
            command.downgrade(_config(conn), target)


def check_current(db: Database) -> None:
    """SchemaMismatch unless the database is at this code's newest revision."""
    rev = current_revision(db)
    if rev != head():
        raise SchemaMismatch(f"the store is at revision {rev or 'none'}, this release needs "
                             f"{head()}: run `actflex db upgrade`")


def _refuse_unknown(rev: str | None) -> None:
    if rev is not None and rev not in known_revisions():
        raise SchemaMismatch(f"the store is at revision {rev}, which this release does not "
                             "know (a newer release migrated it); upgrade this host's actflex")


def made_before_migrations(db: Database) -> bool:
    """Whether the database has the tables but no revision (the previous release made it)."""
    with db.reader.connect() as conn:
        names = set(inspect(conn).get_table_names())
    return "job" in names and "alembic_version" not in names
