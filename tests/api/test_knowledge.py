"""The knowledge library: documents over HTTP, BM25 retrieval, and rules that bind the plan."""

from __future__ import annotations

import pytest
from support import wait_for_job

from app.pipeline.knowledge import Reference, forbidding_rule, rules_in
from app.pipeline.schemas import Entity

RULE_DOC = """# Handling the SB pack

The green cell is a lithium module. Do not touch the green cell: it may be damaged.

## Lids
Lids come off first and go to the deposit.
"""


def ref(text: str) -> Reference:
    return Reference(chunk_id=7, doc_id=1, title="Shop rules", text=text, score=1.0)


@pytest.mark.parametrize("sentence", [
    "Do not touch the green circuit board.", "Never remove the green board!",
    "The green circuit board must not be touched.", "Robots must not lift the green board",
])
def test_prohibitions_in_several_phrasings_forbid_the_named_part(sentence):
    rule = forbidding_rule([ref(sentence)], Entity(name="board", color="green", type="board"))
    assert rule is not None and rule.reference.chunk_id == 7 and "chunk 7" in rule.cite()


def test_a_rule_about_another_part_or_colour_does_not_apply():
    refs = [ref("Do not touch the green circuit board. Lids may be removed.")]
    assert forbidding_rule(refs, Entity(name="lid", color="blue")) is None
    assert forbidding_rule(refs, Entity(name="board", color="red")) is None
    assert len(rules_in(refs)) == 1


@pytest.fixture(scope="module")
def server(server_factory):
    return server_factory(ACTFLEX_WORKERS="1")


def test_documents_can_be_added_searched_and_deleted(server):
    with server.client() as c:
        doc = c.post("/api/knowledge", json={"title": "Shop rules", "text": RULE_DOC,
                                             "tags": ["battery"]})
        assert doc.status_code == 201 and doc.json()["chunks"] == 2  # one per section
        assert c.post("/api/knowledge", json={"title": "", "text": "x"}).status_code == 422
        hits = c.get("/api/knowledge/search", params={"q": "green cell touch"}).json()
        assert hits and "Do not touch the green cell" in hits[0]["text"]
        assert hits[0]["score"] > 0 and hits[0]["title"] == "Shop rules"
        # FTS syntax in a query is just words, never an error.
        assert c.get("/api/knowledge/search", params={"q": 'lid" OR NEAR('}).status_code == 200
        listed = c.get("/api/knowledge").json()
        assert [d["title"] for d in listed] == ["Shop rules"]
        assert c.delete(f"/api/knowledge/{doc.json()['id']}").status_code == 204
        assert c.get("/api/knowledge").json() == []
        assert c.get("/api/knowledge/search", params={"q": "green cell"}).json() == []
        assert c.delete(f"/api/knowledge/{doc.json()['id']}").status_code == 404


def test_a_rule_in_the_library_skips_its_step_and_is_cited(server, sb_drawing):
    with server.client() as c:
        doc = {"title": "Shop rules", "text": RULE_DOC}
        doc_id = c.post("/api/knowledge", json=doc).json()["id"]
        try:
            job_id = c.post("/api/jobs", data={"task": "Disassemble the battery pack"},
                            files={"cad_image": ("sb.png", sb_drawing, "image/png")}).json()["id"]
            job = wait_for_job(c, job_id)
        finally:
            c.delete(f"/api/knowledge/{doc_id}")
        assert job["status"] == "succeeded", job["error"]
        lid, cell = job["steps"]
        assert lid["status"] == "succeeded" and cell["status"] == "skipped"
        assert cell["reason"] == "rule" and "Do not touch the green cell" in cell["error"]
        assert cell["knowledge"][0]["title"] == "Shop rules"
        distances = job["result"]["distances"]
        assert distances["lid"] < 0.1 and distances["cell"] > 0.5  # the cell stayed put
        trace = c.get(f"/api/jobs/{job_id}/trace").json()
        lid_action = next(t for t in trace if t["module"] == "action" and t["step_index"] == 0)
        assert "[chunk " in lid_action["prompt"] and "Shop rules" in lid_action["prompt"]
        assert not any(t["module"] == "action" and t["step_index"] == 1 for t in trace)


def test_the_device_keeps_its_circuit_board_when_a_rule_says_so(server):
    from app.sim.cad import render_exploded
    from app.sim.products import PRODUCTS

    with server.client() as c:
        doc = {"title": "Electronics handling", "tags": ["device"],
               "text": "Do not touch the green circuit board: it is glued to the case."}
        doc_id = c.post("/api/knowledge", json=doc).json()["id"]
        try:
            drawing = render_exploded(PRODUCTS["DEVICE"])
            job_id = c.post("/api/jobs", data={"task": "Disassemble the electronic device",
                                               "scene": "DEVICE"},
                            files={"cad_image": ("d.png", drawing, "image/png")}).json()["id"]
            job = wait_for_job(c, job_id)
        finally:
            c.delete(f"/api/knowledge/{doc_id}")
        assert job["status"] == "succeeded", job["error"]
        steps = {s["component"]: s for s in job["steps"]}
        assert [s["status"] for s in job["steps"]] == ["succeeded", "succeeded", "skipped"]
        board = steps["board"]
        assert board["reason"] == "rule"
        assert "Do not touch the green circuit board" in board["error"]
        distances = job["result"]["distances"]
        assert distances["lid"] < 0.1 and distances["battery"] < 0.1
        assert distances["board"] > 0.5 and distances["case"] < 0.01  # both left in place
        trace = c.get(f"/api/jobs/{job_id}/trace").json()
        battery_action = next(t for t in trace if t["module"] == "action" and t["step_index"] == 1)
        assert "Electronics handling" in battery_action["prompt"]
        assert board["knowledge"][0]["title"] == "Electronics handling"
