"""Schema migrations: a store the previous release made (create_all, no alembic_version) is
upgraded in place without losing a row, on SQLite; the revisions go up and down on both
backends; `actflex db upgrade` does it from the command line."""

from __future__ import annotations

import sqlite3

import pytest
from conftest import BACKENDS
from sqlalchemy import inspect, text

from app.cli import main
from app.store import keys, knowledge
from app.store import queries as q
from app.store.db import connect, open_database
from app.store.migrate import (
    current_revision,
    downgrade_database,
    head,
    made_before_migrations,
    upgrade_database,
)

# What the release before migrations created (SQLModel's create_all on its tables.py, as
# `sqlite3 actflex.db .schema` prints it), and the FTS5 table it added on open.
PREVIOUS_SCHEMA = """
CREATE TABLE apikey ( name VARCHAR NOT NULL, role VARCHAR NOT NULL, key_hash VARCHAR NOT NULL,
prefix VARCHAR NOT NULL, created_at FLOAT NOT NULL, revoked_at FLOAT, PRIMARY KEY (name) );
CREATE UNIQUE INDEX ix_apikey_key_hash ON apikey (key_hash);
CREATE TABLE blob ( sha256 VARCHAR NOT NULL, media_type VARCHAR NOT NULL, size INTEGER NOT
NULL, data BLOB NOT NULL, created_at FLOAT NOT NULL, PRIMARY KEY (sha256) );
CREATE TABLE knowledgedoc ( id INTEGER NOT NULL, title VARCHAR NOT NULL, tags JSON, format
VARCHAR NOT NULL, text VARCHAR NOT NULL, created_at FLOAT NOT NULL, PRIMARY KEY (id) );
CREATE TABLE product ( name VARCHAR NOT NULL, spec JSON NOT NULL, created_at FLOAT NOT NULL,
PRIMARY KEY (name) );
CREATE TABLE workerbeat ( id VARCHAR NOT NULL, host VARCHAR NOT NULL, pid INTEGER NOT NULL,
started_at FLOAT NOT NULL, beat_at FLOAT NOT NULL, job_id VARCHAR, jobs_done INTEGER NOT NULL,
PRIMARY KEY (id) );
CREATE INDEX ix_workerbeat_beat_at ON workerbeat (beat_at);
CREATE TABLE job ( id VARCHAR NOT NULL, status VARCHAR NOT NULL, task VARCHAR NOT NULL, robot
VARCHAR NOT NULL, scene VARCHAR NOT NULL, placement JSON, scene_options JSON, models JSON,
pipeline JSON, cad_sha256 VARCHAR NOT NULL, "plan" JSON, result JSON, reason VARCHAR, error
VARCHAR, steps_planned INTEGER NOT NULL, steps_done INTEGER NOT NULL, created_at FLOAT NOT
NULL, started_at FLOAT, finished_at FLOAT, updated_at FLOAT NOT NULL, lease_owner VARCHAR,
lease_expires_at FLOAT, attempts INTEGER NOT NULL, cancel_requested BOOLEAN NOT NULL,
pause_requested BOOLEAN NOT NULL, stop_requested BOOLEAN NOT NULL, stop_requested_at FLOAT,
cell_state JSON, sim_time FLOAT NOT NULL, submitted_by VARCHAR, PRIMARY KEY (id), FOREIGN
KEY(cad_sha256) REFERENCES blob (sha256) );
CREATE INDEX ix_job_status ON job (status);
CREATE INDEX ix_job_submitted_by ON job (submitted_by);
CREATE TABLE knowledgechunk ( id INTEGER NOT NULL, doc_id INTEGER NOT NULL, seq INTEGER NOT
NULL, text VARCHAR NOT NULL, PRIMARY KEY (id), FOREIGN KEY(doc_id) REFERENCES knowledgedoc
(id) );
CREATE INDEX ix_knowledgechunk_doc_id ON knowledgechunk (doc_id);
CREATE TABLE event ( id INTEGER NOT NULL, job_id VARCHAR NOT NULL, seq INTEGER NOT NULL, type
VARCHAR NOT NULL, data JSON, created_at FLOAT NOT NULL, PRIMARY KEY (id), UNIQUE (job_id,
seq), FOREIGN KEY(job_id) REFERENCES job (id) );
CREATE INDEX ix_event_job_seq ON event (job_id, seq);
CREATE TABLE humanprompt ( id INTEGER NOT NULL, job_id VARCHAR NOT NULL, step_index INTEGER
NOT NULL, kind VARCHAR NOT NULL, question VARCHAR NOT NULL, part JSON, frame_sha256 VARCHAR,
choices JSON, status VARCHAR NOT NULL, answer JSON, applied BOOLEAN NOT NULL, created_at FLOAT
NOT NULL, expires_at FLOAT NOT NULL, answered_at FLOAT, PRIMARY KEY (id), FOREIGN KEY(job_id)
REFERENCES job (id) );
CREATE INDEX ix_humanprompt_job_id ON humanprompt (job_id);
CREATE TABLE modelcall ( id INTEGER NOT NULL, job_id VARCHAR, step_index INTEGER, module
VARCHAR NOT NULL, provider VARCHAR NOT NULL, model VARCHAR NOT NULL, template VARCHAR NOT
NULL, template_version VARCHAR NOT NULL, prompt VARCHAR NOT NULL, image_hashes JSON, options
JSON, raw_response VARCHAR, parsed JSON, validation_errors JSON, repairs JSON, ok BOOLEAN NOT
NULL, latency_ms FLOAT NOT NULL, tokens_in INTEGER, tokens_out INTEGER, attempt INTEGER NOT
NULL, claim INTEGER, superseded BOOLEAN NOT NULL, created_at FLOAT NOT NULL, PRIMARY KEY (id),
FOREIGN KEY(job_id) REFERENCES job (id) );
CREATE INDEX ix_modelcall_job_id ON modelcall (job_id);
CREATE TABLE sceneframe ( id INTEGER NOT NULL, job_id VARCHAR NOT NULL, step_index INTEGER,
seq INTEGER NOT NULL, sim_time FLOAT NOT NULL, data JSON, PRIMARY KEY (id), UNIQUE (job_id,
seq), FOREIGN KEY(job_id) REFERENCES job (id) );
CREATE INDEX ix_sceneframe_job_seq ON sceneframe (job_id, seq);
CREATE TABLE step ( id INTEGER NOT NULL, job_id VARCHAR NOT NULL, "index" INTEGER NOT NULL,
text VARCHAR NOT NULL, status VARCHAR NOT NULL, entity JSON, keypoint JSON, point_3d JSON,
action JSON, outcome JSON, verification JSON, reason VARCHAR, error VARCHAR, frame_sha256
VARCHAR, knowledge JSON, started_at FLOAT, finished_at FLOAT, PRIMARY KEY (id), UNIQUE
(job_id, "index"), FOREIGN KEY(job_id) REFERENCES job (id) );
CREATE INDEX ix_step_job_id ON step (job_id);
CREATE VIRTUAL TABLE chunk_fts USING fts5(text, title, tokenize='porter unicode61');
"""

