"""Intake's tests (tests/api/test_api_input.py) again with the server on PostgreSQL: every bad
upload gets its status and leaves no job, blob or file behind."""

from __future__ import annotations

import pytest
import test_api_input
from sqlalchemy import create_engine, text
from test_api_input import (  # noqa: F401  (collected again here, with this module's `server`)
    test_bad_input_is_refused_and_leaves_nothing,
    test_chunked_oversized_body_is_cut_off,
    test_unknown_ids_are_404,
    test_valid_jpeg_is_accepted_and_queued,
)

from app.store.db import open_database


@pytest.fixture(scope="module")
def pg_intake_url(pg_cluster) -> str:
    url = pg_cluster.create_database("intake")
    open_database(url).dispose()
    return url


@pytest.fixture(scope="module")
def server(server_factory, pg_intake_url):
    return server_factory(ACTFLEX_WORKERS="0", ACTFLEX_VISER_PORT="0",
                          ACTFLEX_MAX_UPLOAD_BYTES=str(1024 * 1024),
                          ACTFLEX_MAX_IMAGE_PIXELS="4000000", ACTFLEX_DATABASE_URL=pg_intake_url)


@pytest.fixture(autouse=True)
def _count_in_postgres(monkeypatch, pg_intake_url):
    """The row counts the intake tests compare, read from PostgreSQL instead of the file."""
    engine = create_engine(pg_intake_url)

    def counts(_server) -> dict[str, int]:
        with engine.connect() as conn:
            return {t: conn.execute(text(f"SELECT count(*) FROM {t}")).scalar_one()
                    for t in ("job", "blob", "step", "event", "modelcall")}

    monkeypatch.setattr(test_api_input, "counts", counts)
    yield
    engine.dispose()
