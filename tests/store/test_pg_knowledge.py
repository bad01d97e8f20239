"""The knowledge library's server tests (tests/api/test_knowledge.py) again on PostgreSQL, whose
full-text search stands in for FTS5; and event streams woken by LISTEN/NOTIFY."""

from __future__ import annotations

import asyncio
import time

import pytest
from test_knowledge import (  # noqa: F401  (collected again here, with this module's `server`)
    test_a_rule_in_the_library_skips_its_step_and_is_cited,
    test_documents_can_be_added_searched_and_deleted,
    test_the_device_keeps_its_circuit_board_when_a_rule_says_so,
)

from app.store import knowledge
from app.store import queries as q


@pytest.fixture(scope="module")
def server(server_factory, pg_cluster):
    return server_factory(ACTFLEX_WORKERS="1", ACTFLEX_VISER_PORT="0",
                          ACTFLEX_DATABASE_URL=pg_cluster.create_database("knowledge"))


def test_search_stems_ranks_and_ignores_query_syntax(pg_db):
    knowledge.add_document(pg_db, title="Shop notes", tags=[], text="Loosen the torx screws."
                           "\n\n# Cells\nThe green cells are lifted last.")
    knowledge.add_document(pg_db, title="Lids", tags=[], text="Lift the lid with the cup.")
    assert [h.text for h in knowledge.search(pg_db, "screw")] == ["Loosen the torx screws."]
    hits = knowledge.search(pg_db, "lifting the green cell")
    assert [h.title for h in hits] == ["Shop notes", "Lids"]  # three words beat one
    assert hits[0].score > hits[1].score > 0
    assert knowledge.search(pg_db, "lid & | ! ( ) :* ' OR NEAR(") != []  # words, not syntax
    assert knowledge.search(pg_db, "the and of") == []  # stop words only: nothing matches
    assert [h.title for h in knowledge.search(pg_db, "notes")] == ["Shop notes"] * 2  # title


def test_a_notify_wakes_the_event_stream(pg_db):
    job = q.create_job(pg_db, cad_bytes=b"x", media_type="image/png", task="t", robot="panda",
                       scene="SB", placement={}, models={})
    wake = pg_db.event_wake()
    assert wake is not None and wake.connected.wait(10)

    async def wait_for_one() -> tuple[bool, float, bool]:
        sub = wake.subscribe(job.id)
        idle = await sub.wait(0.3)  # nothing happens: the timeout passes
        sub.clear()
        start = time.monotonic()
        loop = asyncio.get_running_loop()
        loop.run_in_executor(None, q.add_job_event, pg_db, job.id, "plan.warning")
        woken = await sub.wait(5.0)
        sub.close()
        return idle, time.monotonic() - start, woken

    idle, latency, woken = asyncio.run(wait_for_one())
    assert not idle and woken
    assert latency < 0.25  # faster than the polling it replaces