ROWS = """
INSERT INTO blob VALUES ('abc', 'image/png', 3, x'010203', 1.0);
INSERT INTO job (id, status, task, robot, scene, placement, cad_sha256, steps_planned,
  steps_done, created_at, updated_at, attempts, cancel_requested, pause_requested,
  stop_requested, sim_time, submitted_by, result)
  VALUES ('old-done', 'succeeded', 'Disassemble the battery pack', 'panda', 'SB',
  '{"x": 0.1}', 'abc', 2, 2, 10.0, 11.0, 1, 0, 0, 0, 4.5, 'alice', '{"metrics": {"all": 0.9}}');
INSERT INTO job (id, status, task, robot, scene, cad_sha256, steps_planned, steps_done,
  created_at, updated_at, attempts, cancel_requested, pause_requested, stop_requested, sim_time)
  VALUES ('old-queued', 'queued', 'Remove the lid', 'panda', 'SB', 'abc', 0, 0, 12.0, 12.0, 0,
  0, 0, 0, 0.0);
INSERT INTO step (job_id, "index", text, status, point_3d) VALUES ('old-done', 0,
  'Remove the lid', 'succeeded', '[0.1, 0.2, 0.3]');
INSERT INTO event (job_id, seq, type, data, created_at) VALUES ('old-done', 1, 'job.queued',
  '{}', 10.0), ('old-done', 2, 'job.succeeded', '{"status": "succeeded"}', 11.0);
INSERT INTO modelcall (job_id, step_index, module, provider, model, template,
  template_version, prompt, ok, latency_ms, attempt, superseded, created_at, claim)
  VALUES ('old-done', 0, 'perception', 'symbolic', 'symbolic', 'perception', '1', 'find it',
  1, 2.5, 1, 0, 10.5, 1);
INSERT INTO knowledgedoc (id, title, tags, format, text, created_at) VALUES (1, 'Screws',
  '[]', 'text', 'Loosen the torx screws before lifting the lid.', 5.0);
INSERT INTO knowledgechunk (id, doc_id, seq, text) VALUES (1, 1, 0,
  'Loosen the torx screws before lifting the lid.');
INSERT INTO chunk_fts (rowid, text, title) VALUES (1,
  'Loosen the torx screws before lifting the lid.', 'Screws');
"""


