"""Schemathesis over the whole OpenAPI schema, against the real app served by uvicorn: no
request gets a 5xx, and every answer is what the schema says (status documented, content type,
body schema, headers), with no server path in it.

Reproducible: generation is derandomized (Hypothesis derives every example from the test, not
from a clock), so CI sends the same requests every run. The number of examples per operation
bounds the run (about a minute on the 2-core machine, two while other work loads it);
tests/artifacts/schemathesis.json records the operations, cases and statuses of the last run.
`actflex bench fuzz` runs this module with a fresh seed and more examples (ACTFLEX_FUZZ_SEED,
ACTFLEX_FUZZ_EXAMPLES, ACTFLEX_FUZZ_OUT), so each run tries requests no earlier run sent.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import (
    content_type_conformance,
    not_a_server_error,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)

ROOT = Path(__file__).resolve().parents[2]
SEED = os.environ.get("ACTFLEX_FUZZ_SEED")  # the bench's fresh seed; unset: derandomized
ARTIFACT = Path(os.environ.get("ACTFLEX_FUZZ_OUT") or
                ROOT / "tests" / "artifacts" / "schemathesis.json")
# per operation and generation mode (positive, negative) in the fuzzing phase
EXAMPLES = int(os.environ.get("ACTFLEX_FUZZ_EXAMPLES", "25"))
CONFIG = {
    "seed": int(SEED) if SEED else 15,
    "generation": {"deterministic": SEED is None, "max-examples": EXAMPLES},
    # Stateful runs follow OpenAPI links, which this schema does not declare.
    "phases": {"stateful": {"enabled": False}},
    "request-timeout": 30,
}
CHECKS = [not_a_server_error, status_code_conformance, content_type_conformance,
          response_schema_conformance, response_headers_conformance]
RUN = {"cases": Counter(), "statuses": Counter(), "by_operation": Counter(),
       "seconds": Counter(), "started": 0.0}


@pytest.fixture(scope="module")
def service(server_factory, tmp_path_factory, sb_drawing):
    # Uploaded robots go to a scratch directory, not robot_templates/; no workers, no 3D view.
    robots = tmp_path_factory.mktemp("robots")
    server = server_factory(ACTFLEX_WORKERS="0", ACTFLEX_VISER_PORT="0",
                            ACTFLEX_ROBOT_DIR=str(robots))
    with server.client() as c:  # one queued job, so job lists are checked with a real row
        queued = c.post("/api/jobs", data={"task": "Disassemble the battery pack"},
                        files={"cad_image": ("sb.png", sb_drawing, "image/png")})
        assert queued.status_code == 202, queued.text
    return server


def app_schema() -> dict:
    """The app's OpenAPI schema, built in this process for an open store like the server's
    (the server's is checked to match)."""
    from app.config import Settings
    from app.main import create_app
    from app.store.db import open_database

    with tempfile.TemporaryDirectory() as scratch:
        url = f"sqlite:///{Path(scratch) / 'schema.db'}"
        app = create_app(Settings(workers=0, viser_port=0, database_url=url))
        app.state.db = open_database(url)  # what the lifespan opens: no keys, an open service
        try:
            return app.openapi()
        finally:
            app.state.db.dispose()


@pytest.fixture(scope="module", autouse=True)
def record_run():
    """Write what the run covered to tests/artifacts/schemathesis.json."""
    RUN["started"] = time.monotonic()
    yield
    ARTIFACT.parent.mkdir(parents=True, exist_ok=True)
    ARTIFACT.write_text(json.dumps({
        "seed": int(SEED) if SEED else None, "examples": EXAMPLES,
        "operations": len(RUN["cases"]), "cases": sum(RUN["cases"].values()),
        "seconds": round(time.monotonic() - RUN["started"], 1),
        "statuses": dict(sorted(RUN["statuses"].items())),
        "cases_per_operation": dict(sorted(RUN["cases"].items())),
        "statuses_per_operation": dict(sorted(RUN["by_operation"].items())),
        "server_seconds_per_operation": {k: round(v, 2) for k, v in sorted(
            RUN["seconds"].items(), key=lambda kv: -kv[1])},
    }, indent=1))


def server_paths(service) -> list[str]:
    """Directories of this machine that no answer may show."""
    return sorted({str(ROOT), str(service.tmp_dir), str(service.db_path.parent), sys.prefix,
                   tempfile.gettempdir() + "/"}, key=len, reverse=True)


SCHEMA = app_schema()
schema = schemathesis.openapi.from_dict(SCHEMA, config=schemathesis.Config.from_dict(CONFIG))


def test_the_server_serves_this_schema(service):
    with service.client() as c:
        assert c.get("/openapi.json").json() == json.loads(json.dumps(SCHEMA))


@schema.parametrize()
@settings(deadline=None, suppress_health_check=list(HealthCheck))
def test_every_answer_matches_the_schema(case, service):
    start = time.monotonic()
    response = case.call(base_url=service.url)
    RUN["seconds"][case.operation.label] += time.monotonic() - start
    RUN["cases"][case.operation.label] += 1
    RUN["statuses"][str(response.status_code)] += 1
    RUN["by_operation"][f"{case.operation.label} {response.status_code}"] += 1
    case.validate_response(response, checks=CHECKS)
    # Health names its database file for operators; everything else must not show a path.
    kind = response.headers.get("content-type", [""])[0]
    if case.operation.path != "/api/health" and kind.startswith(("application/json", "text/")):
        shown = [p for p in server_paths(service) if p in response.text]
        assert not shown, f"{case.operation.label} answered with server paths {shown}: " \
                          f"{response.text[:300]}"
