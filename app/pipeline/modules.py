"""The model-backed modules of a step, each one call through the recorder: the plan from the
drawing (2), the knowledge (3), the entity (4), where it is (5), whether it is there (6) and
the action (7). Every answer is checked before the loop uses it."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from app.errors import PartMissing
from app.llm.base import ImageInput
from app.llm.recorder import ModuleCaller, Prompt
from app.pipeline import prompting
from app.pipeline.cell import CellInfo, Frame
from app.pipeline.job import JobInput, Step, describe_part
from app.pipeline.keypoint_check import MIN_REGION_PX, KeypointCheck
from app.pipeline.knowledge import Reference, as_prompt_text
from app.pipeline.plan_entities import entity_from_plan
from app.pipeline.rules import action_problem, grasp_problem
from app.pipeline.schemas import Action, Entity, Grasp, Keypoint, Matching, Plan
from app.vision.scene import view as scene_view


def decode_plan(job: JobInput, caller: ModuleCaller, prompt: Prompt | None = None) -> Plan:
    """Module 2: the drawing and the task become a plan (asked with `prompt` instead of the
    goal prompt when given: the re-ask with the drawing's evidence, app/pipeline/plan_check.py)."""
    prompt = prompt or prompting.render("goal", task=job.task)

    def check(plan: Plan, _view: Any) -> str | None:
        if not plan.disassembly_steps:
            return "the plan has no disassembly steps"
        if len(plan.colors) != len(plan.components):
            return "components and colors must have the same length"
        return None

    return caller.call(module="goal", model_id=job.models["goal"], prompt=prompt, schema=Plan,
                       images=[job.cad], context={"task": job.task}, check=check)


def step_entity(step: Step) -> Entity:
    """Module 4: the step's object, from the plan when the job says so, else from the module."""
    if step.job.entities == "plan" and step.plan is not None:
        entity = entity_from_plan(step.plan, step.text)
        if entity is not None:
            return entity
    return step.call("entity", **entity_request(step.text))


def entity_request(text: str) -> dict[str, Any]:
    """The entity module's call for a step's text: it reads nothing else, so the next step's
    call can be sent while this one runs (app/pipeline/lookahead.py)."""
    return {"prompt": prompting.render("entity", step=text), "schema": Entity,
            "context": {"step": text}}


def retrieve(job: JobInput, text: str, entity: Entity) -> list[Reference]:
    """Module 3: the library's best chunks for the task, the step and its part."""
    if job.retriever is None:
        return []
    query = " ".join(w for w in (job.task, text, entity.color, entity.name) if w)
    return job.retriever(query, job.references_per_step)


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


def generate_action(step: Step, entity: Entity, point: tuple[float, float, float],
                    references: list[Reference], previous: str | None = None,
                    grasp: Grasp | None = None, jaw_problem: str | None = None) -> Action:
    """Module 7: the primitive to run, checked against the cell's rules (`app.pipeline.rules`).
    `grasp` is the jaws' scored grasp at this grip (or `jaw_problem` why there is none)."""
    return step.call("action", **action_request(step, entity, point, references, previous,
                                                grasp, jaw_problem))


def action_request(step: Step, entity: Entity, point: tuple[float, float, float],
                   references: list[Reference], previous: str | None = None,
                   grasp: Grasp | None = None, jaw_problem: str | None = None
                   ) -> dict[str, Any]:
    """The action module's call at `point`: prompt, schema, inputs and the rules' check."""
    info = step.info
    tool_height = info.marker_to_base[2]
    x, y, z = (round(c, 4) for c in point)
    dx, dy, dz = info.deposit
    prompt = prompting.render(
        "action", robot_card=info.robot_card, primitives=", ".join(info.primitives),
        step=step.text, tools=tools_text(info), grasp=grasp_text(info, grasp, jaw_problem),
        entity=entity.model_dump_json(), x=x, y=y, z=z, tool_height=tool_height, dx=dx, dy=dy,
        dz=dz, knowledge=as_prompt_text(references) or "(none)")
    prompt = second_look(prompt, previous)
    context = {"entity": entity.model_dump(), "point_base": [x, y, z], "deposit": info.deposit,
               "tool_height": tool_height, "primitives": info.primitives,
               "tools": info.tools, "grasp": None if grasp is None else grasp.model_dump()}
    return {"prompt": prompt, "schema": Action, "context": context,
            "check": lambda action, _view: action_problem(action, entity, point, info)
            or grasp_problem(action, grasp)}


def tools_text(info: CellInfo) -> str:
    """The robot's tools and what each needs, for the action prompt."""
    words = {"suction": "suction (a vacuum cup on the part's top face; it seals on a flat top)"}
    if info.jaw is not None:
        jaw = info.jaw
        words["parallel_jaw"] = (f"parallel_jaw (two fingers that open {jaw.stroke * 100:g} cm "
                                 f"and reach {jaw.finger_length * 100:g} cm down beside the "
                                 "part; they need a part narrower than that across them, "
                                 "thick enough to hold, and room beside it for the fingers)")
    return "; ".join(words.get(t, t) for t in info.tools)


def grasp_text(info: CellInfo, grasp: Grasp | None, jaw_problem: str | None) -> str:
    """The jaws' grasp the camera's belief allows (or why there is none), for the prompt."""
    if info.jaw is None:
        return "The robot has no jaws: use the tool above."
    if grasp is None:
        return f"No grasp for the jaws fits this part: {jaw_problem or 'none was scored'}."
    return (f"A grasp for the jaws, checked against the believed neighbours: close along yaw "
            f"{grasp.yaw:.4f} rad (base frame), the part {grasp.width:.4f} m across them, "
            f"fingertips at z {grasp.z:.4f}; give it as grasp with tool parallel_jaw.")


def _names_part(names: list[str], entity: Entity) -> bool:
    """Whether a model's list names the part, as we named it or as the prompt described it
    ('lid', 'the blue lid', 'Blue lid')."""
    wanted = {entity.name.lower(), describe_part(entity).lower(),
              describe_part(entity).lower().removeprefix("the ")}
    return any(" ".join(n.lower().split()) in wanted for n in names)