def _previous_release(path, schema: str = PREVIOUS_SCHEMA) -> str:
    conn = sqlite3.connect(path)
    conn.executescript(schema + ROWS)
    conn.commit()
    conn.close()
    return f"sqlite:///{path}"


def _assert_rows_kept(db) -> None:
    done, steps = q.job_with_steps(db, "old-done")
    assert (done.status, done.placement, done.submitted_by, done.sim_time) == (
        "succeeded", {"x": 0.1}, "alice", 4.5)
    assert done.result == {"metrics": {"all": 0.9}}
    assert [(s.index, s.status, s.point_3d) for s in steps] == [(0, "succeeded", [0.1, 0.2, 0.3])]
    assert [e.type for e in q.events_after(db, "old-done")] == ["job.queued", "job.succeeded"]
    assert [(c.module, c.claim, c.ok) for c in q.job_trace(db, "old-done")] == [
        ("perception", 1, True)]
    assert q.get_blob(db, "abc").data == b"\x01\x02\x03"
    hits = knowledge.search(db, "screw")  # stemmed: the old index still answers
    assert [h.chunk_id for h in hits] == [1]


def test_a_store_of_the_previous_release_is_upgraded_without_losing_rows(tmp_path):
    url = _previous_release(tmp_path / "old.db")
    old = connect(url)
    assert made_before_migrations(old) and current_revision(old) is None
    old.dispose()

    db = open_database(url)  # what the new release does on start
    try:
        assert current_revision(db) == head()
        assert not made_before_migrations(db)
        _assert_rows_kept(db)
        assert "robottemplate" in inspect(db.reader).get_table_names()
        # The old queue goes on: its queued job is claimed, a new job and key are stored.
        assert q.claim_job(db, "w", 30, 2).id == "old-queued"
        q.create_job(db, cad_bytes=b"\x89PNG new", media_type="image/png", task="t",
                     robot="panda", scene="SB", placement={}, models={})
        keys.create_key(db, "bob", "operator")
        assert q.count_rows(db)["job"] == 3
    finally:
        db.dispose()
    again = open_database(url)  # a second open finds nothing to do
    assert current_revision(again) == head()
    _assert_rows_kept(again)
    again.dispose()


