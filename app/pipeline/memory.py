"""Episodic memory as the loop sees it: what it may ask (`Memory.recall`) and what it uses.

The store keeps one experience per finished step (app/store/memory.py; the jobs layer writes
it, `app/jobs/memory.py`); the loop only reads, through this protocol, so it never touches the
store. A product is known by its signature: the sorted, distinct "colour name" words of the
decoded plan's components ("blue lid", "gray case", "green cell"), which a drawing of the same
product decodes to again whatever its placement; similar products share most of it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from app.pipeline.schemas import Entity, Plan


@dataclass
class Recollection:
    """One past step of this robot on this part, ranked for the step at hand."""

    id: int
    job_id: str
    similarity: float  # Jaccard of the product signatures, 0..1
    status: str  # how that step ended: succeeded, failed, skipped
    reason: str | None
    grip_offset: list[float] | None  # the grip that sealed, [along, across] (grips.py)
    failed_grips: int
    answer: str | None  # what a person answered about that step, if anyone did


class Memory(Protocol):
    """Past experiences of the job's robot, best first."""

    def recall(self, part: Entity, signature: list[str]) -> list[Recollection]: ...

    def recall_order(self, signature: list[str], steps: list[str]
                     ) -> tuple[str, list[str]] | None:
        """The job id and the order of the newest job on this product that ran these steps
        and succeeded in every one; None when none did."""


def signature(plan: Plan) -> list[str]:
    """The product's signature from its decoded plan (see the module's docstring)."""
    words = []
    for index, name in enumerate(plan.components):
        colour = plan.colors[index] if index < len(plan.colors) else ""
        words.append(" ".join(f"{colour} {name}".lower().split()))
    return sorted(set(words))


def remembered_grip(recalled: list[Recollection]) -> Recollection | None:
    """The best-ranked past step whose grip sealed and whose part reached the deposit."""
    return next((r for r in recalled if r.status == "succeeded" and r.grip_offset), None)


# A person must have skipped a missing part this often, and never answered otherwise, before
# a job skips it without asking: once could be chance.
MIN_SKIPS = 2


def always_skipped(recalled: list[Recollection]) -> bool:
    """Whether a person, each time they were asked about this part, said skip, and did so
    at least MIN_SKIPS times (steps nobody was asked about do not count)."""
    asked = [r.answer for r in recalled if r.answer]
    return len(asked) >= MIN_SKIPS and all(answer == "skip" for answer in asked)


def summary(recalled: list[Recollection]) -> dict:
    """What the step's outcome says about what memory offered."""
    best = remembered_grip(recalled)
    return {"recalled": len(recalled),
            "grip_from": None if best is None else {"memory_id": best.id, "job_id": best.job_id,
                                                    "offset": best.grip_offset},
            "always_skipped": always_skipped(recalled)}
