"""The ACT-FLEX loop (docs/ARCHITECTURE.md): decode the drawing once, then for each step extract
the entity, sense, check the part is there, locate it, map it to the robot base frame, generate
the action and execute it.

The loop knows nothing of databases or simulators: it gets a `Cell`, a `ModuleCaller` and a
`JobHooks` object through which the jobs layer persists progress and can stop it.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np

from app.errors import (
    ActFlexError,
    InvalidModelOutput,
    MotionFailed,
    PartMissing,
    PartNotFound,
    PauseRequested,
    SafetyStop,
    StepSkipped,
    StoreError,
    WorkerStopping,
)
from app.llm.base import ImageInput
from app.llm.recorder import ModuleCaller, Prompt
from app.pipeline import belief as beliefs
from app.pipeline import geometry, grips, prompting
from app.pipeline.cell import ActionResult, Cell, CellInfo, Frame, Prediction, Rehearser
from app.pipeline.keypoint_check import MIN_REGION_PX, KeypointCheck
from app.pipeline.knowledge import Reference, Retriever, as_prompt_text, forbidding_rule
from app.pipeline.memory import (
    Memory,
    Recollection,
    always_skipped,
    remembered_grip,
    signature,
    summary,
)
from app.pipeline.plan_entities import entity_from_plan
from app.pipeline.reconcile import Reconciler, reconcile_with
from app.pipeline.rules import action_problem, enforce
from app.pipeline.schemas import Action, Entity, Keypoint, Matching, Plan
from app.pipeline.sensing import Sensed, encode_png, prepare
from app.pipeline.verify import Verdict, verify
from app.vision.colors import canonical
from app.vision.scene import view as scene_view

MODULES = ("goal", "entity", "perception", "matching", "action")
# Attempts of one step: the first try and one more (sense, perceive and plan again), then the
# step policy or a person. A retry follows a failed verification, a perception answer that
# never passed the image check, and a motion that failed because of the perceived point.
VERIFY_ATTEMPTS = 2
# Motion failures that a wrong perceived point causes (the grip pose out of reach or blocked);
# grip_failed and dropped are the cup's, and verification judges those.
POINT_FAILURES = {"unreachable", "no_path"}


class JobHooks(Protocol):
    """How the loop reports to (and is stopped by) whoever runs it."""

    def plan_decoded(self, plan: Plan) -> None: ...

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


class Reorder(Exception):
    """The rehearsal predicted the step's pick fails: step `ahead` must run first."""

    def __init__(self, ahead: int):
        super().__init__(f"step {ahead} first")
        self.ahead = ahead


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
    # Fewer model calls (job option `pipeline`): "plan" takes each step's entity from the
    # decoded plan instead of the entity module; "perception" judges presence by the
    # perception answer (and the image) instead of a separate matching call.
    entities: str = "per_step"
    presence: str = "matching"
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


def image_input(rgb: np.ndarray) -> ImageInput:
    """An image ready to send to a module, with its hash."""
    png = encode_png(rgb)
    return ImageInput(png=png, sha256=hashlib.sha256(png).hexdigest(), rgb=rgb)


def decode_plan(job: JobInput, caller: ModuleCaller) -> Plan:
    """Module 2: the drawing and the task become a plan."""
    prompt = prompting.render("goal", task=job.task)

    def check(plan: Plan, _view: Any) -> str | None:
        if not plan.disassembly_steps:
            return "the plan has no disassembly steps"
        if len(plan.colors) != len(plan.components):
            return "components and colors must have the same length"
        return None

    return caller.call(module="goal", model_id=job.models["goal"], prompt=prompt, schema=Plan,
                       images=[job.cad], context={"task": job.task}, check=check)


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

    def progress(self, event: str, **fields: Any) -> None:
        """Record a progress point of this step."""
        self.hooks.step_progress(self.index, event, **fields)

    def call(self, module: str, **request: Any) -> Any:
        """Ask this job's model for `module`, filed under this step."""
        return self.caller.call(module=module, model_id=self.job.models[module],
                                step_index=self.index, **request)


