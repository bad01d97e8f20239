"""Helpers for tests that drive the API."""

from __future__ import annotations

import time

import httpx
import pybullet as p

from app.bench.serve import poll_until
from app.jobs.telemetry import CHECKS


def wait_for_job(client: httpx.Client, job_id: str, timeout: float = 120,
                 states: tuple[str, ...] = ("succeeded", "failed", "cancelled")) -> dict:
    """Poll the job until it reaches one of `states`."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = client.get(f"/api/jobs/{job_id}").json()
        if job["status"] in states:
            return job
        time.sleep(0.2)
    raise AssertionError(f"job {job_id} still {job['status']} after {timeout} s")


def wait_until(condition, timeout: float = 60.0, what: str = "condition"):
    """Poll `condition` until it returns something true (returned), or fail after `timeout`."""
    try:
        return poll_until(condition, timeout, what)
    except TimeoutError as exc:
        raise AssertionError(str(exc)) from None


def model_calls(trace: list[dict]) -> list[dict]:
    """A trace's model calls, without the rows of checks that ask no model (the plan against
    the camera, module reconcile, and against the drawing, module goal_check)."""
    return [t for t in trace if t["module"] not in CHECKS]


def on_part(cid: int, body: int) -> int:
    """How many constraints hold `body` (the gear between the fingers holds none)."""
    infos = [p.getConstraintInfo(p.getConstraintUniqueId(k, physicsClientId=cid),
                                 physicsClientId=cid) for k in range(p.getNumConstraints(
                                     physicsClientId=cid))]
    return sum(body in (info[0], info[2]) for info in infos)
