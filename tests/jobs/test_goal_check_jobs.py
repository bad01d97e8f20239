"""Whole jobs through the real API and worker whose goal module is a model (a fake OpenAI-
compatible server on 127.0.0.1 whose first answers are scripted; later ones it reads off the
drawing): its plan is checked against the symbolic decoder's counts of the drawing
(app/pipeline/plan_check.py). Every other module is symbolic."""

from __future__ import annotations

import io
import json

import httpx
import pytest
from fake_model_servers import FakeModelServer
from PIL import Image
from support import wait_for_job

from app.bench.inprocess import run_one
from app.config import Settings
from app.llm.registry import build_registry
from app.pipeline.schemas import Plan
from app.store import queries as q

GOAL = {"goal": "openai:fake"}
ONE_CELL = Plan(title="Battery pack", components=["lid", "cell", "case"],
                colors=["blue", "green", "gray"],
                disassembly_steps=["Remove the blue lid", "Remove the green cell"])
DISAGREES = "the drawing evidence disagrees: the drawing shows 2 green parts, the plan lists 1"


@pytest.fixture(scope="module")
def fake():
    server = FakeModelServer("openai").start()
    yield server
    server.stop()


@pytest.fixture(scope="module")
def server(server_factory, fake):
    return server_factory(ACTFLEX_WORKERS="1", ACTFLEX_OPENAI_BASE_URL=fake.url)


def run(server, fake, scene: str, script: list[str], models: dict[str, str],
        drawing: bytes | None = None) -> tuple[dict, list[dict], str]:
    """The finished job, its trace and its events, the goal model answering `script` first."""
    fake.script = [{"text": text} for text in script]
    with server.client() as c:
        cad = drawing or c.get(f"/api/scenes/{scene}/cad").content
        form = {"task": "Disassemble the battery pack", "robot": "panda", "scene": scene,
                "models": json.dumps(models)}
        response = c.post("/api/jobs", data=form,
                          files={"cad_image": ("drawing.png", cad, "image/png")})
        assert response.status_code == 202, response.text
        job = wait_for_job(c, response.json()["id"], 120)
        return job, trace(c, job["id"]), c.get(f"/api/jobs/{job['id']}/events").text


def trace(c: httpx.Client, job_id: str) -> list[dict]:
    return c.get(f"/api/jobs/{job_id}/trace").json()


def goal_rows(rows: list[dict]) -> tuple[list[dict], list[dict]]:
    """The goal model's rows and the check's rows."""
    return ([r for r in rows if r["module"] == "goal"],
            [r for r in rows if r["module"] == "goal_check"])


def test_an_undercounting_plan_is_reasked_and_the_job_runs_the_corrected_one(server, fake):
    job, rows, events = run(server, fake, "DB", [ONE_CELL.model_dump_json()], GOAL)
    assert job["status"] == "succeeded", (job["reason"], job["error"])
    assert job["plan"]["components"].count("cell") == 2 and job["plan"]["warnings"] == []
    assert [s["component"] for s in job["steps"]] == ["lid", "cell", "cell"]
    assert "added_from_camera" not in job["plan"]  # the plan needed no amending
    asked, [check] = goal_rows(rows)
    assert [r["ok"] for r in asked] == [True, True]
    assert "the drawing shows 2 green parts, the plan lists 1" in asked[1]["prompt"]
    assert (check["provider"], check["model"]) == ("drawing", "symbolic")
    assert check["parsed"]["decision"] == "re-asked"
    assert check["parsed"]["evidence"]["colours"] == {"blue": 1, "green": 2, "neutral": 1}
    assert "plan.warning" not in events


def test_a_plan_that_keeps_disagreeing_is_kept_and_flagged(server, fake):
    job, rows, events = run(server, fake, "DB", [ONE_CELL.model_dump_json()] * 2, GOAL)
    assert job["status"] == "succeeded", (job["reason"], job["error"])  # never failed on it
    assert job["plan"]["warnings"] == [DISAGREES]
    assert "event: plan.warning" in events and DISAGREES in events
    asked, [check] = goal_rows(rows)
    assert len(asked) == 2 and check["parsed"]["decision"] == "kept"
    assert [a["components"] for a in check["parsed"]["answers"]] == [ONE_CELL.components] * 2
    assert "4 parts: blue lid, green cell (2), gray case." in check["prompt"]
    # The kept plan under-counts, and the camera's check still adds the cell it missed.
    assert job["plan"]["added_from_camera"] and len(job["steps"]) == 3


def test_a_symbolic_goal_is_not_checked(server, fake):
    before = len(fake.chat_requests())
    job, rows, events = run(server, fake, "DB", [], {"goal": "symbolic"})
    assert job["status"] == "succeeded" and job["plan"]["warnings"] == []
    assert goal_rows(rows)[1] == [] and "plan.warning" not in events
    assert len(fake.chat_requests()) == before  # no model was asked


def test_a_drawing_the_decoder_cannot_read_leaves_the_model_plan_standing(server, fake):
    blank = io.BytesIO()
    Image.new("RGB", (640, 480), "white").save(blank, "PNG")
    sb = ONE_CELL.model_copy(update={"title": "SB"})
    job, rows, events = run(server, fake, "SB", [sb.model_dump_json()], GOAL, blank.getvalue())
    assert job["status"] == "succeeded", (job["reason"], job["error"])
    assert job["plan"]["title"] == "SB" and job["plan"]["warnings"] == []
    asked, [check] = goal_rows(rows)
    assert len(asked) == 1 and check["parsed"]["decision"] == "no_evidence"
    assert "cannot read the drawing" in check["prompt"]


def test_the_setting_off_runs_the_model_plan_unchecked(store, fake):
    db, settings, _ = store
    settings = Settings(**{**settings.model_dump(), "openai_base_url": fake.url,
                           "goal_check": False})
    fake.script = [{"text": ONE_CELL.model_dump_json()}]
    run = run_one(db, settings, build_registry(settings), "DB", {}, models=GOAL,
                  pipeline={"reconcile": "off"})
    job, steps = q.job_with_steps(db, run["id"])
    assert job.plan["components"] == ONE_CELL.components and job.plan["warnings"] == []
    assert [c.module for c in q.job_trace(db, job.id) if c.step_index is None] == ["goal"]
    assert len(steps) == 2  # the plan as the model gave it