def run(job: JobInput, cell: Cell, caller: ModuleCaller, hooks: JobHooks) -> Plan:
    """Run the loop from `job.start_step`; raises an ActFlexError when a step fails."""
    plan = job.plan or decode_plan(job, caller)
    if job.plan is None:
        hooks.plan_decoded(plan)
    info = cell.describe()
    if job.start_step == 0:
        remembered_order(job, plan, hooks)
    belief = beliefs.Belief(beliefs.plan_colours(plan)) if job.rehearse else None
    checker = (Reconciler(job.reconcile, plan, job.ignored_colours) if job.reconcile != "off"
               else None)
    if checker is not None and job.start_step == 0:
        hooks.check_halt()
        reconcile_with(checker, plan, 0, cell.sense(), info, hooks)
    index = job.start_step
    while index < len(plan.disassembly_steps):
        hooks.check_halt()
        hooks.check_cancel()
        step = Step(index, plan.disassembly_steps[index], job, info, cell, caller, hooks, plan,
                    belief)
        hooks.step_started(index, step.text)
        if run_one(step, job, plan) and checker is not None and step.after is not None:
            reconcile_with(checker, plan, index + 1, step.after, info, hooks)
        elif checker is not None:
            checker.give_up(plan, step.text)
        index += 1
    if checker is not None:
        if checker.looked_at != len(plan.disassembly_steps):  # the last step left no frame
            hooks.check_halt()
            reconcile_with(checker, plan, len(plan.disassembly_steps), cell.sense(), info,
                           hooks)
        hooks.final_look(checker.left())
    return plan


def run_one(step: Step, job: JobInput, plan: Plan) -> bool:
    """One step to its end: True when it succeeded, False when it was skipped or failed and
    the job goes on; raises what ends or parks the job."""
    hooks, index = step.hooks, step.index
    try:
        fields = run_in_order(step)
    except StepSkipped as exc:
        hooks.step_finished(index, "skipped", reason=exc.reason, error=str(exc))
        return False
    except SafetyStop:
        hooks.step_progress(index, "stopped", status="stopped", reason="safety_stop")
        raise
    except PartMissing as exc:
        if skipped_by_habit(job, plan, exc):
            hooks.step_finished(index, "skipped", reason="remembered_skip",
                                error=f"{exc}; a person skipped it every time before "
                                      "(episodic memory), so nobody is asked")
            return False
        hooks.step_progress(index, "waiting", status="waiting", reason=exc.reason,
                            error=str(exc))
        raise
    except (PauseRequested, WorkerStopping, StoreError):
        raise  # the job parks, goes back to the queue or belongs to another worker now
    except ActFlexError as exc:
        hooks.step_finished(index, "failed", reason=exc.reason, error=str(exc))
        if isinstance(exc, MotionFailed) and job.on_motion_failure == "continue":
            return False
        raise
    hooks.step_finished(index, "succeeded", **fields)
    return True


def remembered_order(job: JobInput, plan: Plan, hooks: JobHooks) -> None:
    """Run the steps in the order that worked on this product before (episodic memory), so
    a plan in the wrong order is set right before anything is sensed."""
    if job.memory is None:
        return
    found = job.memory.recall_order(signature(plan), plan.disassembly_steps)
    if found is not None and found[1] != plan.disassembly_steps:
        plan.disassembly_steps[:] = found[1]
        hooks.plan_reordered(plan, 0, why=f"memory: the order of job {found[0]}")


def skipped_by_habit(job: JobInput, plan: Plan, missing: PartMissing) -> bool:
    """Whether memory says a person skips this missing part every time (pipeline/memory.py);
    a part that failed verification is asked about all the same."""
    if job.memory is None or missing.kind != "missing_part" or not missing.part:
        return False
    return always_skipped(job.memory.recall(Entity(**missing.part), signature(plan)))


