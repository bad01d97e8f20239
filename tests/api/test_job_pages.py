"""Paging through 1 200 jobs with cursors, and the list's filters."""

from __future__ import annotations

from fastapi.testclient import TestClient

from app.config import Settings
from app.main import create_app
from app.store import queries as q
from app.store.db import open_database

SYMBOLIC = dict.fromkeys(("goal", "entity", "perception", "matching", "action"), "symbolic")


def _jobs(db, n: int, **kw) -> list[str]:
    return [q.create_job(db, cad_bytes=b"\x89PNG drawing", media_type="image/png",
                         task="Disassemble the battery pack", placement={}, models=SYMBOLIC,
                         **{"robot": "panda", "scene": "SB", **kw}).id for _ in range(n)]


def test_every_job_once_over_pages_newest_first(tmp_path):
    settings = Settings(database_url=f"sqlite:///{tmp_path / 'store.db'}", workers=0,
                        viser_port=0, max_queued_jobs=5000)
    with TestClient(create_app(settings), base_url="http://127.0.0.1") as c:
        db = open_database(settings.database_url)
        made = _jobs(db, 1100) + _jobs(db, 100, robot="ur10", scene="DB")
        seen, cursor, pages = [], None, 0
        while True:
            got = c.get("/api/jobs", params={"limit": 500, **({"cursor": cursor} if cursor
                                                               else {})})
            assert got.status_code == 200 and got.headers["x-total-count"] == "1200"
            seen += [job["id"] for job in got.json()]
            pages += 1
            cursor = got.headers.get("x-next-cursor")
            if cursor is None:
                break
            assert got.headers["link"].startswith("</api/jobs?") and "rel=\"next\"" in \
                got.headers["link"]
        assert pages == 3 and len(seen) == len(set(seen)) == 1200
        assert set(seen) == set(made)
        created = {j.id: (j.created_at, j.id) for j in q.list_jobs(db, limit=2000)}
        assert [created[i] for i in seen] == sorted(created.values(), reverse=True)

        ur10 = c.get("/api/jobs", params={"robot": "ur10", "scene": "DB", "limit": 60})
        assert ur10.headers["x-total-count"] == "100" and len(ur10.json()) == 60
        rest = c.get(ur10.headers["link"][1:].split(">")[0])
        assert len(rest.json()) == 40 and "x-next-cursor" not in rest.headers
        assert {j["robot"] for j in ur10.json() + rest.json()} == {"ur10"}
        newest = max(created.values())[0]
        assert len(c.get("/api/jobs", params={"since": newest}).json()) >= 1
        assert c.get("/api/jobs", params={"status": "succeeded"}).json() == []

        bad = c.get("/api/jobs", params={"cursor": "not-a-cursor"})
        assert bad.status_code == 422 and bad.json()["reason"] == "bad_input"
        db.dispose()


def test_a_trace_pages_and_filters(tmp_path):
    from app.bench.inprocess import run_one
    from app.llm.registry import build_registry

    settings = Settings(database_url=f"sqlite:///{tmp_path / 'store.db'}", workers=0,
                        viser_port=0)
    with TestClient(create_app(settings), base_url="http://127.0.0.1") as c:
        db = open_database(settings.database_url)
        job_id = run_one(db, settings, build_registry(settings), "SB", {})["id"]
        whole = c.get(f"/api/jobs/{job_id}/trace").json()
        assert len(whole) >= 6 and "x-next-cursor" not in c.get(
            f"/api/jobs/{job_id}/trace").headers
        paged = _every_page(c, f"/api/jobs/{job_id}/trace", 3, "after")
        assert [r["id"] for r in paged] == [r["id"] for r in whole]
        perception = c.get(f"/api/jobs/{job_id}/trace", params={"module": "perception"}).json()
        assert perception and {r["module"] for r in perception} == {"perception"}
        assert c.get(f"/api/jobs/{job_id}/trace", params={"ok": "false"}).json() == []
        assert c.get(f"/api/jobs/{job_id}/trace", params={"limit": 5000}).status_code == 422
        db.dispose()


def _every_page(client, path: str, limit: int, cursor_param: str) -> list[dict]:
    """Every row of a list, page by page, following X-Next-Cursor."""
    rows, cursor = [], None
    while True:
        page = client.get(path, params={"limit": limit,
                                        **({cursor_param: cursor} if cursor else {})})
        rows += page.json()
        cursor = page.headers.get("x-next-cursor")
        if cursor is None:
            return rows


def test_knowledge_and_memories_page(tmp_path):
    from app.store import memory

    settings = Settings(database_url=f"sqlite:///{tmp_path / 'store.db'}", workers=0,
                        viser_port=0)
    with TestClient(create_app(settings), base_url="http://127.0.0.1") as c:
        for n in range(7):
            made = c.post("/api/knowledge", json={"title": f"note {n}", "text": "Keep the lid."})
            assert made.status_code == 201, made.text
        titles = [d["title"] for d in _every_page(c, "/api/knowledge", 3, "before")]
        assert titles == [f"note {n}" for n in reversed(range(7))]
        assert all(d["chunks"] == 1 for d in c.get("/api/knowledge").json())

        db = open_database(settings.database_url)
        jobs = _jobs(db, 5)
        for job_id in jobs:
            memory.add_experience(db, job_id=job_id, step_index=0, robot="panda",
                                  signature=["blue lid"], product="SB", part_name="lid",
                                  part_color="blue", step_text="Remove the blue lid",
                                  status="succeeded")
        seen = [m["job_id"] for m in _every_page(c, "/api/memories", 2, "cursor")]
        assert seen == list(reversed(jobs))
        assert c.get("/api/memories", params={"cursor": "bad"}).status_code == 422
        db.dispose()
