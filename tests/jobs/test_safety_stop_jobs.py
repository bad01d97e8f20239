"""A safety stop halts the arm wherever the job is, the halt is recorded with its latency, the
arm holds still until resumed, and resume finishes the job. Real SQLite file, real worker loop
(on a thread of this process), pybullet DIRECT, the SB product (two steps)."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest
from fake_model_servers import FakeModelServer, Faults
from support import wait_until

from app.config import Settings
from app.jobs.worker import serve_forever
from app.sim.cad import render_exploded
from app.sim.products import SB
from app.store import control
from app.store import queries as q
from app.store.db import Database, open_database
from app.store.leases import locked_job

SYMBOLIC = dict.fromkeys(("goal", "entity", "perception", "matching", "action"), "symbolic")
# What the loaded test machine can hold; the bench measures the 200 ms target.
HALT_BOUND_MS = 1000.0
PARK_BOUND_S = 2.0


def settings_for(path, **overrides) -> Settings:
    return Settings(database_url=f"sqlite:///{path}", viser_port=0, heartbeat_seconds=1.0,
                    lease_seconds=5.0, **overrides)


@contextmanager
def worker(settings: Settings) -> Iterator[None]:
    """The service's worker loop on a thread, stopped (its job handed back) at the end."""
    stopping = threading.Event()
    thread = threading.Thread(target=serve_forever, args=(settings, stopping), daemon=True)
    thread.start()
    try:
        yield
    finally:
        stopping.set()
        thread.join(60)


def submit(db: Database, models: dict[str, str] | None = None) -> str:
    job = q.create_job(db, cad_bytes=render_exploded(SB), media_type="image/png",
                       task=SB.task, robot="panda", scene="SB", placement={},
                       models={**SYMBOLIC, **(models or {})})
    return job.id


def events(db: Database, job_id: str, kind: str) -> list:
    return [e for e in q.events_after(db, job_id, 0, 10_000) if e.type == kind]


def status(db: Database, job_id: str) -> str:
    return q.get_job(db, job_id).status


def parked(db: Database, job_id: str) -> dict:
    """Wait for the job to park after its stop; the halt event's data and how long parking took."""
    wait_until(lambda: status(db, job_id) != "running", PARK_BOUND_S * 5, "the job to park")
    job = q.get_job(db, job_id)
    assert (job.status, job.reason) == ("paused", "safety_stop"), (job.status, job.reason,
                                                                    job.error)
    [halt] = events(db, job_id, "job.halted")
    [pause] = [e for e in events(db, job_id, "job.paused") if e.data["reason"] == "safety_stop"]
    return {**halt.data, "park_s": pause.created_at - job.stop_requested_at,
            "cell_state": job.cell_state}


def assert_held_still(db: Database, job_id: str, halt: dict) -> None:
    """Every scene frame recorded after the halt shows the arm where the job parked it."""
    frames = q.scene_frames_after(db, job_id, 0, 100_000)
    after = [f for f in frames if (f.data.get("wall") or 0) >= halt["halted_at"]]
    assert after, "no frame after the halt: the parked pose is always stored"
    parked_pose = np.asarray(halt["cell_state"]["joints"])
    for frame in after:
        assert np.allclose(frame.data["joints"], parked_pose, atol=1e-4), frame.seq


def finishes(db: Database, job_id: str, timeout: float = 120.0) -> None:
    assert control.resume_job(db, job_id).status == "queued"
    wait_until(lambda: status(db, job_id) in ("succeeded", "failed", "cancelled", "paused"),
               timeout, "the resumed job to end")
    job, steps = q.job_with_steps(db, job_id)
    assert job.status == "succeeded", (job.status, job.reason, job.error)
    assert [s.status for s in steps] == ["succeeded", "succeeded"]
    assert job.result["metrics"]["all"] >= 0.9, job.result


@pytest.fixture()
def slow_model():
    server = FakeModelServer("openai", faults=Faults(slow_s=20.0)).start()
    yield server
    server.stop()


