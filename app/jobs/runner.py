"""Runs one claimed job: builds the cell, wires the loop to the store, ends the job.

The concerns around it live beside it: the lease and its heartbeat (`heartbeat`), the store
hooks (`hooks`), a person's answers (`answers`), resuming (`resume`), scoring (`results`) and
the test-only scene faults (`scenario`).
"""

from __future__ import annotations

import logging
import threading

from app.config import Settings
from app.errors import (
    ActFlexError,
    Cancelled,
    LeaseLost,
    PartMissing,
    PauseRequested,
    SafetyStop,
    WorkerStopping,
)
from app.jobs import tracing
from app.jobs.answers import apply_answer, ask_about
from app.jobs.heartbeat import Heartbeat
from app.jobs.hooks import StoreHooks
from app.jobs.intake import find_product, robot_library
from app.jobs.memory import JobMemory
from app.jobs.options import SceneOptions
from app.jobs.results import LOST, finish_scored
from app.jobs.resume import resume_at
from app.jobs.scenario import with_scenario
from app.jobs.telemetry import CHECKS
from app.llm.base import ImageInput
from app.llm.recorder import ModuleCaller
from app.llm.registry import Registry
from app.pipeline import loop
from app.pipeline.knowledge import Reference, Retriever
from app.pipeline.schemas import Plan
from app.sim.cell import SimCell
from app.store import control
from app.store import knowledge as kb
from app.store import queries as q
from app.store.db import Database
from app.store.tables import Job

log = logging.getLogger(__name__)


def library(db: Database) -> Retriever:
    """The knowledge library as the loop's retriever."""
    def retrieve(query: str, limit: int) -> list[Reference]:
        return [Reference(**hit.__dict__) for hit in kb.search(db, query, limit)]
    return retrieve


def run_job(db: Database, settings: Settings, registry: Registry, job: Job, owner: str,
            stopping: threading.Event) -> str:
    """Run a job this worker has claimed to a terminal state (or requeue it); returns status.
    With the trace push on, the run's spans are sent as it goes and flushed when it ends."""
    trace = tracing.for_job(job.id)
    status = LOST  # what the trace is told if the store went away while the job ended
    try:
        status = _run_traced(db, settings, registry, job, owner, stopping, trace)
        return status
    finally:
        _end_trace(db, trace, job.id, status)


def _end_trace(db: Database, trace: tracing.JobTrace, job_id: str, status: str) -> None:
    """Close the run's spans; a job that ended sends its own span, with the call totals."""
    def ended() -> tuple[Job, dict]:
        job = q.get_job(db, job_id)  # a scored result holds the totals already
        totals = (job.result or {}).get("model_calls")
        return job, totals or q.call_totals(db, job_id, leave_out=CHECKS)
    try:
        trace.run_ended(status, ended)
    except Exception:  # the trace must never be what fails a job
        log.warning("job %s: its trace could not be ended", job_id, exc_info=True)


def _run_traced(db: Database, settings: Settings, registry: Registry, job: Job, owner: str,
                stopping: threading.Event, trace: tracing.JobTrace) -> str:
    """The run itself, its hooks telling `trace` what happens."""
    heartbeat = Heartbeat(db, job.id, owner, settings)
    heartbeat.start()
    cell: SimCell | None = None
    hooks: StoreHooks | None = None
    try:
        options = SceneOptions.of(job)
        _preparing(db, job, f"building the cell: {job.robot} and {job.scene}"
                            + (", as the job left it" if job.cell_state else ""))
        robot = robot_library(settings, db).load(job.robot)
        cell = SimCell(find_product(db, job.scene), robot, job.placement or {},
                       plan_time=settings.planning_time_s, pace=settings.sim_pace,
                       planner=settings.planner, realism=options.realism)
        with cell.motion.unpaced():  # rebuilt as it was: nobody waits for that to replay
            _set_scene(cell, job, options)
        layout = dict(job.pipeline or {})
        memory = _job_memory(db, job, layout)
        hooks = StoreHooks(db, job.id, owner, cell, heartbeat, stopping, sim_time=job.sim_time,
                           task=job.task, memory=memory, trace=trace)
        return _run_loop(db, settings, registry, job, owner, cell, hooks, heartbeat, options,
                         layout, memory)
    except LeaseLost:
        log.warning("job %s: lease lost, another worker owns it now", job.id)
        return LOST
    except WorkerStopping:
        q.requeue_job(db, job.id, owner)
        return "queued"
    except PauseRequested:
        control.pause_job(db, job.id, owner, "paused_by_user")
        return "paused"
    except SafetyStop:
        return _park_halted(db, job, owner, cell, hooks, heartbeat)
    except PartMissing as exc:
        ask_about(db, job.id, owner, exc, settings.prompt_timeout_s)
        return "paused"
    except Cancelled:
        _last_frame(cell, hooks)
        return finish_scored(db, job, owner, "cancelled", cell, reason="cancelled")
    except ActFlexError as exc:
        return finish_scored(db, job, owner, "failed", cell, reason=exc.reason, error=str(exc))
    except Exception as exc:  # a bug must still end the job, with the error kept
        log.exception("job %s crashed", job.id)
        return finish_scored(db, job, owner, "failed", cell, reason="internal_error",
                       error=f"{type(exc).__name__}: {exc}")
    finally:
        heartbeat.stop()
        if cell is not None:
            cell.close()