def run_in_order(step: Step) -> dict[str, Any]:
    """`run_step`, again each time its rehearsal moves another step ahead of it: the plan's
    remaining steps are reordered in place (so the loop reads the new order) and the step
    at this index starts over as the one moved ahead."""
    while True:
        try:
            return run_step(step)
        except Reorder as move:
            plan = step.plan
            assert plan is not None  # only a plan's step can be moved
            plan.disassembly_steps[:] = beliefs.move_ahead(plan.disassembly_steps, step.index,
                                                           move.ahead)
            step.hooks.plan_reordered(plan, step.index)
            step.text, step.reorders = plan.disassembly_steps[step.index], step.reorders + 1
            step.hooks.step_started(step.index, step.text)


def run_step(step: Step) -> dict[str, Any]:
    """One pass of the loop for one step; returns the step's recorded fields."""
    hooks = step.hooks
    entity = step_entity(step)
    step.progress("entity", entity=entity.model_dump())
    hooks.check_halt()

    references = retrieve(step.job, step.text, entity)
    step.progress("knowledge", knowledge=[
        {"chunk_id": r.chunk_id, "doc_id": r.doc_id, "title": r.title, "score": r.score}
        for r in references])
    hooks.check_halt()
    rule = forbidding_rule(references, entity)
    if rule:
        raise StepSkipped(f"skipped: {rule.cite()}")

    recalled = recall(step, entity)
    checks: list[dict[str, Any]] = []
    fields: dict[str, Any] = {}
    previous: str | None = None  # why the last attempt failed, told to perception next time
    for attempt in range(1, VERIFY_ATTEMPTS + 1):
        last = attempt == VERIFY_ATTEMPTS
        try:
            fields, verdict = act_once(step, entity, references, previous, recalled)
        except (InvalidModelOutput, MotionFailed) as exc:
            # Perception (or the action) never gave an answer the checks accept, or the arm
            # could not reach the perceived point: look again from a new frame once before
            # the step policy applies. Other motion failures are the cup's, not the point's.
            if last or (isinstance(exc, MotionFailed) and exc.reason not in POINT_FAILURES):
                raise
            previous = str(exc)
            checks.append({"attempt": attempt, "ok": False, "retry": exc.reason,
                           "error": previous})
            step.progress("verified", verification=checks)
            continue
        checks.append({"attempt": attempt, **verdict.as_dict()})
        step.progress("verified", verification=checks)
        if verdict.ok:
            return {**fields, "verification": checks}
        previous = "the part did not leave its place or did not reach the deposit"
    raise PartMissing(f"{describe_part(entity)} did not reach the deposit after "
                      f"{VERIFY_ATTEMPTS} attempts", part=entity.model_dump(),
                      frame_sha256=fields.get("frame_sha256"), kind="verify_failed")


def step_entity(step: Step) -> Entity:
    """Module 4: the step's object, from the plan when the job says so, else from the module."""
    if step.job.entities == "plan" and step.plan is not None:
        entity = entity_from_plan(step.plan, step.text)
        if entity is not None:
            return entity
    return step.call("entity", prompt=prompting.render("entity", step=step.text), schema=Entity,
                     context={"step": step.text})


def recall(step: Step, entity: Entity) -> list[Recollection] | None:
    """Past steps of this robot on this part, best first; None when the job runs without
    memory (or has no plan to sign the product with)."""
    if step.job.memory is None or step.plan is None:
        return None
    return step.job.memory.recall(entity, signature(step.plan))


