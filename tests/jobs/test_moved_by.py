"""The result's moved_by: each scored part tied to the step during which the scene frames first
show it moved, FB's four numbered cells each to their own step, a part a person put back
counted from where it first showed. Frames written straight into a real SQLite store."""

from __future__ import annotations

from app.jobs.results import moved_by
from app.store import queries as q
from app.store.db import open_database

OWNER = "worker-test"


def frame(t: float, parts: dict[str, tuple[float, float, float]]) -> dict:
    return {"t": t, "joints": [0.0], "parts": {pid: {"pos": list(pos), "quat": [0, 0, 0, 1]}
                                                for pid, pos in parts.items()}}


def test_each_cell_names_the_step_that_took_it_and_a_put_back_part_counts_from_there(tmp_path):
    db = open_database(f"sqlite:///{tmp_path / 'm.db'}")
    job = q.create_job(db, cad_bytes=b"x", media_type="image/png", task="t", robot="panda",
                       scene="FB", placement={}, models={})
    assert q.claim_job(db, OWNER, 30, 3).id == job.id
    home = {"lid": (0, 0, 0.1), "cell_1": (0.1, 0, 0), "cell_2": (0.2, 0, 0),
            "cell_3": (0.3, 0, 0), "cell_4": (0.4, 0, 0)}
    deposit = (0.0, 0.6, 0.4)
    # The cells come out in the order 3, 1, 4, 2 (steps 1..4 after the lid at step 0); cell_4
    # was left out and a person put it back during step 3, where it then lay until taken.
    order = {1: "cell_3", 2: "cell_1", 3: "cell_4", 4: "cell_2"}
    now = {k: v for k, v in home.items() if k != "cell_4"}
    q.add_scene_frames(db, job.id, OWNER, None, [frame(0.0, now)])
    now["lid"] = deposit
    q.add_scene_frames(db, job.id, OWNER, 0, [frame(1.0, now)])
    for step, part in order.items():
        if part == "cell_4":
            now["cell_4"] = (0.45, 0.02, 0)  # put back near, not exactly at, where it belongs
            q.add_scene_frames(db, job.id, OWNER, step, [frame(1.0 + step, now)])
        now[part] = deposit
        q.add_scene_frames(db, job.id, OWNER, step, [frame(1.5 + step, now)])
    assert moved_by(db, job.id) == {"lid": 0, "cell_3": 1, "cell_1": 2, "cell_4": 3, "cell_2": 4}
    db.dispose()


def test_a_part_no_step_moved_is_not_listed(tmp_path):
    db = open_database(f"sqlite:///{tmp_path / 'n.db'}")
    job = q.create_job(db, cad_bytes=b"x", media_type="image/png", task="t", robot="panda",
                       scene="SB", placement={}, models={})
    q.claim_job(db, OWNER, 30, 3)
    still = {"lid": (0, 0, 0.1), "cell": (0, 0, 0.05)}
    q.add_scene_frames(db, job.id, OWNER, 0, [frame(0.0, still), frame(1.0, {
        "lid": (0, 0.02, 0.1), "cell": (0, 0, 0.05)})])  # 2 cm: jostled, not moved
    assert moved_by(db, job.id) == {}
    db.dispose()
