"""Requests that once crashed the server now get a 4xx: huge integers, deep JSON, huge tasks."""

from __future__ import annotations

import json

import pytest

BIG = 2**63  # one past the largest signed 64-bit integer


@pytest.fixture(scope="module")
def service(server_factory):
    return server_factory(ACTFLEX_WORKERS="0")


@pytest.mark.parametrize("path", [
    f"/api/traces/{BIG}", f"/api/jobs/x/frames?after={BIG}", f"/api/jobs/x/events?after={BIG}",
    f"/api/knowledge/{BIG}",
])
def test_integers_past_64_bits_are_refused(service, path):
    with service.client() as c:
        method = c.delete if path.startswith("/api/knowledge") else c.get
        response = method(path)
        assert response.status_code == 422, (path, response.text)


def test_a_prompt_id_past_64_bits_is_refused(service):
    with service.client() as c:
        response = c.post(f"/api/jobs/x/prompts/{BIG}", json={"choice": "skip"})
        assert response.status_code == 422


def _submit(c, drawing: bytes, **form):
    return c.post("/api/jobs", data={"task": "Disassemble the battery pack", **form},
                  files={"cad_image": ("sb.png", drawing, "image/png")})


def test_deep_and_long_json_fields_and_huge_tasks_are_refused(service, sb_drawing):
    with service.client() as c:
        deep = _submit(c, sb_drawing, placement="[" * 100_000 + "]" * 100_000)
        assert deep.status_code == 422 and "placement" in deep.json()["detail"]
        long = _submit(c, sb_drawing, scene_options=json.dumps({"missing": ["x" * 200_000]}))
        assert long.status_code == 422 and "longer than" in long.json()["detail"]
        task = _submit(c, sb_drawing, task="Disassemble the pack. " * 200)  # 4 400 characters
        assert task.status_code == 422 and "one sentence" in task.json()["detail"]
        huge = _submit(c, sb_drawing, task="Disassemble the pack. " * 50_000)  # over 1 MB
        assert huge.status_code == 400  # the form parser's own part limit, not a crash
        assert c.get("/api/jobs").json() == []  # nothing was stored


def test_every_error_has_one_body(service):
    """detail (a sentence) and reason (a code), from the app, FastAPI's validation, Starlette's
    routing and the body-size limit alike; validation adds the fields in `errors`."""
    with service.client() as c:
        invalid = c.get("/api/jobs?limit=0")
        assert invalid.status_code == 422
        body = invalid.json()
        assert body["reason"] == "invalid_request" and "query.limit" in body["detail"]
        assert body["errors"][0]["loc"] == ["query", "limit"]
        answers = {
            404: c.get("/api/jobs/nope"),
            405: c.delete("/api/health"),
            400: c.post("/api/knowledge", content=b"\x80 not UTF-8", headers={
                "content-type": "application/json"}),
            413: c.post("/api/knowledge", content=b"x" * (21 * 2**20),  # the limit is 20 MiB
                        headers={"content-type": "application/json"}),
        }
        for status, response in answers.items():
            assert response.status_code == status, response.text
            assert set(response.json()) == {"detail", "reason"}, response.text
            assert isinstance(response.json()["detail"], str)
        assert answers[404].json()["reason"] == "not_found"
        assert answers[413].json()["reason"] == "too_large"
