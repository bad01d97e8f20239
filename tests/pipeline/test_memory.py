"""Episodic memory (issue 19): the lid whose top centre will not hold the cup, the grip search
that finds another place, the experience it leaves, and the next job that recalls it; memory
off; the memories API; the migration that adds the table to an existing store."""

from __future__ import annotations

import json

import pytest
from conftest import BACKENDS
from support import wait_for_job

from app.errors import NotFound
from app.pipeline import grips
from app.pipeline.memory import Recollection, always_skipped, remembered_grip, signature
from app.pipeline.schemas import Plan
from app.store import keys
from app.store import memory as store
from app.store import queries as q
from app.store.db import open_database
from app.store.migrate import current_revision, downgrade_database, head

TASK = "Disassemble the battery pack"
NO_SEAL = {"no_seal": {"part": "lid", "radius": 0.03}}


@pytest.fixture(scope="module")
def server(server_factory):
    return server_factory(ACTFLEX_WORKERS="1", ACTFLEX_VISER_PORT="0")


def submit(client, drawing: bytes, pipeline: dict | None = None,
           scene_options: dict | None = None) -> dict:
    form = {"task": TASK, "robot": "panda", "scene": "SB",
            "scene_options": json.dumps(scene_options or NO_SEAL)}
    if pipeline is not None:
        form["pipeline"] = json.dumps(pipeline)
    response = client.post("/api/jobs", data=form,
                           files={"cad_image": ("sb.png", drawing, "image/png")})
    assert response.status_code == 202, response.text
    job = wait_for_job(client, response.json()["id"])
    assert job["status"] == "succeeded", (job["reason"], job["error"])
    return job


def lid_grips(job: dict) -> list[dict]:
    return job["steps"][0]["outcome"]["grips"]


def failed(job: dict) -> int:
    return sum(g["reason"] == "grip_failed" for s in job["steps"]
               for g in s["outcome"]["grips"])


def test_the_grip_search_finds_a_seal_and_the_next_job_recalls_it(server, sb_drawing):
    with server.client() as c:
        first = submit(c, sb_drawing)
        tried = lid_grips(first)
        # The perceived centre leaks (the cup says so); the search's first corner seals.
        assert [g["source"] for g in tried] == ["perceived", "search"]
        assert tried[0]["reason"] == "grip_failed" and "leaked" in tried[0]["message"]
        assert tried[1]["reason"] is None and abs(tried[1]["offset"][0]) > 0.3
        assert first["steps"][1]["outcome"]["grips"][0]["source"] == "perceived"  # the cell

        # A part's name finds that part's rows only (the product's signature names every part).
        mine = c.get("/api/memories", params={"q": "lid"}).json()
        assert [(m["job_id"], m["part_name"]) for m in mine] == [(first["id"], "lid")]
        assert c.get("/api/memories", params={"q": "li"}).json() == []  # words, not letters
        lid = mine[0]
        assert lid["robot"] == "panda" and lid["part_color"] == "blue"
        assert lid["signature"] == ["blue lid", "gray case", "green cell"]
        assert lid["grip_offset"] == tried[1]["offset"]
        assert [g["reason"] for g in lid["failed_grips"]] == ["grip_failed"]

        second = submit(c, sb_drawing)
        assert failed(second) == 0
        assert [g["source"] for g in lid_grips(second)] == ["memory"]
        memory = second["steps"][0]["outcome"]["memory"]
        assert memory["grip_from"]["job_id"] == first["id"]
        stored = [e for e in c.get(f"/api/jobs/{second['id']}/events").text.splitlines()
                  if "memory.stored" in e]
        assert stored, "each finished step says it was remembered"


def test_memory_off_reads_and_writes_nothing(server, sb_drawing):
    with server.client() as c:
        before = len(c.get("/api/memories").json())
        job = submit(c, sb_drawing, pipeline={"memory": False})
        assert failed(job) == 1  # no recall: the centre is tried (and leaks) again
        assert "memory" not in job["steps"][0]["outcome"]
        assert len(c.get("/api/memories").json()) == before


