"""The schema of the release before migrations (what `create_all` made), as revision one.

The tables are frozen here, not imported from `app.store.tables`, so later changes to the
models cannot change what this revision creates. Upgrading a database that the previous
release made (its tables are there, but no `alembic_version`) runs this revision too: it
creates only what is missing, and adds the columns an even older file lacks, so rows are kept.

Revision ID: 0001
Revises:
Create Date: 2026-12-18
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None

ID = sa.Integer()
# Defaults for NOT NULL columns an older file may lack (its rows get these values).
DEFAULTS = {"steps_planned": 0, "steps_done": 0, "attempts": 0, "cancel_requested": 0,
            "pause_requested": 0, "stop_requested": 0, "sim_time": 0.0, "superseded": 0,
            "ok": 0, "latency_ms": 0.0, "attempt": 1, "applied": 0, "jobs_done": 0,
            "status": "pending", "format": "markdown"}


def schema() -> sa.MetaData:
    """Every table as the first revision has it."""
    meta = sa.MetaData()
    sa.Table("apikey", meta,
             sa.Column("name", sa.String(), primary_key=True),
             sa.Column("role", sa.String(), nullable=False),
             sa.Column("key_hash", sa.String(), nullable=False, index=True, unique=True),
             sa.Column("prefix", sa.String(), nullable=False),
             sa.Column("created_at", sa.Float(), nullable=False),
             sa.Column("revoked_at", sa.Float()),
             )
    sa.Table("blob", meta,
             sa.Column("sha256", sa.String(), primary_key=True),
             sa.Column("media_type", sa.String(), nullable=False),
             sa.Column("size", sa.Integer(), nullable=False),
             sa.Column("data", sa.LargeBinary(), nullable=False),
             sa.Column("created_at", sa.Float(), nullable=False),
             )
    sa.Table("knowledgedoc", meta,
             sa.Column("id", ID, primary_key=True),
             sa.Column("title", sa.String(), nullable=False),
             sa.Column("tags", sa.JSON()),
             sa.Column("format", sa.String(), nullable=False),
             sa.Column("text", sa.String(), nullable=False),
             sa.Column("created_at", sa.Float(), nullable=False),
             )
    sa.Table("product", meta,
             sa.Column("name", sa.String(), primary_key=True),
             sa.Column("spec", sa.JSON(), nullable=False),
             sa.Column("created_at", sa.Float(), nullable=False),
             )
    sa.Table("workerbeat", meta,
             sa.Column("id", sa.String(), primary_key=True),
             sa.Column("host", sa.String(), nullable=False),
             sa.Column("pid", sa.Integer(), nullable=False),
             sa.Column("started_at", sa.Float(), nullable=False),
             sa.Column("beat_at", sa.Float(), nullable=False, index=True),
             sa.Column("job_id", sa.String()),
             sa.Column("jobs_done", sa.Integer(), nullable=False),
             )
    sa.Table("job", meta,
             sa.Column("id", sa.String(), primary_key=True),
             sa.Column("status", sa.String(), nullable=False, index=True),
             sa.Column("task", sa.String(), nullable=False),
             sa.Column("robot", sa.String(), nullable=False),
             sa.Column("scene", sa.String(), nullable=False),
             sa.Column("placement", sa.JSON()),
             sa.Column("scene_options", sa.JSON()),
             sa.Column("models", sa.JSON()),
             sa.Column("pipeline", sa.JSON()),
             sa.Column("cad_sha256", sa.String(), sa.ForeignKey("blob.sha256"), nullable=False),
             sa.Column("plan", sa.JSON()),
             sa.Column("result", sa.JSON()),
             sa.Column("reason", sa.String()),
             sa.Column("error", sa.String()),
             sa.Column("steps_planned", sa.Integer(), nullable=False),
             sa.Column("steps_done", sa.Integer(), nullable=False),
             sa.Column("created_at", sa.Float(), nullable=False),
             sa.Column("started_at", sa.Float()),
             sa.Column("finished_at", sa.Float()),
             sa.Column("updated_at", sa.Float(), nullable=False),
             sa.Column("lease_owner", sa.String()),
             sa.Column("lease_expires_at", sa.Float()),
             sa.Column("attempts", sa.Integer(), nullable=False),
             sa.Column("cancel_requested", sa.Boolean(), nullable=False),
             sa.Column("pause_requested", sa.Boolean(), nullable=False),
             sa.Column("stop_requested", sa.Boolean(), nullable=False),
             sa.Column("stop_requested_at", sa.Float()),
             sa.Column("cell_state", sa.JSON()),
             sa.Column("sim_time", sa.Float(), nullable=False),
             sa.Column("submitted_by", sa.String(), index=True),
             )
    sa.Table("knowledgechunk", meta,
             sa.Column("id", ID, primary_key=True),
             sa.Column("doc_id", sa.Integer(), sa.ForeignKey("knowledgedoc.id"), nullable=False,
                       index=True),
             sa.Column("seq", sa.Integer(), nullable=False),
             sa.Column("text", sa.String(), nullable=False),
             )
    sa.Table("event", meta,
             sa.Column("id", ID, primary_key=True),
             sa.Column("job_id", sa.String(), sa.ForeignKey("job.id"), nullable=False),
             sa.Column("seq", sa.Integer(), nullable=False),
             sa.Column("type", sa.String(), nullable=False),
             sa.Column("data", sa.JSON()),
             sa.Column("created_at", sa.Float(), nullable=False),
             sa.UniqueConstraint("job_id", "seq"),
             sa.Index("ix_event_job_seq", "job_id", "seq"),
             )
    sa.Table("humanprompt", meta,
             sa.Column("id", ID, primary_key=True),
             sa.Column("job_id", sa.String(), sa.ForeignKey("job.id"), nullable=False, index=True),
             sa.Column("step_index", sa.Integer(), nullable=False),
             sa.Column("kind", sa.String(), nullable=False),
             sa.Column("question", sa.String(), nullable=False),
             sa.Column("part", sa.JSON()),
             sa.Column("frame_sha256", sa.String()),
             sa.Column("choices", sa.JSON()),
             sa.Column("status", sa.String(), nullable=False),
             sa.Column("answer", sa.JSON()),
             sa.Column("applied", sa.Boolean(), nullable=False),
             sa.Column("created_at", sa.Float(), nullable=False),
             sa.Column("expires_at", sa.Float(), nullable=False),
             sa.Column("answered_at", sa.Float()),
             )
    sa.Table("modelcall", meta,
             sa.Column("id", ID, primary_key=True),
             sa.Column("job_id", sa.String(), sa.ForeignKey("job.id"), index=True),
             sa.Column("step_index", sa.Integer()),
             sa.Column("module", sa.String(), nullable=False),
             sa.Column("provider", sa.String(), nullable=False),
             sa.Column("model", sa.String(), nullable=False),
             sa.Column("template", sa.String(), nullable=False),
             sa.Column("template_version", sa.String(), nullable=False),
             sa.Column("prompt", sa.String(), nullable=False),
             sa.Column("image_hashes", sa.JSON()),
             sa.Column("options", sa.JSON()),
             sa.Column("raw_response", sa.String()),
             sa.Column("parsed", sa.JSON()),
             sa.Column("validation_errors", sa.JSON()),
             sa.Column("repairs", sa.JSON()),
             sa.Column("ok", sa.Boolean(), nullable=False),
             sa.Column("latency_ms", sa.Float(), nullable=False),
             sa.Column("tokens_in", sa.Integer()),
             sa.Column("tokens_out", sa.Integer()),
             sa.Column("attempt", sa.Integer(), nullable=False),
             sa.Column("claim", sa.Integer()),
             sa.Column("superseded", sa.Boolean(), nullable=False),
             sa.Column("created_at", sa.Float(), nullable=False),
             )
    sa.Table("sceneframe", meta,
             sa.Column("id", ID, primary_key=True),
             sa.Column("job_id", sa.String(), sa.ForeignKey("job.id"), nullable=False),
             sa.Column("step_index", sa.Integer()),
             sa.Column("seq", sa.Integer(), nullable=False),
             sa.Column("sim_time", sa.Float(), nullable=False),
             sa.Column("data", sa.JSON()),
             sa.UniqueConstraint("job_id", "seq"),
             sa.Index("ix_sceneframe_job_seq", "job_id", "seq"),
             )
    sa.Table("step", meta,
             sa.Column("id", ID, primary_key=True),
             sa.Column("job_id", sa.String(), sa.ForeignKey("job.id"), nullable=False, index=True),
             sa.Column("index", sa.Integer(), nullable=False),
             sa.Column("text", sa.String(), nullable=False),
             sa.Column("status", sa.String(), nullable=False),
             sa.Column("entity", sa.JSON()),
             sa.Column("keypoint", sa.JSON()),
             sa.Column("point_3d", sa.JSON()),
             sa.Column("action", sa.JSON()),
             sa.Column("outcome", sa.JSON()),
             sa.Column("verification", sa.JSON()),
             sa.Column("reason", sa.String()),
             sa.Column("error", sa.String()),
             sa.Column("frame_sha256", sa.String()),
             sa.Column("knowledge", sa.JSON()),
             sa.Column("started_at", sa.Float()),
             sa.Column("finished_at", sa.Float()),
             sa.UniqueConstraint("job_id", "index"),
             )
    return meta


def _add_missing_columns(conn: sa.Connection, meta: sa.MetaData) -> None:
    """Columns this revision has that an older SQLite file lacks, added in place (nullable,
    or with the default the model gives them)."""
    for table in meta.sorted_tables:
        existing = {c["name"] for c in sa.inspect(conn).get_columns(table.name)}
        for column in table.columns:
            if column.name in existing:
                continue
            kind = column.type.compile(conn.dialect)
            default = DEFAULTS.get(column.name) if not column.nullable else None
            clause = f" DEFAULT {default!r}" if default is not None else ""
            null = " NOT NULL" if default is not None else ""
            conn.exec_driver_sql(f'ALTER TABLE "{table.name}" ADD COLUMN "{column.name}" '
                                 f"{kind}{null}{clause}")


def upgrade() -> None:
    conn = op.get_bind()
    meta = schema()
    meta.create_all(conn, checkfirst=True)
    if conn.dialect.name == "sqlite":
        _add_missing_columns(conn, meta)
        # BM25 search over knowledge chunks; rowid is the chunk id.
        conn.exec_driver_sql("CREATE VIRTUAL TABLE IF NOT EXISTS chunk_fts USING fts5("
                             "text, title, tokenize='porter unicode61')")
    else:
        # Full-text search over the chunks themselves (see app/store/knowledge.py).
        conn.exec_driver_sql("CREATE INDEX IF NOT EXISTS ix_knowledgechunk_fts ON "
                             "knowledgechunk USING gin (to_tsvector('english', text))")


def downgrade() -> None:
    conn = op.get_bind()
    if conn.dialect.name == "sqlite":
        conn.exec_driver_sql("DROP TABLE IF EXISTS chunk_fts")
    schema().drop_all(conn, checkfirst=True)
