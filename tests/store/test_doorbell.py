"""The doorbell: a job queued on this machine wakes an idle worker at once, not at its next
look at the queue; a worker that is gone leaves no socket that stops a ring."""

from __future__ import annotations

import threading
import time

from app.config import Settings
from app.jobs.worker import serve_forever
from app.sim.cad import render_exploded
from app.sim.products import SB
from app.store import doorbell
from app.store import queries as q
from app.store.db import open_database


def test_a_ring_wakes_a_waiting_bell_and_a_dead_ones_socket_is_cleared(tmp_path):
    folder = tmp_path / "wake"
    bell = doorbell.Doorbell(folder)
    gone = doorbell.Doorbell(folder)
    gone.sock.close()  # its worker died: the socket file stays, nobody reads it
    woke: list[float] = []
    waiter = threading.Thread(target=lambda: woke.append(time.monotonic()) if bell.wait(5.0)
                              else None)
    waiter.start()
    time.sleep(0.2)
    rung_at = time.monotonic()
    assert doorbell.ring(folder) == 1
    waiter.join(6)
    assert woke and woke[0] - rung_at < 0.1
    assert not gone.path.exists()
    assert not bell.wait(0.05)  # the ring was taken: no second wake from it
    bell.close()
    assert not bell.path.exists()


def test_an_idle_worker_claims_a_submitted_job_long_before_its_next_look(tmp_path):
    url = f"sqlite:///{tmp_path / 'd.db'}"
    settings = Settings(database_url=url, viser_port=0, poll_seconds=30.0)
    db = open_database(url)
    stopping = threading.Event()
    worker = threading.Thread(target=serve_forever, args=(settings, stopping, 1), daemon=True)
    worker.start()
    try:
        deadline = time.monotonic() + 30
        while not list(db.doorbell.glob("w-*")) and time.monotonic() < deadline:
            time.sleep(0.05)  # the worker's first look found nothing: it waits on its bell
        time.sleep(0.3)
        job = q.create_job(db, cad_bytes=render_exploded(SB), media_type="image/png",
                           task=SB.task, robot="panda", scene="SB", placement={},
                           models={"goal": "symbolic"})
        queued = time.time()
        while q.get_job(db, job.id).status == "queued" and time.time() - queued < 10:
            time.sleep(0.01)
        claimed = q.get_job(db, job.id).started_at
        assert claimed is not None and claimed - queued < 1.0, claimed - queued
    finally:
        stopping.set()
        worker.join(60)
        db.dispose()
