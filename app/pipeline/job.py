"""What one job of the loop is made of: its inputs (`JobInput`), the hooks through which it
reports and is stopped (`JobHooks`), and the `Step` every stage of a step reaches for."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from app.llm.base import ImageInput
from app.llm.recorder import ModuleCaller
from app.pipeline import belief as beliefs
from app.pipeline.cell import Cell, CellInfo, Frame, Rehearser
from app.pipeline.knowledge import Retriever
from app.pipeline.memory import Memory
from app.pipeline.schemas import Entity, Plan
from app.pipeline.sensing import encode_png

MODULES = ("goal", "entity", "perception", "matching", "action")


class JobHooks(Protocol):
    """How the loop reports to (and is stopped by) whoever runs it."""

    def plan_decoded(self, plan: Plan, check: dict[str, Any] | None = None) -> None:
        """The plan to run, and the record of its check against the drawing (plan_check.py;
        None when none ran): its warnings go with the plan, the record into the trace."""

    def step_started(self, index: int, text: str) -> None: ...

    def step_progress(self, index: int, event: str, **fields: Any) -> None: ...

    def step_finished(self, index: int, status: str, **fields: Any) -> None: ...

    def save_image(self, png: bytes) -> str: ...

    def check_cancel(self) -> None: ...

    def check_halt(self) -> None:
        """SafetyStop once a safety stop has been asked for (called at every phase boundary)."""

    def plan_amended(self, plan: Plan, start: int, record: dict[str, Any]) -> None:
        """The camera saw parts the plan did not remove: steps were added (reconcile.py)."""

    def plan_checked(self, start: int, record: dict[str, Any]) -> None:
        """The camera agreed with the plan's steps from `start` on (or nothing was added)."""

    def final_look(self, left: list[dict[str, Any]]) -> None:
        """After the last step: what the camera still sees of the parts the plan removed."""

    def plan_reordered(self, plan: Plan, index: int, why: str = "rehearsal") -> None:
        """The steps from `index` on run in the plan's new order: a rehearsal moved one ahead,
        or memory gave an order that worked (`why` says which)."""


@dataclass
class JobInput:
    """What one run of the loop needs."""

    task: str
    cad: ImageInput
    models: dict[str, str]  # module -> model id
    plan: Plan | None = None  # set when resuming: the plan is not decoded twice
    start_step: int = 0
    retriever: Retriever | None = None  # the knowledge library; None: no documents
    references_per_step: int = 3
    # What a failed motion (unreachable, no_path, grip_failed, dropped) does: "fail" ends the
    # job, "continue" records the step as failed and goes on (setting step_failure_policy).
    on_motion_failure: str = "fail"
    # Model calls a step (job option `pipeline`): "plan" takes each step's entity from the
    # decoded plan instead of the entity module; "perception" judges presence by the
    # perception answer (and the image) instead of a separate matching call. The paper's
    # layout ("per_step", "matching") asks both every step.
    entities: str = "plan"
    presence: str = "perception"
    # The action asked while perception is (job option pipeline.lookahead,
    # app/pipeline/lookahead.py): "auto" when the action model is remote, "on", "off".
    lookahead: str = "auto"
    # Episodic memory (job option pipeline.memory): past steps of this robot on the same part;
    # None: nothing is recalled (the jobs layer then stores nothing either).
    memory: Memory | None = None
    # Rehearsal (job option pipeline.rehearse, app/pipeline/belief.py): each pick is checked
    # against a belief of what rests on what, built from the camera, before the arm moves.
    rehearse: bool = False
    # The private world rehearsed actions run in (the cell makes it); None: only the
    # belief's rule is checked.
    rehearser: Rehearser | None = None
    # The plan against the camera (job option pipeline.reconcile, app/pipeline/reconcile.py):
    # "amend" adds steps for parts the plan missed, "off" runs the plan as decoded.
    reconcile: str = "amend"
    ignored_colours: list[str] | None = None  # unplanned colours a person said to leave
    camera_added: list[int] | None = None  # the steps the camera added before a resume
    # A model's plan against the symbolic decoder's reading of the drawing (setting
    # goal_check, app/pipeline/plan_check.py); False: the model's plan is taken as it is.
    goal_check: bool = True


def image_input(rgb: np.ndarray) -> ImageInput:
    """An image ready to send to a module, with its hash."""
    png = encode_png(rgb)
    return ImageInput(png=png, sha256=hashlib.sha256(png).hexdigest(), rgb=rgb)


@dataclass
class Step:
    """One step of a job and everything its modules reach for: the job's inputs, the cell,
    the model caller and the job's hooks (one object instead of nine parameters)."""

    index: int
    text: str
    job: JobInput
    info: CellInfo
    cell: Cell
    caller: ModuleCaller
    hooks: JobHooks
    plan: Plan | None = None
    belief: beliefs.Belief | None = None  # None: the job does not rehearse
    reorders: int = 0  # how often a rehearsal moved another step ahead of this one
    after: Frame | None = None  # the frame verification took after the action
    # Every tool change this step's attempts made (the outcome is the last attempt's).
    tool_changes: list[dict[str, Any]] = field(default_factory=list)

    def progress(self, event: str, **fields: Any) -> None:
        """Record a progress point of this step."""
        self.hooks.step_progress(self.index, event, **fields)

    def call(self, module: str, **request: Any) -> Any:
        """Ask this job's model for `module`, filed under this step."""
        return self.caller.call(module=module, model_id=self.job.models[module],
                                step_index=self.index, **request)


def describe_part(entity: Entity) -> str:
    """The part in words for a prompt: 'the blue lid'."""
    return " ".join(w for w in ("the", entity.color, entity.name) if w)

