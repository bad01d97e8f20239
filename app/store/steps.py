"""The plan and its steps as the job's worker writes them (fenced by its lease): the decoded
plan, steps reordered or added from the camera, one step's fields and its end."""

from __future__ import annotations

import time
from typing import Any

from sqlmodel import select

from app.store.engines import Database
from app.store.event_log import add_event
from app.store.leases import owned_job
from app.store.retry import make_restart_safe
from app.store.tables import Step


def record_plan(db: Database, job_id: str, owner: str, plan: dict, steps: list[str]) -> None:
    """Store the decoded plan and create one pending step row per step."""
    with db.write() as s:
        job = owned_job(s, job_id, owner)
        job.plan, job.steps_planned, job.updated_at = plan, len(steps), time.time()
        s.add(job)
        for i, text in enumerate(steps):
            s.add(Step(job_id=job_id, index=i, text=text))
        add_event(s, job_id, "plan.decoded", {"steps": steps, "components": plan["components"]})


def reorder_steps(db: Database, job_id: str, owner: str, steps: list[str], start: int,
                  why: str = "rehearsal") -> None:
    """The plan's steps in a new order from `start` on (a rehearsal moved one ahead, or
    memory's order): the plan and those step rows take the new texts, with a
    `plan.reordered` event saying why."""
    with db.write() as s:
        job = owned_job(s, job_id, owner)
        job.plan = {**(job.plan or {}), "disassembly_steps": list(steps)}
        job.updated_at = time.time()
        s.add(job)
        rows = s.exec(select(Step).where(Step.job_id == job_id, Step.index >= start)).all()
        for row in rows:
            row.text = steps[row.index]
            s.add(row)
        add_event(s, job_id, "plan.reordered", {"from_step": start, "steps": list(steps),
                                                "why": why})


def amend_steps(db: Database, job_id: str, owner: str, steps: list[str], start: int,
                record: dict[str, Any]) -> None:
    """Steps added from the camera (app/pipeline/reconcile.py): the plan and the step rows
    from `start` on take the amended texts, new rows are made for the added length, and a
    `plan.amended` event says what was seen and why; the plan keeps `added_from_camera`."""
    with db.write() as s:
        job = owned_job(s, job_id, owner)
        job.plan = {**(job.plan or {}), "disassembly_steps": list(steps),
                    "added_from_camera": record.get("added_from_camera", [])}
        job.steps_planned, job.updated_at = len(steps), time.time()
        s.add(job)
        rows = {r.index: r for r in s.exec(select(Step).where(Step.job_id == job_id,
                                                               Step.index >= start))}
        for index in range(start, len(steps)):
            row = rows.get(index) or Step(job_id=job_id, index=index, text=steps[index])
            row.text = steps[index]
            s.add(row)
        add_event(s, job_id, "plan.amended", {"from_step": start, "steps": list(steps),
                                              **record})


def update_plan(db: Database, job_id: str, owner: str, fields: dict[str, Any]) -> None:
    """Merge `fields` into the job's stored plan (a person's answer about a region)."""
    with db.write() as s:
        job = owned_job(s, job_id, owner)
        job.plan, job.updated_at = {**(job.plan or {}), **fields}, time.time()
        s.add(job)


def update_step(db: Database, job_id: str, owner: str, index: int, *,
                event: tuple[str, dict] | None = None, **fields: Any) -> None:
    """Set fields of one step (and append an event) in one transaction."""
    with db.write() as s:
        owned_job(s, job_id, owner)
        step = s.exec(select(Step).where(Step.job_id == job_id, Step.index == index)).one()
        for key, value in fields.items():
            setattr(step, key, value)
        s.add(step)
        if event:
            add_event(s, job_id, event[0], {"step": index, **event[1]})


def finish_step(db: Database, job_id: str, owner: str, index: int, *, status: str,
                cell_state: dict, sim_time: float, event_data: dict, **fields: Any) -> None:
    """Close a step, save the cell snapshot resumption needs, and count progress, atomically."""
    now = time.time()
    with db.write() as s:
        job = owned_job(s, job_id, owner)
        step = s.exec(select(Step).where(Step.job_id == job_id, Step.index == index)).one()
        step.status, step.finished_at = status, now
        for key, value in fields.items():
            setattr(step, key, value)
        s.add(step)
        job.cell_state, job.sim_time, job.updated_at = cell_state, sim_time, now
        job.steps_done = index + 1
        s.add(job)
        add_event(s, job_id, f"step.{status}", {"step": index, **event_data})


make_restart_safe(globals())  # a PostgreSQL restart costs a retry, not an error
