"""The plan meets the cell (app/pipeline/reconcile.py): a plan that under-counts is amended
from the camera, the trace and the monitor say so, a final look that still sees parts turns
a success into a partial one, a region no component explains is asked about before anything
under it moves, and `pipeline.reconcile` "off" runs the plan as decoded. Real
jobs in-process (SQLite file, pybullet DIRECT), the goal module a fake model server on
127.0.0.1 that misreads the drawing on purpose."""

from __future__ import annotations

import threading

import pytest

from app.api.schemas import JobPublic
from app.bench.fake_models import FakeModelServer, Faults
from app.bench.inprocess import run_one
from app.config import Settings
from app.jobs.runner import run_job
from app.llm.registry import build_registry
from app.pipeline import reconcile
from app.pipeline.schemas import Plan
from app.sim.cad import render_exploded
from app.sim.products import DB
from app.store import queries as q
from app.store import questions

ONE_CELL = Plan(title="t", components=["lid", "cell", "case"], colors=["blue", "green", "gray"],
                disassembly_steps=["Remove the blue lid", "Remove the green cell"])


@pytest.fixture(scope="module")
def undercounting(store):
    """(db, settings, registry) whose model `openai:fake` decodes one cell where there are
    several (the goal module's misreading; every other module stays symbolic)."""
    db, settings, _ = store
    server = FakeModelServer("openai", faults=Faults(plan_copies=1)).start()
    settings = Settings(**{**settings.model_dump(), "openai_base_url": server.url})
    yield db, settings, build_registry(settings)
    server.stop()


def misread_job(undercounting, product: str, mode: str) -> tuple:
    db = undercounting[0]
    run = run_one(*undercounting, product, {}, models={"goal": "openai:fake"},
                  pipeline={"reconcile": mode})
    job, steps = q.job_with_steps(db, run["id"])
    return run, job, steps


def test_extra_copies_are_added_after_the_last_step_of_their_colour():
    plan = ONE_CELL.model_copy(deep=True)
    parts = reconcile.removed_parts(plan)
    seen = {"green": [{}] * 4, "blue": [{}]}
    counts = reconcile.tally(plan, 0, seen, parts)
    amended = reconcile.amend(plan, 0, counts, parts, room=8)
    assert plan.disassembly_steps == ["Remove the blue lid", *["Remove the green cell"] * 4]
    assert amended is not None and amended.at == [2, 3, 4]
    assert "4 green cell-sized regions on the product, 1 step planned" in amended.counts[0].words()
    room = reconcile.amend(ONE_CELL.model_copy(deep=True), 0, counts, parts, room=2)
    assert room is not None and len(room.at) == 2  # bounded


def test_a_resumed_job_keeps_counting_the_steps_the_camera_added(monkeypatch):
    # Four green regions for one cell step: a job that has had MAX_ADDED steps added before it
    # parked on a question gets none more when it resumes (it kept adding, 63 steps at most).
    seen = {"green": [{}] * 4, "blue": [{}]}
    monkeypatch.setattr(reconcile, "regions", lambda *args: seen)
    fresh = reconcile.Reconciler("amend", ONE_CELL)
    assert fresh.look(ONE_CELL.model_copy(deep=True), 0, None, None) is not None
    stored = list(range(2, 2 + reconcile.MAX_ADDED))  # the plan's added_from_camera
    resumed = reconcile.Reconciler("amend", ONE_CELL, added=stored)
    assert resumed.look(ONE_CELL.model_copy(deep=True), 0, None, None) is None


def test_a_plan_that_misses_three_cells_is_amended_from_the_camera(undercounting):
    run, job, steps = misread_job(undercounting, "FB", "amend")
    assert run["status"] == "succeeded" and run["metrics"]["all"] >= 0.95, run
    assert [s.status for s in steps] == ["succeeded"] * 5
    assert sorted(job.plan["added_from_camera"]) == [2, 3, 4]  # the monitor's "added" marks
    events = q.events_after(undercounting[0], job.id, 0, 10_000)
    amended = [e.data for e in events if e.type == "plan.amended"]
    assert amended and "green cell-sized region" in amended[0]["why"], amended
    assert all(e["seen"] for e in amended)
    checks = [c for c in q.job_trace(undercounting[0], job.id) if c.module == "reconcile"]
    assert {c.parsed["decision"] for c in checks} >= {"amended", "kept"}
    assert all(c.ok and "against the plan's steps" in c.prompt for c in checks)
    outcome = JobPublic.of(job, steps).outcome
    assert not outcome["partial"] and outcome["left_in_place"] == []


