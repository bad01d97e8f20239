"""The safety stop on a PostgreSQL store reaches a worker on another machine without the
store: the API's StopDesk raises the flag in its own folder and sends NOTIFY actflex_stop; the
worker (its own stop folder, as on another host) relays it to its flag and halts, while
another connection holds the job's row locked. Real server (the suite's cluster), the worker
loop on a thread, pybullet DIRECT, SB at real time."""

from __future__ import annotations

import asyncio
import threading
import time

import psycopg

from app.api.stopping import StopDesk
from app.config import Settings
from app.jobs.worker import serve_forever
from app.sim.cad import render_exploded
from app.sim.products import SB
from app.store import queries as q
from app.store.db import libpq_dsn, open_database
from app.store.stop_line import StopLine

HALT_BOUND_MS = 1000.0  # a loaded test machine; the bench measures the 200 ms target
SYMBOLIC = dict.fromkeys(("goal", "entity", "perception", "matching", "action"), "symbolic")


def test_a_stop_reaches_a_remote_worker_through_notify_with_the_row_locked(pg_url, tmp_path):
    settings = Settings(database_url=pg_url, viser_port=0, sim_pace=1.0, heartbeat_seconds=1.0,
                        lease_seconds=30.0, stop_dir=str(tmp_path / "worker-host"))
    db = open_database(pg_url)
    job = q.create_job(db, cad_bytes=render_exploded(SB), media_type="image/png", task=SB.task,
                       robot="panda", scene="SB", placement={}, models=SYMBOLIC)
    stopping = threading.Event()
    worker = threading.Thread(target=serve_forever, args=(settings, stopping), daemon=True)
    worker.start()
    try:
        deadline = time.monotonic() + 120
        while not (q.job_steps(db, job.id) and q.job_steps(db, job.id)[0].action):
            assert time.monotonic() < deadline, "the job never reached its first action"
            time.sleep(0.05)
        time.sleep(1.5)  # moving
        desk = StopDesk(db, StopLine(tmp_path / "api-host"))  # the API's machine
        with psycopg.connect(libpq_dsn(pg_url)) as locker:  # the row stays locked 3 s
            locker.execute("SELECT id FROM job WHERE id = %s FOR UPDATE", (job.id,))
            started = time.monotonic()
            stopped, recorded = asyncio.run(desk.stop(job.id))
            answered_s = time.monotonic() - started
            time.sleep(3.0)
            locker.rollback()
        assert answered_s < 1.0 and not recorded  # the flag is up; the record waits the lock
        while q.get_job(db, job.id).status == "running":
            assert time.monotonic() < deadline + 60
            time.sleep(0.05)
        halted = [e.data for e in q.events_after(db, job.id, 0, 10_000) if e.type == "job.halted"]
        assert halted and halted[0]["latency_ms"] < HALT_BOUND_MS, halted
        assert halted[0]["phase"] in ("motion", "planning", "ik"), halted
        assert q.get_job(db, job.id).reason == "safety_stop"
        desk.close()
    finally:
        stopping.set()
        worker.join(60)
        db.dispose()
