"""The store's tests (tests/store/test_store.py) again on PostgreSQL, and what only PostgreSQL has:
claims that skip locked rows, leases by the database's clock, LISTEN/NOTIFY."""

from __future__ import annotations

import pytest
from test_store import (  # noqa: F401  (collected again here, with this module's `db`)
    test_a_job_cancelled_while_asking_stays_cancelled_when_its_prompt_expires,
    test_a_job_is_claimed_once_and_oldest_first,
    test_a_lost_worker_leaves_fenced_rows_and_no_step_that_looks_alive,
    test_blobs_are_content_addressed,
    test_cancel_queued_running_and_finished,
    test_events_are_sequenced_per_job,
    test_expired_lease_is_reclaimed_then_failed_as_worker_lost,
)


@pytest.fixture
def db(pg_db):
    return pg_db


def test_contending_workers_claim_each_job_once(pg_url):
    from app.bench.store import bench_claims

    result = bench_claims(pg_url, workers=6, jobs=120)
    assert result["claimed"] == result["distinct"] == 120
    assert result["claimed_twice"] == result["lost"] == 0
    assert result["statuses"] == {"succeeded": 120} and result["attempts"] == [1]
    assert len(result["per_worker"]) == 6 and min(result["per_worker"]) > 0  # nobody starved


def test_leases_and_beats_use_the_database_clock(db, monkeypatch):
    from app.store import queries as q

    job = q.create_job(db, cad_bytes=b"x", media_type="image/png", task="t", robot="panda",
                       scene="SB", placement={}, models={})
    server_now = db.now()
    # This host's clock an hour fast: its lease still ends a lease after the server's now.
    real = __import__("time").time
    monkeypatch.setattr("app.store.queries.time.time", lambda: real() + 3600)
    claimed = q.claim_job(db, "skewed", lease_seconds=30, max_attempts=2)
    assert claimed.id == job.id
    assert server_now + 29 < claimed.lease_expires_at < server_now + 40
    q.worker_beat(db, "skewed", host="h", pid=1, job_id=job.id, jobs_done=0)
    beats, now = q.live_workers(db, within_s=5)
    assert [b.id for b in beats] == ["skewed"] and abs(now - server_now) < 10
    # Another host an hour slow does not see the lease as expired either.
    monkeypatch.setattr("app.store.queries.time.time", lambda: real() - 3600)
    assert q.claim_job(db, "other", lease_seconds=30, max_attempts=2) is None