def test_an_older_file_missing_columns_gets_them_with_defaults(tmp_path):
    # A file from before trace fencing and key accounting: no claim/superseded/submitted_by.
    schema = (PREVIOUS_SCHEMA.replace("claim INTEGER, superseded BOOLEAN NOT NULL, ", "")
              .replace("submitted_by VARCHAR, ", "")
              .replace("CREATE INDEX ix_job_submitted_by ON job (submitted_by);\n", ""))
    assert "superseded" not in schema
    rows = (ROWS.replace(", submitted_by, result)", ", result)").replace(", 'alice', ", ", ")
            .replace(", superseded, created_at, claim)", ", created_at)")
            .replace("1, 2.5, 1, 0, 10.5, 1);", "1, 2.5, 1, 10.5);"))
    path = tmp_path / "older.db"
    conn = sqlite3.connect(path)
    conn.executescript(schema + rows)
    conn.close()
    db = open_database(f"sqlite:///{path}")
    try:
        [call] = q.job_trace(db, "old-done")
        assert (call.claim, call.superseded) == (None, False)
        assert q.get_job(db, "old-done").submitted_by is None
        assert q.recorded_calls(db, "old-done")[0]["module"] == "perception"
    finally:
        db.dispose()


@pytest.mark.parametrize("store_url", BACKENDS, indirect=True)
def test_revisions_go_down_and_up_again(store_url):
    db = open_database(store_url)
    try:
        assert current_revision(db) == head()
        downgrade_database(db, "base")
        assert current_revision(db) is None
        assert "job" not in inspect(db.reader).get_table_names()
        assert upgrade_database(db) == head()
        job = q.create_job(db, cad_bytes=b"x", media_type="image/png", task="t",
                           robot="panda", scene="SB", placement={}, models={})
        assert q.claim_job(db, "w", 30, 2).id == job.id
    finally:
        db.dispose()


@pytest.mark.parametrize("store_url", BACKENDS, indirect=True)
def test_db_upgrade_on_the_command_line(store_url, monkeypatch, capsys):
    monkeypatch.setenv("ACTFLEX_DATABASE_URL", store_url)
    main(["db", "upgrade"])
    assert f"at revision {head()}" in capsys.readouterr().out
    main(["db", "current"])
    assert head() in capsys.readouterr().out


@pytest.mark.parametrize("store_url", BACKENDS, indirect=True)
def test_the_revisions_make_exactly_the_tables_the_models_describe(store_url):
    """Alembic's check compares the migrated database with app/store/tables.py: a model
    changed without a revision (or a revision that drifted from the models) fails here."""
    from alembic import command

    from app.store.migrate import _config

    db = open_database(store_url)
    try:
        with db.writer.connect() as conn:
            command.check(_config(conn))  # raises when an operation would be generated
    finally:
        db.dispose()


@pytest.mark.parametrize("store_url", BACKENDS, indirect=True)
def test_model_call_usage_columns_come_and_go_with_revision_0004(store_url):
    """0004 adds finish_reason, response_model, tokens_cached and cost to the trace rows: a
    row of before keeps everything it had and knows none of them; down again, they go."""
    usage = {"finish_reason", "response_model", "tokens_cached", "cost"}
    db = open_database(store_url)
    try:
        job = q.create_job(db, cad_bytes=b"x", media_type="image/png", task="t",
                           robot="panda", scene="SB", placement={}, models={})
        downgrade_database(db, "0003")
        columns = {c["name"] for c in inspect(db.reader).get_columns("modelcall")}
        assert not usage & columns and {"tokens_in", "latency_ms"} <= columns
        with db.writer.begin() as conn:
            conn.execute(text(
                "INSERT INTO modelcall (job_id, module, provider, model, template, "
                "template_version, prompt, ok, latency_ms, tokens_in, tokens_out, attempt, "
                "superseded, created_at) VALUES (:job, 'goal', 'openai', 'm', 'goal', '1', "
                "'p', true, 12.5, 40, 7, 1, false, 1.0)"), {"job": job.id})
        assert upgrade_database(db) == head()
        [row] = q.job_trace(db, job.id)
        assert (row.tokens_in, row.tokens_out, row.latency_ms) == (40, 7, 12.5)
        assert all(getattr(row, name) is None for name in usage)
        totals = q.call_totals(db, job.id)
        assert totals["calls"] == 1 and totals["tokens_in"] == 40 and totals["cost"] is None
    finally:
        db.dispose()