def act_once(step: Step, entity: Entity, references: list[Reference],
             previous: str | None = None, recalled: list[Recollection] | None = None
             ) -> tuple[dict[str, Any], Verdict]:
    """Sense, find the part, act, and check the result from new images."""
    job, info, cell, hooks = step.job, step.info, step.cell, step.hooks
    hooks.check_halt()  # a render cannot be cut short: none starts after a stop
    sensed = prepare(cell.sense(), info)  # colour constancy and heights: see sensing.py
    frame, pose = sensed.frame, sensed.pose
    hooks.check_halt()
    image = image_input(frame.rgb)
    image.heights = sensed.heights
    frame_sha = hooks.save_image(image.png)
    step.progress("frame", frame_sha256=frame_sha)
    hooks.check_halt()

    try:
        check_presence(step, entity, image, frame_sha)
    except PartMissing as exc:
        raise unseen(step, entity, sensed, str(exc), frame_sha) from None
    hooks.check_halt()
    try:
        keypoint, refined = locate(step, entity, frame, image, sensed.marker, previous)
    except PartNotFound as exc:
        if job.presence != "perception":
            raise
        raise unseen(step, entity, sensed, f"{describe_part(entity)} is not in the camera "
                     f"image: {exc}", frame_sha) from exc
    if keypoint.visible is False and job.presence == "perception":
        raise unseen(step, entity, sensed, f"{describe_part(entity)} is not in the camera "
                     "image (perception)", frame_sha)
    point = geometry.pixel_to_base(refined[0], refined[1], frame, info, pose)
    step.progress("keypoint", keypoint={**keypoint.model_dump(mode="json"),
                                        "refined_2d": list(refined)}, point_3d=list(point))
    hooks.check_halt()

    rehearsal = rehearse_pick(step, entity, sensed, point)
    deposit_before = cell.sense("deposit") if "deposit" in info.views else None
    tries = grip_candidates(step, entity, sensed, refined, point, recalled)
    result, outcome = grip_in_turn(step, entity, references, previous, tries)
    if recalled is not None:
        outcome["memory"] = summary(recalled)
    if rehearsal is not None:
        outcome["rehearsal"] = rehearsal
    step.progress("outcome", outcome=outcome)
    if result.stopped:
        raise SafetyStop("stopped by request during the motion")
    # A stop from here on waits for the verification renders (the arm is home and is not
    # commanded again): a step stopped after its motion would run again on resume and look
    # for a part that is already in the deposit. The job parks at the step's end.
    # A part lost on the way is for verification to judge (and the step to retry); any other
    # motion failure ends the attempt.
    if not result.ok and result.reason != "dropped":
        raise MotionFailed(result.message or "the action failed",
                           reason=result.reason or "motion_failed")
    step.after = cell.sense()  # verification's frame; reconciliation reads it too
    verdict = verify(refined, entity.color, frame, step.after,
                     deposit_before, cell.sense("deposit") if deposit_before else None,
                     table_rgb=sensed.table_rgb)
    if step.belief is not None:
        step.belief.remove(entity, point, verdict.as_dict())
    return {"outcome": outcome, "frame_sha256": frame_sha}, verdict


def rehearse_pick(step: Step, entity: Entity, sensed: Sensed,
                  point: tuple[float, float, float]) -> dict[str, Any] | None:
    """Check the pick against the belief from this frame (app/pipeline/belief.py) before the
    arm moves; Reorder when something believed rests on the part and a later step removes
    it. The rehearsal's record (believed, predicted, decided), or None without rehearsal."""
    belief, plan = step.belief, step.plan
    if belief is None or plan is None:
        return None
    belief.observe(sensed, step.info, step.index)
    surface = point[2] - (step.info.table_z or 0.0)  # the perceived surface above the table
    return decide(step, beliefs.rehearse(belief, entity, point, surface))


def unseen(step: Step, entity: Entity, sensed: Sensed, message: str,
           frame_sha: str) -> PartMissing:
    """The step's part is not in view: Reorder when something believed hides it and a later
    step removes that (`rehearse_unseen`); otherwise the PartMissing to ask a person with,
    saying where the belief last saw the part when it did."""
    where = rehearse_unseen(step, entity, sensed)
    return PartMissing(f"{message}; {where}" if where else message, part=entity.model_dump(),
                       frame_sha256=frame_sha)


def rehearse_unseen(step: Step, entity: Entity, sensed: Sensed) -> str:
    """What hides the unseen part: the part now over the place an earlier frame showed it
    (`Belief.last_seen`), else the part on top of the believed stack. Reorder when a later
    step removes that; otherwise where the part was last seen, in words ('' if never)."""
    belief = step.belief
    if belief is None or step.plan is None:
        return ""
    belief.observe(sensed, step.info, step.index)
    last = belief.last_seen(entity)
    above = belief.covering(last[1]) if last else beliefs.hiding(belief, entity)
    rehearsal = beliefs.Rehearsal(believed=[b.record() for b in belief.parts], target=None,
                                  on_top=[above] if above else [],
                                  unseen=describe_part(entity), last_seen=last)
    decide(step, rehearsal, unseen=True)
    return rehearsal.where()


