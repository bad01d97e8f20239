"""The queue on a real SQLite file: claiming, leases, reclaiming, cancellation."""

from __future__ import annotations

import time

import pytest

from app.errors import Conflict
from app.store import control, questions
from app.store import queries as q
from app.store.db import open_database


@pytest.fixture
def db(tmp_path):
    database = open_database(f"sqlite:///{tmp_path / 'store.db'}")
    yield database
    database.dispose()


def new_job(db, task="Disassemble the battery pack"):
    return q.create_job(db, cad_bytes=b"\x89PNG fake", media_type="image/png", task=task,
                        robot="panda", scene="SB", placement={}, models={})


def test_wal_mode_and_busy_timeout(db):
    with db.writer.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert conn.exec_driver_sql("PRAGMA busy_timeout").scalar() == 10_000


def test_a_job_is_claimed_once_and_oldest_first(db):
    first, second = new_job(db), new_job(db)
    a = q.claim_job(db, "a", lease_seconds=30, max_attempts=2)
    b = q.claim_job(db, "b", lease_seconds=30, max_attempts=2)
    assert (a.id, b.id) == (first.id, second.id)
    assert q.claim_job(db, "c", lease_seconds=30, max_attempts=2) is None
    assert q.get_job(db, first.id).lease_owner == "a"


def test_expired_lease_is_reclaimed_then_failed_as_worker_lost(db):
    job = new_job(db)
    q.claim_job(db, "dead-1", lease_seconds=0.05, max_attempts=2)
    time.sleep(0.1)
    again = q.claim_job(db, "alive", lease_seconds=0.05, max_attempts=2)
    assert again.id == job.id and again.attempts == 2
    with pytest.raises(q.LeaseLost):  # the first worker, back from the dead, may not write
        q.renew_lease(db, job.id, "dead-1", 30)
    time.sleep(0.1)
    assert q.claim_job(db, "third", lease_seconds=30, max_attempts=2) is None
    failed = q.get_job(db, job.id)
    assert (failed.status, failed.reason) == ("failed", "worker_lost")
    types = [e.type for e in q.events_after(db, job.id)]
    assert types == ["job.queued", "job.running", "job.reclaimed", "job.running", "job.failed"]


def _call(job_id: str, step: int | None, module: str = "perception") -> dict:
    return {"job_id": job_id, "step_index": step, "module": module, "provider": "symbolic",
            "model": "symbolic", "template": module, "template_version": "1", "prompt": "p",
            "ok": True}


def test_a_lost_worker_leaves_fenced_rows_and_no_step_that_looks_alive(db):
    job = new_job(db)
    q.claim_job(db, "dead-1", lease_seconds=0.05, max_attempts=2)
    q.record_plan(db, job.id, "dead-1", {"components": []}, ["Remove the lid", "Remove cell"])
    first_goal = q.add_model_call(db, _call(job.id, None, "goal"), "dead-1")
    first_step = q.add_model_call(db, _call(job.id, 0), "dead-1")
    q.update_step(db, job.id, "dead-1", 0, status="running")
    time.sleep(0.1)
    q.claim_job(db, "alive", lease_seconds=0.05, max_attempts=2)
    with pytest.raises(q.LeaseLost):  # the dead worker's late answer is not written
        q.add_model_call(db, _call(job.id, 0), "dead-1")
    second_step = q.add_model_call(db, _call(job.id, 0), "alive")
    rows = {r.id: r for r in q.job_trace(db, job.id)}
    assert (rows[first_goal].claim, rows[first_goal].superseded) == (1, False)  # plan kept
    assert (rows[first_step].claim, rows[first_step].superseded) == (1, True)  # step redone
    assert (rows[second_step].claim, rows[second_step].superseded) == (2, False)
    assert [r["id"] for r in q.recorded_calls(db, job.id)] == [first_goal, second_step]
    q.update_step(db, job.id, "alive", 0, status="running")
    time.sleep(0.1)
    assert q.claim_job(db, "third", lease_seconds=30, max_attempts=2) is None  # worker_lost
    steps = q.job_steps(db, job.id)
    assert [(s.status, s.reason) for s in steps] == [("failed", "worker_lost"),
                                                     ("not_run", None)]
    ended = q.events_after(db, job.id)[-1]
    assert ended.type == "job.failed" and ended.data["not_run"] == [1]


def test_cancel_queued_running_and_finished(db):
    queued, running = new_job(db), new_job(db)
    assert control.request_cancel(db, queued.id).status == "cancelled"
    q.claim_job(db, "w", lease_seconds=30, max_attempts=2)
    assert control.request_cancel(db, running.id).cancel_requested
    assert q.renew_lease(db, running.id, "w", 30).cancel  # the worker learns of it
    with pytest.raises(Conflict):
        control.request_cancel(db, queued.id)


def test_events_are_sequenced_per_job(db):
    a, b = new_job(db), new_job(db)
    q.add_job_event(db, a.id, "plan.warning")
    q.add_job_event(db, b.id, "arm.returned_home")
    assert [e.seq for e in q.events_after(db, a.id)] == [1, 2]
    assert [e.type for e in q.events_after(db, a.id, after=1)] == ["plan.warning"]


def test_blobs_are_content_addressed(db):
    sha = q.save_blob(db, b"same bytes", "image/png")
    assert q.save_blob(db, b"same bytes", "image/png") == sha
    assert q.count_rows(db)["blob"] == 1


@pytest.mark.parametrize("policy", ["skip", "fail"])
def test_a_job_cancelled_while_asking_stays_cancelled_when_its_prompt_expires(db, policy):
    job = new_job(db)
    q.claim_job(db, "w1", 60, 2)
    pid = questions.ask_human(db, job.id, "w1", step_index=0, kind="missing_part",
                              question="Where is the cell?", part={"name": "cell"},
                              frame_sha256=None, timeout_s=0.2)
    assert control.request_cancel(db, job.id).status == "cancelled"
    time.sleep(0.3)
    questions.expire_prompts(db, policy)
    assert q.get_job(db, job.id).status == "cancelled"
    assert q.claim_job(db, "w2", 60, 2) is None  # nothing to run again
    with pytest.raises(Conflict, match="already"):
        questions.answer_prompt(db, job.id, pid, "skip")
    assert questions.expire_prompts(db, policy) == 0  # nothing open is left to expire