def test_a_step_a_person_skipped_is_remembered_with_the_answer(server, sb_drawing):
    with server.client() as c:
        response = c.post("/api/jobs", data={
            "task": TASK, "scene": "SB", "scene_options": json.dumps({"missing": ["cell"]})},
            files={"cad_image": ("sb.png", sb_drawing, "image/png")})
        job_id = response.json()["id"]
        wait_for_job(c, job_id, states=("paused",))
        [prompt] = c.get(f"/api/jobs/{job_id}/prompts").json()
        c.post(f"/api/jobs/{job_id}/prompts/{prompt['id']}", json={"choice": "skip"})
        assert wait_for_job(c, job_id)["status"] == "succeeded"
        mine = {m["part_name"]: m for m in c.get("/api/memories").json()
                if m["job_id"] == job_id}
        assert (mine["cell"]["status"], mine["cell"]["reason"], mine["cell"]["answer"]) == (
            "skipped", "skipped_by_human", "skip")
        assert mine["lid"]["answer"] is None and mine["lid"]["status"] == "succeeded"


def test_a_missing_part_a_person_always_skips_is_skipped_without_asking(server, sb_drawing):
    form = {"task": TASK, "scene": "SB", "scene_options": json.dumps({"missing": ["cell"]})}
    with server.client() as c:
        def skips() -> int:
            return sum(m["answer"] == "skip" for m in c.get("/api/memories").json()
                       if m["part_name"] == "cell")

        while skips() < 2:  # a person skips the missing cell in two jobs (one may be done)
            job_id = c.post("/api/jobs", data=form, files={
                "cad_image": ("sb.png", sb_drawing, "image/png")}).json()["id"]
            wait_for_job(c, job_id, states=("paused",))
            [prompt] = c.get(f"/api/jobs/{job_id}/prompts").json()
            c.post(f"/api/jobs/{job_id}/prompts/{prompt['id']}", json={"choice": "skip"})
            assert wait_for_job(c, job_id)["status"] == "succeeded"
        job_id = c.post("/api/jobs", data=form, files={
            "cad_image": ("sb.png", sb_drawing, "image/png")}).json()["id"]
        job = wait_for_job(c, job_id)
        assert job["status"] == "succeeded" and c.get(f"/api/jobs/{job_id}/prompts").json() == []
        cell = next(s for s in job["steps"] if "cell" in s["text"])
        assert (cell["status"], cell["reason"]) == ("skipped", "remembered_skip")
        assert "a person skipped it every time before" in cell["error"]


def test_scene_options_no_seal_is_validated(server, sb_drawing):
    with server.client() as c:
        response = c.post("/api/jobs", data={
            "task": TASK, "scene": "SB",
            "scene_options": json.dumps({"no_seal": {"part": "lid", "radius": -1}})},
            files={"cad_image": ("sb.png", sb_drawing, "image/png")})
    assert response.status_code == 422
    assert "scene_options.no_seal.radius" in response.json()["detail"]
    for option in ({"no_seal": {"part": "handle", "radius": 0.03}}, {"cover": {"part": "hood"}}):
        with server.client() as c:
            response = c.post("/api/jobs", data={
                "task": TASK, "scene": "SB", "scene_options": json.dumps(option)},
                files={"cad_image": ("sb.png", sb_drawing, "image/png")})
        assert response.status_code == 422, option
        detail = response.json()["detail"]
        assert "names no removable part of SB" in detail and "valid names: cell, lid" in detail


def test_memories_are_listed_searched_read_and_deleted(server):
    with server.client() as c:
        every = c.get("/api/memories").json()
        assert len(every) >= 4 and every == sorted(every, key=lambda m: -m["created_at"])
        found = c.get("/api/memories", params={"q": "remove the GREEN"}).json()
        assert found and {m["part_name"] for m in found} == {"cell"}
        assert c.get("/api/memories", params={"q": "no such part"}).json() == []
        assert c.get("/api/memories", params={"robot": "ur5"}).json() == []
        one = every[0]
        assert c.get(f"/api/memories/{one['id']}").json() == one
        assert c.delete(f"/api/memories/{one['id']}").status_code == 204
        assert c.get(f"/api/memories/{one['id']}").status_code == 404
        assert c.delete(f"/api/memories/{one['id']}").status_code == 404


def test_forgetting_a_memory_needs_the_admin_role(server):
    db = open_database(f"sqlite:///{server.db_path}")
    try:
        operator = keys.create_key(db, "op", "operator")
        admin = keys.create_key(db, "ad", "admin")
    finally:
        db.dispose()
    with server.client() as c:
        some = c.get("/api/memories", headers={"Authorization": f"Bearer {operator}"}).json()
        path = f"/api/memories/{some[0]['id']}"
        refused = c.delete(path, headers={"Authorization": f"Bearer {operator}"})
        assert refused.status_code == 403
        assert c.delete(path, headers={"Authorization": f"Bearer {admin}"}).status_code == 204


