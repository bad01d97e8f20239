"""Runs one claimed job: builds the cell, wires the loop to the store, scores, finishes.

Resumption: after every step the cell's snapshot is stored with the step's outcome, so a job
whose worker died is rebuilt from that snapshot and continues at its first unfinished step.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from app.config import Settings
from app.errors import ActFlexError, Cancelled, MotionFailed, PartMissing, SafetyStop
from app.jobs.intake import find_product
from app.llm.base import ImageInput
from app.llm.recorder import ModuleCaller
from app.llm.registry import Registry
from app.pipeline import loop
from app.pipeline.knowledge import Reference, Retriever
from app.pipeline.schemas import Plan
from app.sim.cell import SimCell
from app.sim.robot import load_template
from app.sim.scoring import perception_error
from app.store import knowledge as kb
from app.store import prompts
from app.store import queries as q
from app.store.db import Database
from app.store.outcome import task_warnings
from app.store.tables import Job, Step

log = logging.getLogger(__name__)


class PauseRequested(Exception):
    """A user asked to pause the job; it parks at the next step boundary."""


class WorkerStopping(Exception):
    """The worker was asked to shut down; the job goes back to the queue at a step boundary."""


class Heartbeat(threading.Thread):
    """Renews the job's lease in the background and notices requests or a lost lease.

    The stop flag is read every `STOP_POLL_S`, the other requests every `POLL_S` (snapshot
    reads); the lease is renewed (a write) only every heartbeat. A safety stop is the halt:
    the moment this thread sees it, it sets `halt`, after which nothing commands the arm (the
    control loop brakes at its next tick; IK, planning, model calls and the loop give up), and
    records `job.halted` with the latency from the request and what the job was doing
    (`phase`, kept up to date by the cell and the module caller).
    """

    STOP_POLL_S = 0.02
    POLL_S = 0.1

    def __init__(self, db: Database, job_id: str, owner: str, settings: Settings):
        super().__init__(name=f"heartbeat-{job_id[:8]}", daemon=True)
        self.db, self.job_id, self.owner, self.settings = db, job_id, owner, settings
        self.cancel_requested = False
        self.pause_requested = False
        self.lease_lost = False
        self.halt = threading.Event()  # safety stop, shared with the cell and the caller
        self.halt_recorded = threading.Event()  # the job.halted event is in the store
        self.phase = "setup"  # what the job is doing: model:<module>, ik, planning, ...
        self.step: int | None = None
        self._stop_event = threading.Event()

    def set_phase(self, phase: str) -> None:
        """What the job is doing now (for the record of a halt)."""
        self.phase = phase

    def run(self) -> None:
        next_renewal = time.monotonic() + self.settings.heartbeat_seconds
        next_poll = time.monotonic()
        while not self._stop_event.wait(self.STOP_POLL_S):
            try:
                if not self.halt.is_set() and prompts.stop_requested(self.db, self.job_id):
                    self._halt()
                now = time.monotonic()
                if now >= next_renewal:
                    requests = q.renew_lease(self.db, self.job_id, self.owner,
                                             self.settings.lease_seconds)
                    next_renewal = time.monotonic() + self.settings.heartbeat_seconds
                elif now >= next_poll:
                    requests = q.job_requests(self.db, self.job_id)
                else:
                    continue
                next_poll = now + self.POLL_S
                self.cancel_requested, self.pause_requested = requests.cancel, requests.pause
                if requests.stop and not self.halt.is_set():
                    self._halt()
            except q.LeaseLost:
                self.lease_lost = True
                return
            except Exception:  # a busy database must not kill the heartbeat; retry next beat
                log.exception("lease renewal failed for %s", self.job_id)

    def _halt(self) -> None:
        """Halt now, then record it: the store's write lock may keep the record waiting."""
        seen, phase = time.time(), self.phase
        self.halt.set()
        try:
            latency = prompts.record_halt(self.db, self.job_id, seen, phase, self.step)
            log.info("job %s halted %s ms after the stop request, during %s", self.job_id,
                     latency, phase)
        finally:
            self.halt_recorded.set()

    def stop(self) -> None:
        self._stop_event.set()


