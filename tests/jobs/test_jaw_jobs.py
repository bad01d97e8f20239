"""Jobs of the Panda with its own hand on the device: the jaws take what fits them (the
battery, across its 7 cm side) and the step of a part they cannot hold ends `no_grasp`, with
every refused candidate and why in its outcome."""

from __future__ import annotations

import threading

from app.bench.inprocess import run_one
from app.jobs.runner import run_job
from app.store import queries as q
from app.store.questions import answer_prompt, list_prompts


def test_the_hand_takes_the_battery_by_its_narrow_side_and_refuses_the_board(store):
    db, settings, registry = store
    # The lid is left out (a person took it off): the step asks, the person says skip.
    run = run_one(db, settings, registry, "DEVICE", {}, robot="panda_hand",
                  scene_options={"missing": ["lid"]}, pipeline={"memory": False})
    assert run["status"] == "paused", (run["reason"], run["error"])
    [prompt] = list_prompts(db, run["id"])
    answer_prompt(db, run["id"], prompt.id, "skip")
    status = run_job(db, settings, registry, q.claim_job(db, "test", 600, 3), "test",
                     threading.Event())
    job, steps = q.job_with_steps(db, run["id"])
    assert status == "failed" and job.reason == "no_grasp", (job.reason, job.error)
    lid, battery, board = steps
    assert lid.status == "skipped" and battery.status == "succeeded"
    outcome = battery.outcome
    assert outcome["tool"] == "parallel_jaw"
    [grip] = outcome["grips"]
    assert grip["source"] == "grasp" and grip["grasp"]["candidate"]["axis"] == "narrow"
    assert 0.065 < grip["grasp"]["width"] < 0.075  # the believed 7 cm side
    assert {c["reason"] for c in outcome["grasps"]["refused"]} == {"too_wide"}
    assert battery.verification[-1]["ok"]
    assert board.status == "failed" and board.reason == "no_grasp"
    assert "too_wide (narrow side: 1" in board.error  # ~11 cm across an 8 cm stroke
    assert board.outcome["grips"] == [] and board.outcome["grasps"]["feasible"] == []


def test_a_lid_the_hand_cannot_hold_fails_its_step_before_the_arm_moves(store):
    db, settings, registry = store
    run = run_one(db, settings, registry, "DEVICE", {}, robot="panda_hand",
                  pipeline={"memory": False})
    assert run["status"] == "failed" and run["reason"] == "no_grasp", run
    assert "cannot take the orange lid: too_wide" in run["error"]
    _, [lid, *_] = q.job_with_steps(db, run["id"])
    assert lid.outcome["sim_time"] == 0.0 and lid.outcome["segments"] == []
