"""Episodic memory for one job: the loop's `Memory` (recall) over the store, and the
experience each finished step leaves (remember).

A job runs with memory unless its `pipeline` option says `"memory": false`; then this object
is never made, so nothing is read or written. What an experience holds is read from the
step as the store has it (entity, outcome with its grips, reason), so steps the loop finished
and steps a person skipped are remembered alike.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from app.pipeline.memory import Recollection, signature
from app.pipeline.schemas import Entity, Plan
from app.store import memory as store
from app.store import queries as q
from app.store import questions
from app.store.db import Database
from app.store.tables import Experience, Step


@dataclass
class JobMemory:
    """Recall and remember for one job of one robot."""

    db: Database
    job_id: str
    robot: str
    signature: list[str] = field(default_factory=list)  # set once the plan is known

    def use_plan(self, plan: Plan) -> None:
        """Sign the product with the job's decoded plan."""
        self.signature = signature(plan)

    def recall(self, part: Entity, signature: list[str]) -> list[Recollection]:
        """The loop's Memory: past steps of this robot on this part, best first."""
        return [_recollection(row, similarity) for row, similarity in
                store.recall(self.db, self.robot, part.name, part.color, signature)]

    def recall_order(self, signature: list[str], steps: list[str]
                     ) -> tuple[str, list[str]] | None:
        """The loop's Memory: an order of these steps that worked on this product before."""
        return store.order_that_worked(self.db, self.robot, signature, steps)

    def remember(self, index: int) -> Experience | None:
        """Keep the finished step `index` as an experience; None for a step without a part,
        or one cancelled under way (a person's choice teaches nothing about the part)."""
        step = next((s for s in q.job_steps(self.db, self.job_id) if s.index == index), None)
        if step is None or not step.entity or not step.entity.get("name") \
                or step.status == "cancelled":
            return None
        return store.add_experience(self.db, **self._experience(step))

    def _experience(self, step: Step) -> dict[str, Any]:
        """The experience's fields from the stored step."""
        entity, grips = step.entity or {}, (step.outcome or {}).get("grips") or []
        sealed = [g for g in grips if g.get("reason") not in ("grip_failed", "rehearsal_failed")]
        grip = sealed[-1] if sealed and step.status == "succeeded" else None
        return {"job_id": self.job_id, "step_index": step.index, "robot": self.robot,
                "signature": self.signature, "product": ", ".join(self.signature),
                "part_name": entity["name"], "part_color": entity.get("color"),
                "part_type": entity.get("type"), "step_text": step.text,
                "status": step.status, "reason": step.reason,
                "grip_offset": grip and grip.get("offset"),
                "grip_offset_m": grip and grip.get("offset_m"),
                "failed_grips": [{k: g.get(k) for k in ("source", "point", "offset", "reason",
                                                        "message")}
                                 for g in grips if g.get("reason") == "grip_failed"],
                "answer": self._answer(step.index)}

    def _answer(self, index: int) -> str | None:
        """What a person answered last about this step ('expired' when nobody did in time)."""
        answered = [p for p in questions.list_prompts(self.db, self.job_id)
                    if p.step_index == index and (p.answer or p.status == "expired")]
        if not answered:
            return None
        last = answered[-1]
        return "expired" if last.status == "expired" else (last.answer or {}).get("choice")


def _recollection(row: Experience, similarity: float) -> Recollection:
    """A stored experience as the loop reads it."""
    return Recollection(id=row.id or 0, job_id=row.job_id, similarity=round(similarity, 3),
                        status=row.status, reason=row.reason, grip_offset=row.grip_offset,
                        failed_grips=len(row.failed_grips or []), answer=row.answer)