@dataclass
class StoreHooks:
    """The loop's hooks: every report becomes rows and events in the store."""

    db: Database
    job_id: str
    owner: str
    cell: SimCell
    heartbeat: Heartbeat
    stopping: threading.Event
    sim_time: float = 0.0
    scene_options: dict[str, Any] | None = None
    task: str = ""
    step: int | None = None  # the step running now (None before the first)
    _step_fields: dict[str, Any] = field(default_factory=dict)
    _knocked: bool = False  # the knock_off test hook fires once per run

    def plan_decoded(self, plan: Plan) -> None:
        record = plan.model_dump(mode="json")
        # A task that names nothing the plan or the product shows still runs (the drawing
        # decides the steps), but the plan says so; Plan ignores the extra key on resume.
        record["warnings"] = task_warnings(self.task, _vocabulary(plan, self.cell))
        q.record_plan(self.db, self.job_id, self.owner, record, plan.disassembly_steps)
        for warning in record["warnings"]:
            q.add_job_event(self.db, self.job_id, "plan.warning", {"warning": warning})

    def store_frames(self, step_index: int | None) -> None:
        """Move the cell's recorded scene frames into the store (one batch, for the 3D view)."""
        frames = self.cell.drain_scene_frames()
        if frames:
            q.add_scene_frames(self.db, self.job_id, self.owner, step_index, frames)

    def flush_frames(self) -> None:
        """Store the frames recorded so far mid-motion (the cell calls this every ~0.25 s)."""
        try:
            self.store_frames(self.step)
        except q.LeaseLost:
            pass  # the heartbeat has seen it too; check_cancel ends the job at the next step

    def step_started(self, index: int, text: str) -> None:
        self.store_frames(index)
        self.step = self.heartbeat.step = index
        q.update_step(self.db, self.job_id, self.owner, index, status="running",
                      started_at=time.time(), reason=None, error=None,
                      event=("step.started", {"text": text}))

    def step_progress(self, index: int, event: str, **fields: Any) -> None:
        if event == "stopped" and self.heartbeat.halt.is_set():
            self.heartbeat.halt_recorded.wait(1.0)  # the log reads job.halted first
        self.store_frames(index)
        if event == "entity":
            self._step_fields["entity"] = fields.get("entity") or {}
        knock = (self.scene_options or {}).get("knock_off")
        if event == "action" and knock and knock["step"] == index and not self._knocked:
            self._knocked = True
            self.cell.knock_off(knock["after_s"])
        if event == "keypoint" and fields.get("point_3d") is not None:
            fields["keypoint"] = {**(fields.get("keypoint") or {}),
                                  **self._perception_record(fields["point_3d"])}
        q.update_step(self.db, self.job_id, self.owner, index,
                      event=(f"step.{event}", fields), **fields)

    def _perception_record(self, point_base: list[float]) -> dict[str, Any]:
        """The perceived point in the world frame and its error against ground truth (mm).

        Ground truth is read here only to score perception; nothing flows back to the loop."""
        world = self.cell.template.to_world(point_base)
        colour = (self._step_fields.get("entity") or {}).get("color")
        record = perception_error(self.cell, tuple(world), colour)
        return {"point_world": [round(float(c), 4) for c in world], **record}

    def _apply_disturbance(self, index: int) -> None:
        """Move the product between steps as scene_options.disturb asks (a bumped product)."""
        disturb = (self.scene_options or {}).get("disturb")
        if disturb and int(disturb.get("after_step", -1)) == index:
            self.cell.disturb(float(disturb.get("dx", 0.0)), float(disturb.get("dy", 0.0)))

    def step_finished(self, index: int, status: str, **fields: Any) -> None:
        if status == "succeeded":
            self._apply_disturbance(index)
        outcome = fields.get("outcome") or {}
        self.sim_time += outcome.get("sim_time", 0.0)
        summary = {k: fields[k] for k in ("reason", "error") if k in fields}
        if outcome:
            summary["sim_time"] = outcome.get("sim_time")
        self.store_frames(index)
        q.finish_step(self.db, self.job_id, self.owner, index, status=status,
                      cell_state=self.cell.snapshot(), sim_time=self.sim_time,
                      event_data=summary, **fields)

    def save_image(self, png: bytes) -> str:
        return q.save_blob(self.db, png, "image/png")

    def check_halt(self) -> None:
        if self.heartbeat.halt.is_set():
            raise SafetyStop("stopped by request")

    def check_cancel(self) -> None:
        self.check_halt()  # a safety stop comes before any other request
        if self.heartbeat.lease_lost:
            raise q.LeaseLost(self.job_id)
        if self.heartbeat.cancel_requested:
            raise Cancelled("cancelled by request")
        if self.heartbeat.pause_requested:
            raise PauseRequested()
        if self.stopping.is_set():
            raise WorkerStopping()


