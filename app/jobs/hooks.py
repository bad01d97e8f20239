"""The loop's hooks as a worker runs a job: progress into the store, requests out of it."""

from __future__ import annotations

import json
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from app import logs
from app.errors import Cancelled, LeaseLost, PauseRequested, SafetyStop, WorkerStopping
from app.jobs.heartbeat import Heartbeat
from app.jobs.memory import JobMemory
from app.jobs.tracing import JobTrace
from app.pipeline.schemas import Plan
from app.sim.cell import SimCell
from app.sim.scoring import perception_error
from app.store import queries as q
from app.store.db import Database
from app.store.outcome import task_warnings


@dataclass
class StoreHooks:
    """The loop's hooks: every report becomes rows and events in the store, nothing else."""

    db: Database
    job_id: str
    owner: str
    cell: SimCell
    heartbeat: Heartbeat
    stopping: threading.Event
    sim_time: float = 0.0
    task: str = ""
    memory: JobMemory | None = None  # episodic memory; None when the job runs without it
    step: int | None = None  # the step running now (None before the first)
    left_in_place: list[dict[str, Any]] = field(default_factory=list)  # the final look's
    trace: JobTrace = field(default_factory=JobTrace)  # the live push (does nothing when off)
    _step_fields: dict[str, Any] = field(default_factory=dict)

    def plan_decoded(self, plan: Plan, check: dict[str, Any] | None = None) -> None:
        """The plan stored with its warnings (one `plan.warning` event each), and the check of
        a model's plan against the drawing as a trace row (module goal_check)."""
        record = plan.model_dump(mode="json")
        # A task that names nothing the plan or the product shows still runs (the drawing
        # decides the steps), but the plan says so; Plan ignores the extra key on resume.
        # So does a model's plan the drawing's evidence disagrees with (plan_check.py).
        record["warnings"] = [*task_warnings(self.task, _vocabulary(plan, self.cell)),
                              *(check or {}).get("warnings", [])]
        if check is not None:
            self._trace_goal_check(check)
        q.record_plan(self.db, self.job_id, self.owner, record, plan.disassembly_steps)
        if self.memory is not None:
            self.memory.use_plan(plan)
        for warning in record["warnings"]:
            q.add_job_event(self.db, self.job_id, "plan.warning", {"warning": warning})

    def plan_reordered(self, plan: Plan, index: int, why: str = "rehearsal") -> None:
        """A rehearsal moved a step ahead, or memory gave an order that worked: the job's
        plan and the texts of its steps from `index` on follow the new order (a resumed job
        reads them)."""
        q.reorder_steps(self.db, self.job_id, self.owner, plan.disassembly_steps, index, why)

    def plan_amended(self, plan: Plan, start: int, record: dict[str, Any]) -> None:
        """The camera saw more parts than the plan removes: the added steps are stored (rows,
        the plan, event `plan.amended`) with a trace row of the check (module reconcile)."""
        q.amend_steps(self.db, self.job_id, self.owner, plan.disassembly_steps, start, record)
        self._trace_check(start, record, "amended")

    def plan_checked(self, start: int, record: dict[str, Any]) -> None:
        self._trace_check(start, record, "kept")

    def final_look(self, left: list[dict[str, Any]]) -> None:
        """What the last look still saw: kept for the result (a partial success) and told."""
        self.left_in_place = left
        q.add_job_event(self.db, self.job_id, "job.final_look", {"left_in_place": left})

    def _trace_check(self, start: int, record: dict[str, Any], decision: str) -> None:
        """One trace row per look (module reconcile): what was counted and what was done."""
        seen = "; ".join(f"{c['seen']} {c['colour']} region(s), {c['planned']} step(s) planned"
                         for c in record.get("seen", []))
        self._trace_row(
            ("reconcile", "camera", "regions"), start - 1 if start > 0 else None,
            f"the product in the camera frame against the plan's steps from step {start} on: "
            f"{seen or 'no colour the plan removes is in view'}",
            {"decision": decision, "from_step": start, **record})

    def _trace_goal_check(self, check: dict[str, Any]) -> None:
        """The trace row of a model's plan against the drawing (module goal_check): the
        symbolic decoder's evidence, the comparison and the decision."""
        evidence = check.get("evidence")
        said = evidence["words"] if evidence else check.get("why", "no evidence")
        self._trace_row(("goal_check", "drawing", "symbolic"), None,
                        f"the goal model's plan against the symbolic decoder's reading of the "
                        f"drawing: {said}", check)

    def _trace_row(self, source: tuple[str, str, str], step_index: int | None, prompt: str,
                   parsed: dict[str, Any]) -> None:
        """A trace row of a check that asks no model: `source` is (module, provider, model)."""
        module, provider, model = source
        self.record_call({
            "job_id": self.job_id, "step_index": step_index, "module": module,
            "provider": provider, "model": model, "template": module, "template_version": "1",
            "prompt": prompt, "parsed": parsed, "raw_response": json.dumps(parsed), "ok": True,
            "latency_ms": parsed.get("look_ms", 0.0)})

    def record_call(self, row: dict[str, Any]) -> int:
        """Store a trace row under this worker's lease, and tell the trace."""
        call_id = q.add_model_call(self.db, row, self.owner)
        self.trace.model_call(row, call_id)
        return call_id

    def store_frames(self, step_index: int | None) -> None:
        """Move the cell's recorded scene frames into the store (one batch, for the 3D view)."""
        frames = self.cell.drain_scene_frames()
        if frames:
            q.add_scene_frames(self.db, self.job_id, self.owner, step_index, frames)

    def flush_frames(self) -> None:
        """Store the frames recorded so far mid-motion (the cell calls this every ~0.25 s)."""
        try:
            self.store_frames(self.step)
        except LeaseLost:
            pass  # the heartbeat has seen it too; check_cancel ends the job at the next step

    def step_started(self, index: int, text: str) -> None:
        self.store_frames(self.step)  # what the previous step left belongs to it
        self.step = self.heartbeat.step = index
        # A frame of the new step at once, so the 3D view names the step the monitor and a
        # question name even while nothing moves (a part looked for and not found).
        self.cell.record_frame()
        self.store_frames(index)
        logs.STEP.set(index)
        q.update_step(self.db, self.job_id, self.owner, index, status="running",
                      started_at=time.time(), reason=None, error=None,
                      event=("step.started", {"text": text}))
        self.trace.step_started(index, text)

    def step_progress(self, index: int, event: str, **fields: Any) -> None:
        if event == "stopped" and self.heartbeat.halt.is_set():
            self.heartbeat.halt_recorded.wait(1.0)  # the log reads job.halted first
        self.store_frames(index)
        self.trace.step_progress(index, event, fields)
        if event == "entity":
            self._step_fields["entity"] = fields.get("entity") or {}
        if event == "rehearsal":  # the trace's record of it: an event, no column of its own
            q.update_step(self.db, self.job_id, self.owner, index,
                          event=("step.rehearsal", fields))
            return
        if event == "keypoint" and fields.get("point_3d") is not None:
            fields["keypoint"] = {**(fields.get("keypoint") or {}),
                                  **self._perception_record(fields["point_3d"])}
        q.update_step(self.db, self.job_id, self.owner, index,
                      event=(f"step.{event}", fields), **fields)

    def _perception_record(self, point_base: list[float]) -> dict[str, Any]:
        """The perceived point in the world frame and its error against ground truth (mm).

        Ground truth is read here only to score perception; nothing flows back to the loop."""
        world = self.cell.to_world(point_base)
        colour = (self._step_fields.get("entity") or {}).get("color")
        record = perception_error(self.cell, tuple(world), colour)
        return {"point_world": [round(float(c), 4) for c in world], **record}

    def step_finished(self, index: int, status: str, **fields: Any) -> None:
        outcome = fields.get("outcome") or {}
        # The step's final word: a reason left from before (a safety stop's) does not stay.
        fields.setdefault("reason", None)
        fields.setdefault("error", None)
        self.cell.record_frame()  # the step's last frame carries the clock it ends at
        self.sim_time = round(self.cell.clock(), 4)
        summary = {k: fields[k] for k in ("reason", "error") if fields[k] is not None}
        if outcome:
            summary["sim_time"] = outcome.get("sim_time")
        self.store_frames(index)
        q.finish_step(self.db, self.job_id, self.owner, index, status=status,
                      cell_state=self.cell.snapshot(), sim_time=self.sim_time,
                      event_data=summary, **fields)
        self.trace.step_finished(index, status, fields)
        if self.memory is not None:
            self.memory.remember(index)  # after the step's row holds all it did

    def save_image(self, png: bytes) -> str:
        return q.save_blob(self.db, png, "image/png")

    def check_halt(self) -> None:
        if self.heartbeat.halt.is_set():
            raise SafetyStop("stopped by request")

    def check_cancel(self) -> None:
        self.check_halt()  # a safety stop comes before any other request
        if self.heartbeat.lease_lost:
            raise LeaseLost(self.job_id)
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