def decide(step: Step, rehearsal: beliefs.Rehearsal, unseen: bool = False
           ) -> dict[str, Any]:
    """What to do about a rehearsal: go, or move the step removing the part on top ahead
    (Reorder). The decision is recorded as the step's `rehearsal` event."""
    belief, plan = step.belief, step.plan
    assert belief is not None and plan is not None
    if not rehearsal.ok:  # the first part over the target that a later step removes
        ahead = next((found for over in rehearsal.on_top if (found := beliefs.step_removing(
            plan, over, step.index)) is not None), None)
        if ahead is not None and step.reorders < len(plan.disassembly_steps):
            rehearsal.decided, rehearsal.moved_step = "reorder", ahead
        else:  # today's behaviour: the pick runs, or a person is asked about the part
            rehearsal.decided = "ask a person" if unseen else "go: no later step removes it"
    elif unseen:
        rehearsal.decided = "ask a person"
    record = {**rehearsal.record(), "removed_so_far": list(belief.removed)}
    step.progress("rehearsal", rehearsal=record)
    if rehearsal.moved_step is not None:
        raise Reorder(rehearsal.moved_step)
    return record


def grip_candidates(step: Step, entity: Entity, sensed: Sensed, refined: tuple[float, float],
                    point: tuple[float, float, float],
                    recalled: list[Recollection] | None) -> Iterator[grips.Grip]:
    """The grips to try for this step (grips.candidates): a remembered one, the perceived
    point, the search. The top face is measured once, and only when a grip needs it."""
    frame, pose, info = sensed.frame, sensed.pose, step.info
    scene = scene_view(frame.rgb, sensed.heights)
    faces: list[grips.TopFace | None] = []

    def locate(offset: tuple[float, float], source: str) -> grips.Grip | None:
        if not faces:
            faces.append(grips.measure_face(scene, entity.color, refined, frame, info, pose))
        face = faces[0]
        return None if face is None else grips.grip_at(face, offset, source, scene, frame,
                                                       info, pose)

    perceived = grips.Grip(pixel=refined, point=point, offset=(0.0, 0.0), offset_m=(0.0, 0.0),
                           source="perceived")
    best = remembered_grip(recalled or [])
    remembered = (best.grip_offset[0], best.grip_offset[1]) if best and best.grip_offset else None
    return grips.candidates(perceived, remembered, locate)


def grip_in_turn(step: Step, entity: Entity, references: list[Reference],
                 previous: str | None, tries: Iterator[grips.Grip]
                 ) -> tuple[ActionResult, dict[str, Any]]:
    """Run the step's action at each grip in turn until the cup seals; the last result and
    the outcome, which lists every grip tried (point, offset, why it was tried, how it went).

    With a rehearser, each action is first tried in the private world (`rehearse_action`); a
    grip whose rehearsal fails is passed over without moving the arm. When every grip fails
    there, the result is the last prediction's failure (no motion ran), and the step looks
    again from a new frame like after any failure of the perceived point."""
    hooks, tried = step.hooks, []
    result, outcome = None, {}
    for grip in tries:
        if result is not None and result.reason == "grip_failed":
            step.progress("outcome", outcome=outcome)  # the failed seal, before the next try
        action = generate_action(step, entity, grip.point, references, previous)
        step.progress("action", action=action.model_dump(mode="json"))
        hooks.check_halt()
        hooks.check_cancel()
        enforce(action, entity, grip.point, step.info)  # the last gate: nothing else moves
        action, prediction = rehearse_action(step, entity, grip, action, references)
        if prediction is not None and not prediction.ok:
            result = ActionResult(ok=False,
                                  reason=PREDICTED_FAILURE.get(prediction.reason, "no_path"),
                                  message=f"rehearsal: {prediction.message}")
            tried.append({**grip.record(), "reason": "rehearsal_failed",
                          "message": prediction.message, "rehearsed": prediction.record()})
            outcome = result.record(grips=tried, rehearsed_only=True)
            continue
        result = step.cell.execute(action)
        tried.append({**grip.record(), "reason": result.reason, "message": result.message,
                      **({"rehearsed": prediction.record()} if prediction else {})})
        outcome = result.record(grips=tried)
        # Only a seal that failed is the grip's fault; any other outcome ends the turn.
        if result.reason != "grip_failed":
            break
    assert result is not None  # the perceived point is always tried
    return result, outcome