def test_off_runs_the_plan_as_decoded(undercounting):
    run, job, steps = misread_job(undercounting, "DB", "off")
    assert [s.status for s in steps] == ["succeeded", "succeeded"]  # lid and one cell
    assert run["metrics"]["all"] < 0.9  # a cell left in the case: the paper's loop
    assert not [e for e in q.events_after(undercounting[0], job.id, 0, 10_000)
                if e.type in ("plan.amended", "job.final_look")]


def test_a_final_look_that_still_sees_parts_makes_the_success_partial(undercounting,
                                                                        monkeypatch):
    monkeypatch.setattr(reconcile, "MAX_ADDED", 0)  # nothing may be added: only the look
    run, job, steps = misread_job(undercounting, "DB", "amend")
    assert run["status"] == "succeeded"
    outcome = JobPublic.of(job, steps).outcome
    assert outcome["partial"] and outcome["label"] == "succeeded (partial)"
    [left] = outcome["left_in_place"]
    assert left["words"] == "1 green cell-sized region still on the product", left
    assert job.result["left_in_place"] == outcome["left_in_place"]
    listed = JobPublic.of(job, counts={"succeeded": 2}).outcome  # the job list says it too
    assert listed["partial"] and listed["left_in_place"] == 1


def test_a_right_plan_is_left_alone(store):
    run = run_one(*store, "DB", {})
    job, steps = q.job_with_steps(store[0], run["id"])
    assert run["status"] == "succeeded" and len(steps) == 3
    assert "added_from_camera" not in job.plan
    assert JobPublic.of(job, steps).outcome["left_in_place"] == []


@pytest.fixture(scope="module")
def lidless(store):
    """(db, settings, registry) whose model `openai:fake` decodes the drawing without its lid."""
    db, settings, _ = store
    server = FakeModelServer("openai", faults=Faults(plan_forgets=("lid",))).start()
    settings = Settings(**{**settings.model_dump(), "openai_base_url": server.url})
    yield db, settings, build_registry(settings)
    server.stop()


def run_until_asked(lidless) -> str:
    db, settings, registry = lidless
    models = {**dict.fromkeys(("entity", "perception", "matching", "action"), "symbolic"),
              "goal": "openai:fake"}
    job = q.create_job(db, cad_bytes=render_exploded(DB), media_type="image/png", task=DB.task,
                       robot="panda", scene="DB", placement={}, models=models)
    assert claim_and_run(lidless) == "paused"
    return job.id


def claim_and_run(lidless) -> str:
    db, settings, registry = lidless
    claimed = q.claim_job(db, "test", 600, 3)
    return run_job(db, settings, registry, claimed, "test", threading.Event())


@pytest.mark.parametrize("choice", ["remove", "ignore"])
def test_a_part_the_plan_does_not_name_is_asked_about_first(lidless, choice):
    db = lidless[0]
    job_id = run_until_asked(lidless)
    [prompt] = questions.list_prompts(db, job_id)
    assert prompt.kind == "unplanned_part" and prompt.choices == ["remove", "ignore", "abort"]
    assert prompt.part["color"] == "blue" and "blue" in prompt.question
    assert prompt.step_index == 0 and prompt.frame_sha256  # asked before anything moved
    assert q.get_blob(db, prompt.frame_sha256).media_type == "image/png"  # the marked frame
    questions.answer_prompt(db, job_id, prompt.id, choice)
    assert claim_and_run(lidless) == "succeeded"
    job, steps = q.job_with_steps(db, job_id)
    if choice == "remove":  # the lid first, as its own step, then both cells
        assert [s.text for s in steps] == ["Remove the blue part", "Remove the green cell",
                                           "Remove the green cell"]
        assert all(s.status == "succeeded" for s in steps)
        assert job.result["metrics"]["all"] >= 0.95 and 0 in job.plan["added_from_camera"]
    else:  # left as the person said, and not asked again
        assert job.plan["ignored_colours"] == ["blue"]
        assert len(questions.list_prompts(db, job_id)) == 1
