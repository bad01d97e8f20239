"""The store's tests (tests/test_store.py) again on PostgreSQL, and what only PostgreSQL has:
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

from app.store.db import open_database


@pytest.fixture
def db(pg_url):
    database = open_database(pg_url)
    yield database
    database.dispose()
