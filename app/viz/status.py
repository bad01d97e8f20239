"""The words of a tab of the 3D view: its title and the status line's account of what the shown
frame is (live, held, a replay), from the job, the robot and the playback state."""

from __future__ import annotations

import time

from app.store.outcome import job_outcome
from app.store.tables import TERMINAL_STATES, Job, Step
from app.viz.kinematics import RobotModel
from app.viz.timeline import Frame

STILL_S = 1.0  # a newest frame older than this: the worker is not moving anything


def short(job_id: str) -> str:
    """The first 8 characters of a job id: what the monitor shows too."""
    return job_id[:8]


def title(job: Job | None, robot: str | None, steps: list[Step]) -> str:
    """The tab's heading: the job and how it stands, a robot at home, or nothing selected."""
    if job is None and robot is not None:
        return f"**Robot `{robot}`** at home in its cell (no job)"
    if job is None:
        return "**ACT-FLEX** 3D view: no job selected"
    status = job_outcome(job.status, steps, (job.result or {}).get("left_in_place"))["label"]
    why = f" ({job.reason})" if job.reason and job.reason != job.status else ""
    return f"**Job `{short(job.id)}`**: {job.scene} on {job.robot}, **{status}**{why}"


def idle_status(job: Job | None, robot: str | None, model: RobotModel | None) -> str:
    """The status line before any frame: a job's first frames, a robot at home, or none."""
    if job is not None:
        return "waiting for scene frames"
    if robot is not None and model is not None:
        home = ", ".join(f"{v:.2f}" for v in model.template.home)
        return f"the arm at its home joints ({home} rad); pick a job to replay one"
    return "no job selected"


def mode(job: Job | None, playing: bool, following: bool, frame: Frame, behind_s: float) -> str:
    """What the shown frame is: live (and how far behind the worker), held, or a replay."""
    status = job.status if job is not None else ""
    if status in TERMINAL_STATES:
        return f"replay ({status})" if playing else f"job {status}"
    if status == "paused":
        why = f", {job.reason}" if job is not None and job.reason else ""
        return f"job paused{why}: the arm holds still"
    if following:
        if status == "queued":
            return "live · queued"
        if not frame.wall:
            return "live"
        age = max(0.0, time.time() - frame.wall)
        # The worker records frames only while something moves: an old newest frame
        # means the arm is still (perceiving, planning), not that the view fell behind.
        if age > STILL_S:
            return f"live · no motion for {age:.0f} s"
        return f"live · {age:.1f} s behind the worker"
    return f"{behind_s:.1f} s behind live · Play catches up"
