"""One step of the loop, from its entity to the verified result: the attempts, the retries a
wrong point earns, the rehearsal's reorders, and how the step ends (succeeded, skipped,
failed, stopped, waiting for a person)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from app.errors import (
    ActFlexError,
    Cancelled,
    InvalidModelOutput,
    MotionFailed,
    PartMissing,
    PartNotFound,
    PauseRequested,
    Reorder,
    SafetyStop,
    StepSkipped,
    StoreError,
    WorkerStopping,
)
from app.pipeline import belief as beliefs
from app.pipeline import geometry
from app.pipeline.grip_choice import grip_candidates, grip_in_turn
from app.pipeline.job import JobInput, Step, describe_part, image_input
from app.pipeline.knowledge import Reference, forbidding_rule
from app.pipeline.lookahead import ask_action_ahead
from app.pipeline.memory import Recollection, summary
from app.pipeline.modules import check_presence, locate, retrieve, step_entity
from app.pipeline.rehearse import rehearse_pick, unseen
from app.pipeline.remembering import recall, skipped_by_habit
from app.pipeline.schemas import Entity, Keypoint, Plan
from app.pipeline.sensing import Sensed, prepare
from app.pipeline.verify import Verdict, verify

# Attempts of one step: the first try and one more (sense, perceive and plan again), then the
# step policy or a person. A retry follows a failed verification, a perception answer that
# never passed the image check, and a motion that failed because of the perceived point.
VERIFY_ATTEMPTS = 2
# Motion failures that a wrong perceived point causes (the grip pose out of reach or blocked);
# grip_failed and dropped are the cup's, and verification judges those.
POINT_FAILURES = {"unreachable", "no_path"}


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
    except Cancelled:
        hooks.step_finished(index, "cancelled", reason="cancelled")  # not a failure
        raise
    except ActFlexError as exc:
        hooks.step_finished(index, "failed", reason=exc.reason, error=str(exc))
        if isinstance(exc, MotionFailed) and job.on_motion_failure == "continue":
            return False
        raise
    hooks.step_finished(index, "succeeded", **fields)
    return True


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


@dataclass
class Located:
    """Where a step found its part this attempt: the frame, the answer and the point."""

    sensed: Sensed
    frame_sha: str
    keypoint: Keypoint
    refined: tuple[float, float]  # the checked pixel
    point: tuple[float, float, float]  # in the robot's base frame


def act_once(step: Step, entity: Entity, references: list[Reference],
             previous: str | None = None, recalled: list[Recollection] | None = None
             ) -> tuple[dict[str, Any], Verdict]:
    """Sense, find the part, act, and check the result from new images."""
    cell = step.cell
    found = sense_and_locate(step, entity, previous, ahead=lambda sensed: ask_action_ahead(
        step, entity, sensed, references, previous, recalled))
    sensed, refined, point = found.sensed, found.refined, found.point
    rehearsal = rehearse_pick(step, entity, sensed, point)
    deposit_before = cell.sense("deposit") if "deposit" in step.info.views else None
    tries, grasp_plan = grip_candidates(step, entity, sensed, refined, point, recalled)
    result, outcome = grip_in_turn(step, entity, references, previous, tries, grasp_plan)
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
    verdict = verify(refined, entity.color, sensed.frame, step.after,
                     deposit_before, cell.sense("deposit") if deposit_before else None,
                     table_rgb=sensed.table_rgb)
    if step.belief is not None:
        step.belief.remove(entity, point, verdict.as_dict())
    return {"outcome": outcome, "frame_sha256": found.frame_sha}, verdict


def sense_and_locate(step: Step, entity: Entity, previous: str | None,
                     ahead: Callable[[Sensed], None] | None = None) -> Located:
    """A new frame, the part's presence in it, and its point in the base frame (modules 5-6);
    PartMissing (or a Reorder) when the part is not in view. `ahead` is given the frame just
    before perception is asked (the action asked ahead, app/pipeline/lookahead.py)."""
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
    if ahead is not None:
        ahead(sensed)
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
    return Located(sensed, frame_sha, keypoint, refined, point)

