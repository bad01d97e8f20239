"""One account of a job on every surface: the simulated clock runs on while a step moves and
is the scene frames' own, attempts count claims, a cancelled step is `cancelled` (not failed,
not "not run", not remembered), a resumed step says so, and the result ties each scored part
to the step that moved it. Real SQLite file, the worker loop on a thread, pybullet DIRECT."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

from support import wait_until

from app.api.schemas import JobPublic
from app.config import Settings
from app.jobs.worker import serve_forever
from app.sim.cad import render_exploded
from app.sim.products import SB
from app.store import control
from app.store import memory as experiences
from app.store import queries as q
from app.store.db import Database, open_database

SYMBOLIC = dict.fromkeys(("goal", "entity", "perception", "matching", "action"), "symbolic")


@contextmanager
def paced_worker(path) -> Iterator[Database]:
    """A worker whose cell runs in real time (so a step can be caught moving) on a thread."""
    settings = Settings(database_url=f"sqlite:///{path}", viser_port=0, heartbeat_seconds=1.0,
                        lease_seconds=5.0, sim_pace=1.0)
    db = open_database(settings.database_url)
    stopping = threading.Event()
    thread = threading.Thread(target=serve_forever, args=(settings, stopping), daemon=True)
    thread.start()
    try:
        yield db
    finally:
        stopping.set()
        thread.join(60)


def submit(db: Database) -> str:
    return q.create_job(db, cad_bytes=render_exploded(SB), media_type="image/png",
                        task=SB.task, robot="panda", scene="SB", placement={},
                        models=SYMBOLIC).id


def public(db: Database, job_id: str) -> JobPublic:
    return JobPublic.of(*q.job_with_steps(db, job_id))


def newest_frame_time(db: Database, job_id: str) -> float:
    return q.scene_frames_after(db, job_id, 0, 100_000)[-1].sim_time


def stopped_mid_motion(db: Database, job_id: str) -> JobPublic:
    """Watch step 1 move (the clock and progress live), stop it, wait for it to park."""
    wait_until(lambda: (public(db, job_id).steps or [None])[0] is not None
               and public(db, job_id).steps[0].action, timeout=90, what="the first action")
    time.sleep(1.0)  # into the motion, paced at real time
    moving = public(db, job_id)
    assert moving.steps[0].status == "running"
    assert moving.sim_time > 0.3, "the clock stood still while the step moved"
    # The job's clock is a stored frame's (frames may have arrived since it was read).
    times = [f.sim_time for f in q.scene_frames_after(db, job_id, 0, 100_000)]
    assert moving.sim_time in times and moving.sim_time <= times[-1]
    assert 0 < moving.progress < 0.5, moving.progress  # the step under way counts, not done
    control.request_stop(db, job_id)
    wait_until(lambda: q.get_job(db, job_id).status == "paused", what="the job to park")
    return public(db, job_id)


def test_a_stopped_then_cancelled_step_is_cancelled_and_not_remembered(tmp_path):
    with paced_worker(tmp_path / "c.db") as db:
        job_id = submit(db)
        parked = stopped_mid_motion(db, job_id)
        assert parked.attempts == 1, "a pause must not take the claim back"
        assert parked.sim_time == newest_frame_time(db, job_id)
        control.request_cancel(db, job_id)
        job = public(db, job_id)
    assert job.status == "cancelled"
    assert [s.status for s in job.steps] == ["cancelled", "not_run"]
    assert [x["step"] for x in job.outcome["cancelled"]] == [0]
    assert [x["step"] for x in job.outcome["not_run"]] == [1]
    assert job.attempts == 1
    assert not [e for e in experiences.list_experiences(db) if e.job_id == job_id]


def test_a_resumed_job_keeps_one_clock_and_names_the_steps_that_moved_each_part(tmp_path):
    with paced_worker(tmp_path / "r.db") as db:
        job_id = submit(db)
        stopped_mid_motion(db, job_id)
        control.resume_job(db, job_id)
        wait_until(lambda: q.get_job(db, job_id).status in ("succeeded", "failed"),
                   timeout=90, what="the resumed job to end")
        job = public(db, job_id)
    assert job.status == "succeeded", (job.reason, job.error)
    assert job.attempts == 2
    first = job.steps[0]
    # Carried on with the part on the cup, or started over: either way no stop's reason stays.
    assert first.status == "succeeded" and first.reason in (None, "resumed_after_safety_stop")
    times = [f.sim_time for f in q.scene_frames_after(db, job_id, 0, 100_000)]
    assert times == sorted(times), "the clock went back after the resume"
    assert job.sim_time == times[-1]
    assert job.result.moved_by == {"lid": 0, "cell": 1}
