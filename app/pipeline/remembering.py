"""Episodic memory in the loop (app/pipeline/memory.py holds the store's side): the order that
worked before, the part a person always skips, and what this robot did on this part."""

from __future__ import annotations

from app.errors import PartMissing
from app.pipeline.job import JobHooks, JobInput, Step
from app.pipeline.memory import Recollection, always_skipped, signature
from app.pipeline.schemas import Entity, Plan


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


def recall(step: Step, entity: Entity) -> list[Recollection] | None:
    """Past steps of this robot on this part, best first; None when the job runs without
    memory (or has no plan to sign the product with)."""
    if step.job.memory is None or step.plan is None:
        return None
    return step.job.memory.recall(entity, signature(step.plan))