def _vocabulary(plan: Plan, cell: SimCell) -> list[str]:
    """The words a task may use for what this job works on: the plan's and the product's."""
    product = cell.product
    return [*plan.components, *plan.colors, *plan.disassembly_steps, product.title,
            product.task, *(f"{p.name} {p.type}" for p in product.parts)]


def _not_applicable(cell: SimCell, scores: dict[str, Any]) -> dict[str, str]:
    """Metrics that average over no part (shown as n/a, not as a score of 0), and why."""
    scored = set(scores.get("r") or {})
    cells = [p.id for p in cell.product.parts if p.type == "cell"]
    if not cells:
        return {"cells": "the product has no cells"}
    if not scored & set(cells):
        return {"cells": "every cell was left out of the work cell"}
    return {}


def missing_question(part: dict, kind: str = "missing_part") -> str:
    """The question a missing (or lost) part raises, in plain words."""
    what = " ".join(w for w in ("the", part.get("color"), part.get("name")) if w)
    problem = (f"I cannot see {what} in the work cell." if kind == "missing_part" else
               f"I tried twice, but {what} did not end up in the deposit.")
    return (f"{problem} Please put it in its place and answer 'placed' so I look again, "
            "'skip' to go on without this step, or 'abort' to stop the job.")


def _still(db: Database, job_id: str, step: int) -> str:
    """'Still missing' when a person answered 'placed' for this step and the part is not
    there: the same question again would read as if the answer was lost."""
    placed = sum(1 for p in prompts.list_prompts(db, job_id)
                 if p.step_index == step and (p.answer or {}).get("choice") == "placed")
    if not placed:
        return ""
    times = "once" if placed == 1 else f"{placed} times"
    return f"Still missing: you answered 'placed' {times}, but I still cannot find it. "


def _waiting_step(db: Database, job_id: str) -> int:
    """The step the loop stopped at (the one marked waiting)."""
    return next(s.index for s in q.job_steps(db, job_id) if s.status == "waiting")


def apply_answer(db: Database, job: Job, owner: str, cell: SimCell, hooks: StoreHooks) -> None:
    """Act on a person's answer that resumed this job: skip the step, or (in the simulated
    cell, when asked to) put the missing part back as the person would have."""
    prompt = prompts.take_answer(db, job.id, owner)
    if prompt is None or prompt.answer is None:
        return
    if prompt.answer["choice"] == "skip":
        hooks.step_finished(prompt.step_index, "skipped", reason="skipped_by_human",
                            error=f"skipped on answer to prompt {prompt.id}")
    elif prompt.answer["choice"] == "placed" and prompt.answer.get("simulate"):
        part = prompt.part or {}
        placed = cell.place_missing([k for k in (part.get("name"), part.get("type")) if k])
        q.add_job_event(db, job.id, "scene.part_placed", {"prompt_id": prompt.id,
                                                          "parts": placed})