# What a failed rehearsal counts as when no grip passes it: the reason a real motion would
# have failed with, so the step's retry (a new frame, a second look) follows as it would.
# Only an unreachable grip is the point's reach; every other prediction is a blocked path.
PREDICTED_FAILURE = {"unreachable": "unreachable"}


def rehearse_action(step: Step, entity: Entity, grip: grips.Grip, action: Action,
                    references: list[Reference]
                    ) -> tuple[Action, Prediction | None]:
    """Try the action on the believed parts before it runs (`predict`). An action that would
    come down on another part or release off the deposit is asked for once more, told why.
    The action to run and the last prediction (None without a rehearser); each try is a
    `rehearsal` event with what was believed, predicted and decided."""
    if step.job.rehearser is None or step.belief is None:
        return action, None
    prediction = predict(step, entity, grip, action)
    if prediction.reason in ASK_AGAIN:
        action = generate_action(step, entity, grip.point, references, prediction.message)
        enforce(action, entity, grip.point, step.info)
        prediction = predict(step, entity, grip, action, again=True)
    return action, prediction


# Predictions that the action module's answer causes (move_from or move_to): asked once more.
ASK_AGAIN = ("wrong_part", "off_deposit")


def predict(step: Step, entity: Entity, grip: grips.Grip, action: Action,
            again: bool = False) -> Prediction:
    """One rehearsal of the action: the cup must come down at move_from on the part it meets
    at the grip point (a cup coming down elsewhere would lift a neighbour), then the private
    world's verdict."""
    belief, rehearser = step.belief, step.job.rehearser
    assert belief is not None and rehearser is not None
    target = belief.target(entity, grip.point)
    under = belief.under(action.move_from)
    solids = beliefs.solids(belief.parts)
    colour = canonical(entity.color) if entity.color else None
    if (target is not None and under is not belief.under(grip.point)) or (
            target is None and under is not None and under.color != colour):
        met = under.label() if under is not None else "no believed part"
        prediction = Prediction(ok=False, reason="wrong_part", segment="descend",
                                message=f"the cup would come down on {met} at move_from "
                                        f"{[round(c, 3) for c in action.move_from]}, not on "
                                        f"{describe_part(entity)}")
    else:
        held = None if target is None else belief.parts.index(target)
        prediction = rehearser.rehearse(action, solids, held)
    decided = "go" if prediction.ok else "try the next grip"
    if prediction.reason in ASK_AGAIN and not again:
        decided = "ask the action module again"
    step.progress("rehearsal", rehearsal={
        "kind": "simulated", "simulated": prediction.record(), "grip": grip.record(),
        "action": action.model_dump(mode="json"), "decided": decided,
        "held": None if target is None else target.record(),
        "believed": [{**b.record(), "bottom_m": round(s.bottom_m, 4)}
                     for b, s in zip(belief.parts, solids, strict=True)]})
    return prediction


def check_presence(step: Step, entity: Entity, image: ImageInput, frame_sha: str) -> None:
    """Module 6: is the step's part in the image? PartMissing if not. With presence judged by
    perception no model is asked here: only a frame without the part's colour is missing."""
    if step.job.presence == "perception":
        assert image.rgb is not None
        if not _colour_in_view(image.rgb, image.heights, entity):
            raise PartMissing(f"{describe_part(entity)} is not in the camera image",
                              part=entity.model_dump(), frame_sha256=frame_sha)
        return
    target = {"name": entity.name, "color": entity.color, "type": entity.type}
    matching = step.call("matching", schema=Matching,
                         prompt=prompting.render("matching", components=describe_part(entity)),
                         images=[image], context={"components": [target]})
    if _names_part(matching.missing, entity):
        raise PartMissing(f"{describe_part(entity)} is not in the camera image",
                          part=entity.model_dump(), frame_sha256=frame_sha)