def test_a_stop_abandons_a_model_call_in_flight(tmp_path, slow_model):
    settings = settings_for(tmp_path / "a.db", openai_base_url=slow_model.url)
    db = open_database(settings.database_url)
    job_id = submit(db, {"perception": "openai:slow"})
    with worker(settings):
        wait_until(slow_model.chat_requests, 60, "the perception call")
        time.sleep(0.2)
        control.request_stop(db, job_id)
        assert q.get_job(db, job_id).stop_requested  # the API lists requests ["stop"]
        halt = parked(db, job_id)
        assert halt["phase"] == "model:perception" and halt["step"] == 0
        assert halt["latency_ms"] < HALT_BOUND_MS and halt["park_s"] < PARK_BOUND_S, halt
        assert_held_still(db, job_id, halt)
        [abandoned] = [c for c in q.job_trace(db, job_id) if c.module == "perception"]
        assert not abandoned.ok and "safety_stop" in abandoned.validation_errors[0]
        slow_model.faults = Faults()  # answers at once from now on
        finishes(db, job_id)
    # The abandoned call's late answer was dropped: one accepted perception answer per step.
    accepted = [c.step_index for c in q.job_trace(db, job_id) if c.module == "perception"
                and c.ok]
    assert accepted == [0, 1]


def test_a_stop_during_motion_brakes_the_arm_and_resume_carries_on(tmp_path):
    settings = settings_for(tmp_path / "m.db", sim_pace=1.0)
    db = open_database(settings.database_url)
    job_id = submit(db)
    with worker(settings):
        wait_until(lambda: q.job_steps(db, job_id) and q.job_steps(db, job_id)[0].action, 60,
                   "the first action")
        time.sleep(1.5)  # into the pick-and-place, paced at real time
        control.request_stop(db, job_id)
        halt = parked(db, job_id)
        assert halt["phase"] in ("motion", "planning", "ik"), halt
        assert halt["latency_ms"] < HALT_BOUND_MS and halt["park_s"] < PARK_BOUND_S, halt
        assert q.job_steps(db, job_id)[0].status == "stopped"
        assert_held_still(db, job_id, halt)
        time.sleep(0.5)  # parked: nothing more is recorded until the resume
        assert_held_still(db, job_id, halt)
        finishes(db, job_id)


def test_a_job_the_stop_line_parked_first_still_records_when_the_stop_was_pressed(tmp_path):
    db = open_database(settings_for(tmp_path / "l.db").database_url)
    job_id = submit(db)
    with db.write() as s:  # the worker heard the stop line and parked it before the record
        job = locked_job(s, job_id)
        job.status, job.reason = "paused", "safety_stop"
        s.add(job)
    pressed = time.time() - 0.3
    job = control.request_stop(db, job_id, pressed)
    assert job.stop_requested_at == pressed
    assert q.get_job(db, job_id).stop_requested_at == pressed


def test_a_queued_job_parks_at_once_and_a_paused_one_stays(tmp_path):
    settings = settings_for(tmp_path / "q.db")
    db = open_database(settings.database_url)
    job_id = submit(db)  # no worker yet: it stays queued
    job = control.request_stop(db, job_id)
    assert (job.status, job.reason) == ("paused", "safety_stop")
    [halt] = events(db, job_id, "job.halted")
    assert (halt.data["phase"], halt.data["latency_ms"]) == ("queued", 0.0)
    assert control.request_stop(db, job_id).status == "paused"  # stays, no 409
    assert len(events(db, job_id, "job.halted")) == 1  # halted once; the press is noted
    assert events(db, job_id, "job.stop_requested")[-1].data == {"already_halted": True}
    paused = submit(db)  # paused by its user, then stopped: nothing moves, halted at once
    control.request_pause(db, paused)
    control.request_stop(db, paused)
    assert [e.data["phase"] for e in events(db, paused, "job.halted")] == ["paused"]
    with worker(settings):
        time.sleep(0.3)
        assert status(db, job_id) == "paused"  # a stopped job is not claimed
        finishes(db, job_id)