def _preparing(db: Database, job: Job, what: str) -> None:
    """Say what the worker does before the next motion (the monitor shows it as it waits)."""
    q.add_job_event(db, job.id, "job.preparing", {"what": what})


def _set_scene(cell: SimCell, job: Job, options: SceneOptions) -> None:
    """The job's scene options on a new cell, and the cell as a parked job left it."""
    if options.missing:
        cell.withhold(options.missing)
    if options.no_seal:
        cell.spoil_seal([options.no_seal.part], options.no_seal.radius)
    if options.cover:
        cell.cover([options.cover.part])
    if job.cell_state:
        cell.restore(job.cell_state)
        cell.drain_scene_frames()  # the pose before restoring would flash in the 3D view
        cell.record_frame()


def _job_memory(db: Database, job: Job, layout: dict) -> JobMemory | None:
    """The job's episodic memory unless its pipeline layout turns it off (the "memory" key is
    taken out of `layout`), told the job's plan if it has one."""
    memory = JobMemory(db, job.id, job.robot) if layout.pop("memory", True) else None
    if memory is not None and job.plan:
        memory.use_plan(Plan(**job.plan))
    return memory


def _run_loop(db: Database, settings: Settings, registry: Registry, job: Job, owner: str,
              cell: SimCell, hooks: StoreHooks, heartbeat: Heartbeat, options: SceneOptions,
              layout: dict, memory: JobMemory | None) -> str:
    """Wire the cell to the store, resume where the job stopped, run the loop and score it."""
    cell.set_halt(heartbeat.halt, heartbeat.set_phase)
    hooks.check_halt()  # stopped while the cell was built: nothing has moved yet
    apply_answer(db, job, owner, cell, hooks)
    cell.stream_frames(hooks.flush_frames)  # the live 3D view: frames during motion
    start = resume_at(db, job, cell, hooks, settings.step_failure_policy)
    job_input = _job_input(db, settings, job, cell, start, layout, memory)
    caller = ModuleCaller(registry=registry, sink=hooks.record_call,
                          retries=settings.model_retries, job_id=job.id,
                          save_image=hooks.save_image)
    caller.halt, caller.on_phase = heartbeat.halt, heartbeat.set_phase
    hooks.store_frames(None)  # the cell at rest, so the 3D view has something to draw
    heartbeat.set_phase("loop")
    if job_input.plan is None:
        _preparing(db, job, "decoding the drawing into steps")
    loop.run(job_input, cell, caller, with_scenario(hooks, options, cell))
    hooks.check_halt()  # stopped in the last step's verification: it parks all the same
    return finish_scored(db, job, owner, "succeeded", cell, left_in_place=hooks.left_in_place)


def _job_input(db: Database, settings: Settings, job: Job, cell: SimCell, start: int,
               layout: dict, memory: JobMemory | None) -> loop.JobInput:
    """What the loop runs: the task, the drawing, the models and plan, where to start."""
    cad = q.get_blob(db, job.cad_sha256)
    return loop.JobInput(
        task=job.task, cad=ImageInput(png=cad.data, sha256=cad.sha256),
        models=job.models or {}, plan=Plan(**job.plan) if job.plan else None,
        start_step=start, retriever=library(db),
        on_motion_failure=settings.step_failure_policy, memory=memory,
        rehearser=cell.rehearser() if layout.get("rehearse") else None,
        goal_check=settings.goal_check,
        ignored_colours=(job.plan or {}).get("ignored_colours"),
        camera_added=(job.plan or {}).get("added_from_camera"), **layout)


def _park_halted(db: Database, job: Job, owner: str, cell: SimCell | None,
                 hooks: StoreHooks | None, heartbeat: Heartbeat) -> str:
    """Park a job its safety stop halted, with the cell as it stopped (mid-action, maybe
    holding a part), so the resumed job carries on from there."""
    if heartbeat.halt.is_set():
        heartbeat.halt_recorded.wait(1.0)  # job.halted before job.paused in the log
    _last_frame(cell, hooks)  # the view shows the arm where it halted, not mid-motion
    control.pause_job(db, job.id, owner, "safety_stop",
                      cell_state=cell.snapshot() if cell is not None else None)
    heartbeat.line.clear(job.id)  # parked: the flag has done its work
    return "paused"


def _last_frame(cell: SimCell | None, hooks: StoreHooks | None) -> None:
    """Record the cell as it is now and store every frame not stored yet."""
    if cell is None or hooks is None:
        return
    cell.stream_frames(None)
    cell.record_frame()
    hooks.flush_frames()