def finish_stopped_step(cell: SimCell, hooks: StoreHooks, index: int, policy: str) -> None:
    """After a safety stop the cup still holds the step's part: carry it on to the deposit.

    Stopped again, the job parks again; a failed hand-off follows the step failure policy."""
    result = cell.finish_held()
    if result.reason == "safety_stop":
        raise SafetyStop("stopped by request while carrying the part on")
    outcome = result.record(resumed=True)
    if not result.ok:
        hooks.step_finished(index, "failed", outcome=outcome, reason=result.reason,
                            error=result.message)
        if policy == "fail":
            raise MotionFailed(result.message, reason=result.reason or "motion_failed")
        return
    hooks.step_finished(index, "succeeded", outcome=outcome)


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
    t0 = cell.motion.time
    cell.return_home()
    hooks.step_finished(index, "succeeded", outcome={
        "ok": True, "reason": None, "message": "stopped on the way home; went home on resume",
        "sim_time": cell.motion.time - t0, "segments": list(cell.motion.segments),
        "resumed": True})


def library(db: Database) -> Retriever:
    """The knowledge library as the loop's retriever."""
    def retrieve(query: str, limit: int) -> list[Reference]:
        return [Reference(**hit.__dict__) for hit in kb.search(db, query, limit)]
    return retrieve


def run_job(db: Database, settings: Settings, registry: Registry, job: Job, owner: str,
            stopping: threading.Event) -> str:
    """Run a job this worker has claimed to a terminal state (or requeue it); returns status."""
    heartbeat = Heartbeat(db, job.id, owner, settings)
    heartbeat.start()
    cell: SimCell | None = None
    hooks: StoreHooks | None = None
    try:
        cell = SimCell(find_product(db, job.scene), load_template(job.robot), job.placement or {},
                       plan_time=settings.planning_time_s, pace=settings.sim_pace,
                       planner=settings.planner, realism=(job.scene_options or {}).get("realism"))
        if (job.scene_options or {}).get("missing"):
            cell.withhold(job.scene_options["missing"])
        if job.cell_state:
            cell.restore(job.cell_state)
            cell.drain_scene_frames()  # the pose before restoring would flash in the 3D view
            cell.motion.record_frame()
        hooks = StoreHooks(db, job.id, owner, cell, heartbeat, stopping, sim_time=job.sim_time,
                           scene_options=job.scene_options, task=job.task)
        cell.set_halt(heartbeat.halt, heartbeat.set_phase)
        hooks.check_halt()  # stopped while the cell was built: nothing has moved yet
        apply_answer(db, job, owner, cell, hooks)
        cell.motion.on_frames = hooks.flush_frames  # the live 3D view: frames during motion
        steps = q.job_steps(db, job.id)
        start = next((s.index for s in steps if s.status not in ("succeeded", "skipped")),
                     len(steps))
        # A resumed job's frames and halts belong to the step it resumes.
        hooks.step = heartbeat.step = start if start < len(steps) else None
        if cell.holding() and start < len(steps):
            finish_stopped_step(cell, hooks, start, settings.step_failure_policy)
            start += 1
        elif start < len(steps) and stopped_on_the_way_home(steps[start]):
            finish_step_stopped_on_the_way_home(cell, hooks, start)
            start += 1
        elif cell.return_home():  # stopped before the grip: that step starts over, from home
            q.add_job_event(db, job.id, "arm.returned_home", {"step": start})
        cad = q.get_blob(db, job.cad_sha256)
        job_input = loop.JobInput(
            task=job.task, cad=ImageInput(png=cad.data, sha256=cad.sha256),
            models=job.models or {}, plan=Plan(**job.plan) if job.plan else None,
            start_step=start, retriever=library(db),
            on_motion_failure=settings.step_failure_policy, **(job.pipeline or {}))
        caller = ModuleCaller(registry=registry, sink=lambda row: q.add_model_call(db, row, owner),
                              retries=settings.model_retries, job_id=job.id,
                              save_image=hooks.save_image)
        caller.halt, caller.on_phase = heartbeat.halt, heartbeat.set_phase
        hooks.store_frames(None)  # the cell at rest, so the 3D view has something to draw
        heartbeat.set_phase("loop")
        loop.run(job_input, cell, caller, hooks)
        hooks.check_halt()  # stopped in the last step's verification: it parks all the same
        return _finish(db, job, owner, "succeeded", cell)
    except q.LeaseLost:
        log.warning("job %s: lease lost, another worker owns it now", job.id)
        return "lost"
    except WorkerStopping:
        q.requeue_job(db, job.id, owner)
        return "queued"
    except PauseRequested:
        prompts.pause_job(db, job.id, owner, "paused_by_user")
        return "paused"
    except SafetyStop:
        return _park_halted(db, job, owner, cell, hooks, heartbeat)
    except PartMissing as exc:
        step = _waiting_step(db, job.id)
        prompts.ask_human(db, job.id, owner, step_index=step, kind=exc.kind,
                          question=_still(db, job.id, step) + missing_question(exc.part, exc.kind),
                          part=exc.part, frame_sha256=exc.frame_sha256,
                          timeout_s=settings.prompt_timeout_s)
        return "paused"
    except Cancelled:
        _last_frame(cell, hooks)
        return _finish(db, job, owner, "cancelled", cell, reason="cancelled")
    except ActFlexError as exc:
        if exc.reason == "safety_stop":  # a halted tick outside the loop (setup, going home)
            return _park_halted(db, job, owner, cell, hooks, heartbeat)
        return _finish(db, job, owner, "failed", cell, reason=exc.reason, error=str(exc))
    except Exception as exc:  # a bug must still end the job, with the error kept
        log.exception("job %s crashed", job.id)
        return _finish(db, job, owner, "failed", cell, reason="internal_error",
                       error=f"{type(exc).__name__}: {exc}")
    finally:
        heartbeat.stop()
        if cell is not None:
            cell.close()


