"""Rehearsal inside a step: each pick checked against the belief of what rests on what
(app/pipeline/belief.py) and, with a rehearser, tried in a private world before the arm
moves. A part on top that a later step removes moves that step ahead (`Reorder`)."""

from __future__ import annotations

from typing import Any

from app.errors import PartMissing, Reorder
from app.pipeline import belief as beliefs
from app.pipeline import grips
from app.pipeline.cell import Prediction
from app.pipeline.job import Step, describe_part
from app.pipeline.knowledge import Reference
from app.pipeline.modules import generate_action
from app.pipeline.rules import enforce
from app.pipeline.schemas import Action, Entity
from app.pipeline.sensing import Sensed
from app.vision.colors import canonical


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
    if prediction.reason in ASK_AGAIN:  # asked as before, with the same grasp for the jaws
        jaws = {} if grip.grasp is None else {"grasp": grip.grasp}
        action = generate_action(step, entity, grip.point, references, prediction.message,
                                 **jaws)
        enforce(action, entity, grip.point, step.info, grip.grasp)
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
        tool = "jaws" if action.tool == "parallel_jaw" else "cup"
        prediction = Prediction(ok=False, reason="wrong_part", segment="descend",
                                message=f"the {tool} would come down on {met} at move_from "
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

