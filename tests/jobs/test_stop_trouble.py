"""The safety stop does not wait on the store: a real service (one worker, the cell at real
time) is stopped mid-motion while another process holds SQLite's write lock, while the store's
file system is full (a tmpfs; needs root) and while 400 idle event streams are open. The arm
halts within the bound at once; the store records the stop and the job parks when the trouble
ends; a submission made meanwhile waits and is kept. `actflex bench stop-trouble` measures the
same with a 10 s lock and more stops."""

from __future__ import annotations

import time

import pytest

from app.bench.stop_trouble import IdleStreams, TroubleRun, TroubleSpec, tmpfs

HALT_BOUND_MS = 500.0  # what a loaded two-core test machine holds; the bench shows ~20 ms
ANSWER_BOUND_MS = 1000.0
LOCK_S = 3.0


def stopped_once(condition: str, folder) -> dict:
    spec = TroubleSpec(conditions=(condition,), stops=1, lock_s=LOCK_S, streams=400)
    [row] = TroubleRun(spec, condition, folder).run()
    assert row["halt_ms"] is not None and row["halt_ms"] < HALT_BOUND_MS, row
    assert row["phase"] in ("motion", "planning", "ik"), row
    assert row["answer_ms"] < ANSWER_BOUND_MS, row
    assert row["held_still"] is True, row
    assert row["submit_status"] == 202, row  # it waited for the store, nothing was lost
    return row


def test_a_stop_while_another_process_holds_the_write_lock(tmp_path):
    row = stopped_once("locked", tmp_path / "locked")
    assert row["answer_status"] == 202  # the arm has it; the store's record waits for the lock
    assert row["parked_s"] >= LOCK_S - 1.0  # parked once the lock was let go
    assert row["submit_s"] >= LOCK_S - 1.0


def test_a_stop_while_the_disk_is_full(tmp_path):
    with tmpfs(tmp_path / "full") as mounted:
        if not mounted:
            pytest.skip("mounting a tmpfs needs root")
        row = stopped_once("disk_full", tmp_path / "full")
    assert row["answer_status"] == 202 and row["parked_s"] >= LOCK_S - 1.0, row


def test_a_stop_with_400_idle_event_streams_open(tmp_path):
    row = stopped_once("streams", tmp_path / "streams")
    # The record usually lands within the answer's 150 ms wait (200); on a loaded two-core
    # machine it once took 191 ms (202). Either way the streams must not hold the record up
    # the way a lock does: the job parks well before the locked test's LOCK_S.
    assert row["answer_status"] in (200, 202) and row["parked_s"] < LOCK_S - 1.0, row
    assert row["health_median_ms"] < 200.0, row


def test_streams_past_the_cap_are_refused_with_retry_after(server_factory, sb_drawing):
    server = server_factory(ACTFLEX_WORKERS="0", ACTFLEX_MAX_EVENT_STREAMS="3")
    with server.client() as c:
        job_id = c.post("/api/jobs", data={"task": "Disassemble the battery pack"},
                        files={"cad_image": ("sb.png", sb_drawing, "image/png")}).json()["id"]
        streams = IdleStreams(server.url, job_id, 3)
        streams.start()
        try:
            assert streams.ready.wait(30), streams.open
            refused = c.get(f"/api/jobs/{job_id}/events")
            assert refused.status_code == 503, refused.text
            assert refused.json()["reason"] == "busy" and refused.headers["retry-after"] == "5"
            assert c.post(f"/api/jobs/{job_id}/stop").status_code == 200  # never capped
        finally:
            streams.close()
        for _ in range(50):  # the server drops a closed stream as soon as it sees it close
            with c.stream("GET", f"/api/jobs/{job_id}/events") as again:
                if again.status_code == 200:
                    break
            time.sleep(0.2)
        assert again.status_code == 200  # a slot is free again