def _park_halted(db: Database, job: Job, owner: str, cell: SimCell | None,
                 hooks: StoreHooks | None, heartbeat: Heartbeat) -> str:
    """Park a job its safety stop halted, with the cell as it stopped (mid-action, maybe
    holding a part), so the resumed job carries on from there."""
    if heartbeat.halt.is_set():
        heartbeat.halt_recorded.wait(1.0)  # job.halted before job.paused in the log
    _last_frame(cell, hooks)  # the view shows the arm where it halted, not mid-motion
    prompts.pause_job(db, job.id, owner, "safety_stop",
                      cell_state=cell.snapshot() if cell is not None else None)
    return "paused"


def _last_frame(cell: SimCell | None, hooks: StoreHooks | None) -> None:
    """Record the cell as it is now and store every frame not stored yet."""
    if cell is None or hooks is None:
        return
    cell.motion.on_frames = None
    cell.motion.record_frame()
    hooks.flush_frames()


def _finish(db: Database, job: Job, owner: str, status: str, cell: SimCell | None,
            reason: str | None = None, error: str | None = None) -> str:
    """Score the cell (ground truth, for the result only) and close the job."""
    result = None
    if cell is not None:
        scores = cell.score()
        metrics = {k: round(scores.pop(k), 4) for k in ("cells", "cells_and_case", "all")}
        result = {"metrics": metrics, **scores, "not_applicable": _not_applicable(cell, scores),
                  "left_out": sorted(cell.withheld)}
    try:
        q.finish_job(db, job.id, owner, status=status, result=result, reason=reason, error=error)
    except q.LeaseLost:
        return "lost"
    return status