def _colour_in_view(rgb: np.ndarray, heights: np.ndarray | None, entity: Entity) -> bool:
    """Whether the product shows a region of the part's colour big enough to be a part."""
    return bool(scene_view(rgb, heights).candidates(entity.color, MIN_REGION_PX))


def locate(step: Step, entity: Entity, frame: Frame, image: ImageInput, marker: np.ndarray,
           previous: str | None = None) -> tuple[Keypoint, tuple[float, float]]:
    """Module 5: where the part is in the image, checked against the image, and its refinement.

    On a step's second attempt the prompt says why the first failed: a model asked the same
    question twice (temperature 0) would otherwise give the same wrong answer again."""
    height, width = frame.rgb.shape[:2]
    check = KeypointCheck(rgb=frame.rgb, heights=image.heights, color=entity.color,
                          name=entity.name, marker=marker)
    prompt = prompting.render("perception", name=entity.name, color=entity.color or "",
                              type=entity.type or "part", width=width, height=height)
    prompt = second_look(prompt, previous)
    target = {"name": entity.name, "color": entity.color, "type": entity.type}
    keypoint = step.call("perception", prompt=prompt, schema=Keypoint, images=[image],
                         context={"target": target}, check=check)
    assert check.refined is not None  # the check refined the answer it accepted
    return keypoint, check.refined


def second_look(prompt: Prompt, previous: str | None) -> Prompt:
    """The prompt of a step's second attempt, saying why the first failed."""
    if not previous:
        return prompt
    return replace(prompt, text=f"{prompt.text}\nThis is a second look: the first attempt at "
                   f"this step failed ({previous}).\n")


def retrieve(job: JobInput, text: str, entity: Entity) -> list[Reference]:
    """Module 3: the library's best chunks for the task, the step and its part."""
    if job.retriever is None:
        return []
    query = " ".join(w for w in (job.task, text, entity.color, entity.name) if w)
    return job.retriever(query, job.references_per_step)


def generate_action(step: Step, entity: Entity, point: tuple[float, float, float],
                    references: list[Reference], previous: str | None = None) -> Action:
    """Module 7: the primitive to run, checked against the cell's rules (`app.pipeline.rules`)."""
    info = step.info
    tool_height = info.marker_to_base[2]
    x, y, z = (round(c, 4) for c in point)
    dx, dy, dz = info.deposit
    prompt = prompting.render(
        "action", robot_card=info.robot_card, primitives=", ".join(info.primitives),
        step=step.text,
        entity=entity.model_dump_json(), x=x, y=y, z=z, tool_height=tool_height, dx=dx, dy=dy,
        dz=dz, knowledge=as_prompt_text(references) or "(none)")
    prompt = second_look(prompt, previous)
    context = {"entity": entity.model_dump(), "point_base": [x, y, z], "deposit": info.deposit,
               "tool_height": tool_height, "primitives": info.primitives}
    return step.call("action", prompt=prompt, schema=Action, context=context,
                     check=lambda action, _view: action_problem(action, entity, point, info))


def _names_part(names: list[str], entity: Entity) -> bool:
    """Whether a model's list names the part, as we named it or as the prompt described it
    ('lid', 'the blue lid', 'Blue lid')."""
    wanted = {entity.name.lower(), describe_part(entity).lower(),
              describe_part(entity).lower().removeprefix("the ")}
    return any(" ".join(n.lower().split()) in wanted for n in names)


def describe_part(entity: Entity) -> str:
    """The part in words for a prompt: 'the blue lid'."""
    return " ".join(w for w in ("the", entity.color, entity.name) if w)
