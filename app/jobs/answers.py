"""A person's part in a job: the question a missing part raises, and acting on the answer."""

from __future__ import annotations

from typing import Any

from app.errors import PartMissing
from app.jobs.hooks import StoreHooks
from app.sim.cell import SimCell
from app.store import queries as q
from app.store import questions
from app.store.db import Database
from app.store.tables import Job


def missing_question(part: dict, kind: str = "missing_part") -> str:
    """The question a missing (or lost) part raises, in plain words."""
    if kind == "unplanned_part":
        colour = part.get("color") or "unknown"
        return (f"The camera sees something {colour} on the product that the plan does not "
                "name (the region is marked on the frame), and the next steps may lie under "
                f"it. Answer 'remove' to add a step that removes the {colour} part first, "
                "'ignore' to go on with the plan as it is, or 'abort' to stop the job.")
    what = questions.part_words(part)
    problem = (f"I cannot see {what} in the work cell." if kind == "missing_part" else
               f"I tried twice, but {what} did not end up in the deposit.")
    return (f"{problem} Please put it in its place and answer 'placed' so I look again, "
            "'skip' to go on without this step, or 'abort' to stop the job.")


def still_missing(db: Database, job_id: str, step: int) -> str:
    """'Still missing' when a person answered 'placed' for this step and the part is not
    there: the same question again would read as if the answer was lost."""
    placed = sum(1 for p in questions.list_prompts(db, job_id)
                 if p.step_index == step and (p.answer or {}).get("choice") == "placed")
    if not placed:
        return ""
    times = "once" if placed == 1 else f"{placed} times"
    return f"Still missing: you answered 'placed' {times}, but I still cannot find it. "


def waiting_step(db: Database, job_id: str) -> int:
    """The step the loop stopped at (the one marked waiting)."""
    return next(s.index for s in q.job_steps(db, job_id) if s.status == "waiting")


def apply_answer(db: Database, job: Job, owner: str, cell: SimCell, hooks: StoreHooks) -> None:
    """Act on the answer that resumed this job (a person's, or the skip an expired prompt's
    policy gave): skip the step, or (in the simulated cell, when asked to) put the missing part
    back as the person would have."""
    prompt = questions.take_answer(db, job.id, owner)
    if prompt is None or prompt.answer is None:
        return
    if prompt.status == "expired":  # nobody answered and the policy is skip: say so
        hooks.step_finished(prompt.step_index, "skipped", reason="prompt_timeout",
                            error=questions.timeout_message(prompt, "skip"))
    elif prompt.kind == "unplanned_part":
        unplanned_answer(db, job, owner, prompt)
    elif prompt.answer["choice"] == "skip":
        hooks.step_finished(prompt.step_index, "skipped", reason="skipped_by_human",
                            error=f"skipped on answer to prompt {prompt.id}")
    elif prompt.answer["choice"] == "placed" and prompt.answer.get("simulate"):
        part = prompt.part or {}
        with cell.motion.unpaced():  # the person's doing, not the arm's: no wait for it
            placed = cell.place_missing([k for k in (part.get("name"), part.get("type")) if k])
        q.add_job_event(db, job.id, "scene.part_placed", {"prompt_id": prompt.id,
                                                          "parts": placed})


def unplanned_answer(db: Database, job: Job, owner: str, prompt: Any) -> None:
    """'remove': a step that removes the part goes in before the step that waited (the part
    joins the plan's components, so the step's entity has its colour); 'ignore' (or a prompt
    that expired under the skip policy): the colour is not asked about again."""
    plan = dict(job.plan or {})
    colour = (prompt.part or {}).get("color") or "unknown"
    if prompt.answer["choice"] == "ignore":
        q.update_plan(db, job.id, owner, {"ignored_colours": sorted(
            {*plan.get("ignored_colours", []), colour})})
        job.plan = q.get_job(db, job.id).plan  # the run that follows reads this row
        return
    index = prompt.step_index
    steps = list(plan.get("disassembly_steps", []))
    steps.insert(index, f"Remove the {colour} part")
    added = [i + 1 if i >= index else i for i in plan.get("added_from_camera", [])] + [index]
    q.update_plan(db, job.id, owner, {"components": [*plan.get("components", []), "part"],
                                      "colors": [*plan.get("colors", []), colour]})
    q.amend_steps(db, job.id, owner, steps, index, {
        "added_steps": [index], "added_from_camera": sorted(added),
        "why": f"a person answered 'remove' to prompt {prompt.id}: the {colour} region "
               "is a part to take off first"})
    job.plan = q.get_job(db, job.id).plan


def ask_about(db: Database, job_id: str, owner: str, exc: PartMissing, timeout_s: float) -> None:
    """Park the job with a question about the part the loop could not find or deposit."""
    step = waiting_step(db, job_id)
    questions.ask_human(db, job_id, owner, step_index=step, kind=exc.kind,
                      question=still_missing(db, job_id, step) + missing_question(exc.part,
                                                                                  exc.kind),
                      part=exc.part, frame_sha256=exc.frame_sha256, timeout_s=timeout_s)