def test_an_existing_store_gets_the_memory_table(tmp_path):
    url = f"sqlite:///{tmp_path / 'old.db'}"
    db = open_database(url)
    job = q.create_job(db, cad_bytes=b"x", media_type="image/png", task="t", robot="panda",
                       scene="SB", placement={}, models={})
    downgrade_database(db, "0002")  # the store as the release before memory left it
    assert current_revision(db) == "0002"
    db.dispose()
    db = open_database(url)
    try:
        assert current_revision(db) == head()
        assert q.get_job(db, job.id).task == "t"
        row = store.add_experience(db, job_id=job.id, step_index=0, robot="panda",
                                   signature=["blue lid"], product="blue lid", part_name="lid",
                                   part_color="blue", step_text="Remove the blue lid",
                                   status="succeeded", grip_offset=[0.4, 0.0])
        [(found, similarity)] = store.recall(db, "panda", "Lid", "BLUE", ["blue lid", "x"])
        assert found.id == row.id and similarity == 0.5
    finally:
        db.dispose()


@pytest.mark.parametrize("store_url", BACKENDS, indirect=True)
def test_recall_ranks_by_signature_then_recency_and_search_finds_words(store_url):
    db = open_database(store_url)
    job = q.create_job(db, cad_bytes=b"x", media_type="image/png", task="t", robot="panda",
                       scene="SB", placement={}, models={})
    common = {"job_id": job.id, "step_index": 0, "robot": "panda", "part_name": "lid",
              "part_color": "blue", "step_text": "s", "status": "succeeded"}
    try:
        same = store.add_experience(db, signature=["a", "b"], product="a, b", **common)
        newer = store.add_experience(db, signature=["a", "c"], product="a, c", **common)
        newest = store.add_experience(db, signature=["a", "b"], product="a, b", **common)
        store.add_experience(db, signature=["a", "b"], product="a, b",
                             **{**common, "robot": "ur5"})
        ranked = [r.id for r, _ in store.recall(db, "panda", "lid", "blue", ["a", "b"])]
        assert ranked == [newest.id, same.id, newer.id]
        assert [r.id for r in store.list_experiences(db, "A, C")] == [newer.id]
        assert store.list_experiences(db, "100%") == []  # % is a character, not a wildcard
        assert len(store.list_experiences(db, "LID", robot="panda")) == 3
        store.delete_experience(db, newest.id)
        with pytest.raises(NotFound):
            store.get_experience(db, newest.id)
    finally:
        db.dispose()


def _recalled(**kw) -> Recollection:
    fields = {"id": 1, "job_id": "j", "similarity": 1.0, "status": "succeeded", "reason": None,
              "grip_offset": None, "failed_grips": 0, "answer": None, **kw}
    return Recollection(**fields)


def test_what_the_loop_takes_from_memory():
    plan = Plan(title="t", components=["lid", "cell", "Lid"], colors=["blue", "green", "Blue"],
                disassembly_steps=["x"])
    assert signature(plan) == ["blue lid", "green cell"]
    best = _recalled(id=2, grip_offset=[0.4, 0.0])
    assert remembered_grip([_recalled(status="failed", grip_offset=[0.1, 0]), best]) is best
    assert always_skipped([_recalled(answer="skip"), _recalled(answer="skip")])
    assert not always_skipped([_recalled(answer="skip"), _recalled()])
    assert not always_skipped([])


def test_grip_candidates_come_remembered_perceived_then_both_ends():
    def grip(x: float, source: str) -> grips.Grip:
        return grips.Grip(pixel=(0, 0), point=(x, 0.0, 0.1), offset=(x, 0.0),
                          offset_m=(x, 0.0), source=source)

    perceived = grip(0.0, "perceived")
    found = list(grips.candidates(perceived, (0.4, 0.0), lambda o, s: grip(o[0] / 10, s)))
    # The search's first end is where memory already gripped, so it is not tried twice.
    assert [(g.source, round(g.offset[0], 3)) for g in found] == [
        ("memory", 0.04), ("perceived", 0.0), ("search", -0.038)]
    # A remembered centre is no offset at all: the perceived point goes first.
    plain = list(grips.candidates(perceived, (0.01, 0.0), lambda o, s: None))
    assert [g.source for g in plain] == ["perceived"]
