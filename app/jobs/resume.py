"""Picking a job up again: the step it resumes at, and finishing the step a stop caught.

After every step the cell's snapshot is stored with the step's outcome, so a job whose worker
died, or that was paused or stopped, is rebuilt from that snapshot and goes on from here.
"""

from __future__ import annotations

from app.errors import MotionFailed, SafetyStop
from app.jobs.hooks import StoreHooks
from app.sim.cell import SimCell
from app.store import queries as q
from app.store.db import Database
from app.store.tables import Job, Step

# The reason a step finished after a resume carries, so it reads "succeeded: resumed after a
# safety stop" rather than keeping the stop's own reason.
RESUMED = "resumed_after_safety_stop"


def finish_stopped_step(cell: SimCell, hooks: StoreHooks, index: int, policy: str) -> None:
    """After a safety stop the cup still holds the step's part: carry it on to the deposit.

    Stopped again, the job parks again; a failed hand-off follows the step failure policy."""
    result = cell.finish_held()
    if result.stopped:
        raise SafetyStop("stopped by request while carrying the part on")
    outcome = result.record(resumed=True)
    if not result.ok:
        hooks.step_finished(index, "failed", outcome=outcome, reason=result.reason,
                            error=result.message)
        if policy == "fail":
            raise MotionFailed(result.message, reason=result.reason or "motion_failed")
        return
    hooks.step_finished(index, "succeeded", outcome=outcome, reason=RESUMED)


# The motion segment after which a primitive has done its work and only the way home is left:
# the part released over the deposit (pick_and_place) or pushed (drag).
WORK_DONE_SEGMENTS = {"transit", "push"}


def stopped_on_the_way_home(step: Step) -> bool:
    """Whether a safety stop caught the step after its primitive had done its work."""
    outcome = step.outcome or {}
    names = {s.get("name") for s in outcome.get("segments") or []}
    return (step.status == "stopped" and outcome.get("reason") == "safety_stop"
            and bool(names & WORK_DONE_SEGMENTS))


def finish_step_stopped_on_the_way_home(cell: SimCell, hooks: StoreHooks, index: int) -> None:
    """Go home and count the step done, as a part carried on after a stop is: started over,
    it would look for a part that is already in the deposit. Stopped again, it parks again."""
    result = cell.go_home("stopped on the way home; went home on resume")
    hooks.step_finished(index, "succeeded", outcome=result.record(resumed=True), reason=RESUMED)


def resume_at(db: Database, job: Job, cell: SimCell, hooks: StoreHooks, policy: str) -> int:
    """The first step the loop runs; a step a safety stop caught is finished first.

    Holding a part, the arm carries it on; stopped after the step's work, it goes home and the
    step counts as done; stopped before the grip, it goes home and the step starts over."""
    steps = q.job_steps(db, job.id)
    start = next((s.index for s in steps if s.status not in ("succeeded", "skipped")),
                 len(steps))
    # A resumed job's frames and halts belong to the step it resumes.
    hooks.step = hooks.heartbeat.step = start if start < len(steps) else None
    if cell.holding() and start < len(steps):
        finish_stopped_step(cell, hooks, start, policy)
        return start + 1
    if start < len(steps) and stopped_on_the_way_home(steps[start]):
        finish_step_stopped_on_the_way_home(cell, hooks, start)
        return start + 1
    if cell.return_home():
        q.add_job_event(db, job.id, "arm.returned_home", {"step": start})
    return start

