"""Calls asked ahead (job option `pipeline.lookahead`). While a remote perception model is asked
where the step's part is, the action module is asked for the point the symbolic locator
predicts, so a step's two model calls take the time of one; in the paper's layout the next
step's entity call goes out while a step runs.

The prediction is the offline perception's answer checked and refined like a model's
(`KeypointCheck`): a model pointing anywhere on the same top face refines to the same pixel,
so the action request comes out identical and its answer is taken (app/llm/ahead.py). Any
other answer changes the request, and the action is asked again at perception's point; the
early answer is recorded as not used. Early answers pass the same checks as any other.
"""

from __future__ import annotations

from app.errors import PartNotFound
from app.llm.images import Prepared
from app.llm.recorder import ModuleCaller
from app.llm.symbolic.perception import locate as symbolic_locate
from app.pipeline import geometry
from app.pipeline.grip_choice import grip_candidates, jaw_words
from app.pipeline.job import JobInput, Step
from app.pipeline.keypoint_check import KeypointCheck
from app.pipeline.knowledge import Reference
from app.pipeline.memory import Recollection
from app.pipeline.modules import action_request, entity_request
from app.pipeline.schemas import Entity, Keypoint, Plan
from app.pipeline.sensing import Sensed


def wanted(job: JobInput, caller: ModuleCaller, module: str = "action") -> bool:
    """Whether this job asks `module` ahead: "on", "off", or "auto" (the default): when its
    model is served over the network (a symbolic answer takes no time to wait for)."""
    if job.lookahead != "auto" or module not in job.models:
        return job.lookahead == "on" and module in job.models
    provider, _ = caller.registry.resolve(job.models[module])
    return "probe" in provider.abilities


def ask_entity_ahead(job: JobInput, caller: ModuleCaller, plan: Plan, index: int) -> None:
    """In the paper's layout (an entity call every step), step `index`'s entity call sent
    while the step before runs: it reads the step's text alone. A plan reordered or amended
    since gives that step another text, and the early answer is not used."""
    if job.entities != "per_step" or index >= len(plan.disassembly_steps) \
            or not wanted(job, caller, "entity"):
        return
    caller.ask_ahead(module="entity", model_id=job.models["entity"], step_index=index,
                     **entity_request(plan.disassembly_steps[index]))


def predicted_pixel(entity: Entity, sensed: Sensed) -> tuple[float, float] | None:
    """Where the offline locator finds the part, refined as a model's answer would be; None
    when it finds nothing acceptable."""
    frame, heights = sensed.frame, sensed.heights
    target = {"name": entity.name, "color": entity.color, "type": entity.type}
    try:
        keypoint = Keypoint(**symbolic_locate(frame.rgb, target, heights=heights))
    except PartNotFound:
        return None
    h, w = frame.rgb.shape[:2]
    check = KeypointCheck(rgb=frame.rgb, heights=heights, color=entity.color, name=entity.name,
                          marker=sensed.marker)
    if check(keypoint, Prepared(images=[], sent_size=(w, h), original_size=(w, h))):
        return None
    return check.refined


def ask_action_ahead(step: Step, entity: Entity, sensed: Sensed, references: list[Reference],
                     previous: str | None, recalled: list[Recollection] | None) -> None:
    """Send the action request of the step's first grip at the predicted point, if wanted."""
    if not wanted(step.job, step.caller):
        return
    refined = predicted_pixel(entity, sensed)
    if refined is None:
        return
    point = geometry.pixel_to_base(refined[0], refined[1], sensed.frame, step.info, sensed.pose)
    tries, plan = grip_candidates(step, entity, sensed, refined, point, recalled)
    grip = next(tries, None)
    if grip is None:
        return
    step.caller.ask_ahead(module="action", model_id=step.job.models["action"],
                          step_index=step.index,
                          **action_request(step, entity, grip.point, references, previous,
                                           **jaw_words(plan, grip)))
