"""The grip choice of a step: which grips to try (the cup's: remembered, perceived, searched;
the jaws': the feasible grasps, app/pipeline/tool_choice.py) and the action at each in turn,
rehearsed first when the job rehearses, until the cup seals or the jaws hold."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from app.pipeline import grips
from app.pipeline.cell import ActionResult
from app.pipeline.job import Step, describe_part
from app.pipeline.knowledge import Reference
from app.pipeline.memory import Recollection, remembered_grip
from app.pipeline.modules import generate_action
from app.pipeline.rehearse import PREDICTED_FAILURE, rehearse_action
from app.pipeline.rules import enforce
from app.pipeline.schemas import Entity
from app.pipeline.sensing import Sensed
from app.pipeline.tool_choice import GraspPlan, grasp_grips, plan_grasps
from app.vision.scene import view as scene_view

# Failures after which the next grip is tried: the cup's seal that failed; for the jaws also a
# grasp the arm cannot reach along its line (found before the arm moves).
NEXT_GRIP = {"suction": {"grip_failed"}, "parallel_jaw": {"grip_failed", "unreachable"}}


def grip_candidates(step: Step, entity: Entity, sensed: Sensed, refined: tuple[float, float],
                    point: tuple[float, float, float], recalled: list[Recollection] | None
                    ) -> tuple[Iterator[grips.Grip], GraspPlan | None]:
    """The grips to try for this step and, for a robot with jaws, its grasp plan. The jaws'
    feasible grasps; else (none, and the robot has the cup too) the cup's: a remembered grip,
    the perceived point, the search, the top face measured once, when a grip needs it."""
    frame, pose, info = sensed.frame, sensed.pose, step.info
    plan = plan_grasps(step, entity, sensed, point)
    if plan is not None and (plan.feasible() or "suction" not in info.tools):
        return grasp_grips(plan, step, refined, point), plan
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
    return grips.candidates(perceived, remembered, locate), plan


def change_why(tool: str, grip: grips.Grip, plan: GraspPlan | None) -> str:
    """Why a step took the tool it changed to, in words for its outcome."""
    if tool == "parallel_jaw" and grip.grasp is not None:
        return f"the jaws can take it: {grip.grasp.width * 100:.1f} cm across them"
    if plan is not None and not plan.feasible():
        return f"the jaws cannot take it: {plan.reason()}"
    return f"the action module chose the {tool}"


def jaw_words(plan: GraspPlan | None, grip: grips.Grip) -> dict[str, Any]:
    """The jaws' grasp at `grip` (or why there is none) for the action module; nothing for a
    robot without jaws, whose action module is asked as it always was."""
    if plan is None:
        return {}
    return {"grasp": grip.grasp, "jaw_problem": None if grip.grasp else plan.reason()}


def grip_in_turn(step: Step, entity: Entity, references: list[Reference],
                 previous: str | None, tries: Iterator[grips.Grip],
                 plan: GraspPlan | None = None) -> tuple[ActionResult, dict[str, Any]]:
    """Run the step's action at each grip in turn until the cup seals or the jaws hold; the
    last result and the outcome, which lists every grip tried (point, offset, why it was
    tried, how it went), the tool and, for the jaws, the grasp plan. With no grasp to try
    the result is `no_grasp`, saying why, and nothing moved.

    With a rehearser, each action is first tried in the private world (`rehearse_action`); a
    grip whose rehearsal fails is passed over without moving the arm. When every grip fails
    there, the result is the last prediction's failure (no motion ran), and the step looks
    again from a new frame like after any failure of the perceived point."""
    hooks, tried = step.hooks, []
    result, outcome = None, {}
    extra = {} if plan is None else {"grasps": plan.record()}
    for grip in tries:
        if result is not None and result.reason == "grip_failed":
            step.progress("outcome", outcome=outcome)  # the failed seal, before the next try
        action = generate_action(step, entity, grip.point, references, previous,
                                 **jaw_words(plan, grip))
        step.progress("action", action=action.model_dump(mode="json"))
        hooks.check_halt()
        hooks.check_cancel()
        # The last gate: nothing else moves (the jaws: only at the grasp scored).
        enforce(action, entity, grip.point, step.info, grip.grasp)
        action, prediction = rehearse_action(step, entity, grip, action, references)
        if prediction is not None and not prediction.ok:
            result = ActionResult(ok=False,
                                  reason=PREDICTED_FAILURE.get(prediction.reason, "no_path"),
                                  message=f"rehearsal: {prediction.message}")
            tried.append({**grip.record(), "reason": "rehearsal_failed",
                          "message": prediction.message, "rehearsed": prediction.record()})
            outcome = result.record(grips=tried, rehearsed_only=True, tool=action.tool,
                                    **extra)
            continue
        result = step.cell.execute(action)
        if result.tool_change is not None:  # say why the tool had to change for this part
            result.tool_change["why"] = change_why(action.tool, grip, plan)
            step.tool_changes.append(result.tool_change)
        tried.append({**grip.record(), "reason": result.reason, "message": result.message,
                      **({"rehearsed": prediction.record()} if prediction else {})})
        changes = {"tool_changes": step.tool_changes} if step.tool_changes else {}
        outcome = result.record(grips=tried, tool=action.tool, **changes, **extra)
        # Only a failed hold is the grip's fault; any other outcome ends the turn.
        if result.reason not in NEXT_GRIP[action.tool]:
            break
    if result is None:  # only the jaws may have nothing to try: no feasible grasp
        assert plan is not None  # the cup's perceived point is always tried
        result = ActionResult(ok=False, reason="no_grasp", message=(
            f"the parallel jaws cannot take {describe_part(entity)}: {plan.reason()}"))
        outcome = result.record(grips=[], tool=None, **extra)
    return result, outcome

