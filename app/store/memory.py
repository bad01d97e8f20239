"""Episodic memory in the store: experiences of finished steps, recalled by robot and part.

An experience (`tables.Experience`) is written once per finished step of a job that runs with
memory on (`app/jobs/memory.py` decides what goes in). Recall for a new step takes the same
robot and part (name and colour, as the plan has them) and ranks by how alike the products
are (Jaccard over their signatures), then by recency. The API lists, searches and deletes.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import and_, func, literal, or_, tuple_
from sqlmodel import col, select

from app.errors import NotFound
from app.store.engines import Database
from app.store.event_log import add_event
from app.store.retry import make_restart_safe
from app.store.shared import clock, get_row
from app.store.tables import Experience

RECALL_CANDIDATES = 200  # the newest experiences of a part that recall ranks


def add_experience(db: Database, **fields: Any) -> Experience:
    """Store one experience and say so in its job's log (`memory.stored`)."""
    with db.write() as s:
        row = Experience(created_at=clock(s), **fields)
        s.add(row)
        s.flush()
        add_event(s, row.job_id, "memory.stored", {"step": row.step_index, "memory_id": row.id,
                                                   "part": row.part_name,
                                                   "grip_offset": row.grip_offset})
        s.refresh(row)
        return row


def jaccard(a: list[str], b: list[str]) -> float:
    """How alike two signatures are: shared words over all words (1.0 for two empty ones)."""
    sa, sb = set(a), set(b)
    return 1.0 if not sa | sb else len(sa & sb) / len(sa | sb)


def recall(db: Database, robot: str, part_name: str, part_color: str | None,
           signature: list[str], limit: int = 10) -> list[tuple[Experience, float]]:
    """Experiences of this robot on this part, most similar product first, then newest."""
    colour = func.lower(col(Experience.part_color)) == (part_color or "").lower()
    if not part_color:
        colour = col(Experience.part_color).is_(None) | (col(Experience.part_color) == "")
    with db.read() as s:
        rows = list(s.exec(
            select(Experience)
            .where(Experience.robot == robot,
                   func.lower(col(Experience.part_name)) == part_name.lower(), colour)
            .order_by(col(Experience.created_at).desc(), col(Experience.id).desc())
            .limit(RECALL_CANDIDATES)))
    ranked = sorted(((r, jaccard(r.signature, signature)) for r in rows),
                    key=lambda pair: (-pair[1], -pair[0].created_at, -(pair[0].id or 0)))
    return ranked[:limit]


def order_that_worked(db: Database, robot: str, signature: list[str], steps: list[str]
                      ) -> tuple[str, list[str]] | None:
    """The newest job of this robot on a product of this signature whose every step
    succeeded and whose steps are `steps` in some order: its id and its order."""
    with db.read() as s:
        rows = list(s.exec(
            select(Experience).where(Experience.robot == robot)
            .order_by(col(Experience.created_at).desc(), col(Experience.id).desc())
            .limit(RECALL_CANDIDATES)))
    by_job: dict[str, list[Experience]] = {}  # newest job first (dicts keep order)
    for row in rows:
        if sorted(row.signature or []) == sorted(signature):
            by_job.setdefault(row.job_id, []).append(row)
    for job_id, done in by_job.items():
        done.sort(key=lambda r: r.step_index)
        texts = [r.step_text for r in done]
        if all(r.status == "succeeded" for r in done) and sorted(texts) == sorted(steps):
            return job_id, texts
    return None


def _like(text: str) -> str:
    """A LIKE pattern that matches `text` anywhere, its own % and _ taken literally."""
    escaped = text.replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_")
    return f"%{escaped}%"


def _words(column: Any) -> Any:
    """The column in lower case with its punctuation as spaces (so "cell." is the word cell)."""
    out = func.lower(col(column))
    for mark in ".,;:()":
        out = func.replace(out, mark, " ")
    return out


def _matches(text: str) -> Any:
    """Every word of `text` a whole word of the part's name, colour or type, the robot or the
    step's text (so "lid" finds the lids, not every row that merely holds the letters), or
    `text` the whole product signature ("blue lid, gray case, green cell"): its words alone
    would match every part of the product."""
    words = []
    for word in text.lower().split():
        pattern = f"% {_like(word).strip('%')} %"
        words.append(or_(*((literal(" ") + _words(c) + literal(" ")).like(pattern, escape="\\")
                           for c in (Experience.part_name, Experience.part_color,
                                     Experience.part_type, Experience.robot,
                                     Experience.step_text))))
    return or_(and_(*words), func.lower(col(Experience.product)) == text.strip().lower())


def list_experiences(db: Database, text: str | None = None, robot: str | None = None,
                     limit: int = 100, before: tuple[float, int] | None = None
                     ) -> list[Experience]:
    """Experiences newest first; `text` narrows them (`_matches`); `before`
    (created_at, id): the page after that experience."""
    query = select(Experience)
    if before is not None:
        query = query.where(tuple_(Experience.created_at, Experience.id) < tuple_(*before))
    if robot:
        query = query.where(Experience.robot == robot)
    if text and text.split():
        query = query.where(_matches(text))
    with db.read() as s:
        return list(s.exec(query.order_by(col(Experience.created_at).desc(),
                                          col(Experience.id).desc()).limit(limit)))


def get_experience(db: Database, memory_id: int) -> Experience:
    """One experience; NotFound if there is none with this id."""
    return get_row(db, Experience, memory_id, "memory")


def delete_experience(db: Database, memory_id: int) -> None:
    """Forget one experience; NotFound if there is none with this id."""
    with db.write() as s:
        row = s.get(Experience, memory_id)
        if row is None:
            raise NotFound(f"no memory {memory_id}")
        s.delete(row)


make_restart_safe(globals())  # a PostgreSQL restart costs a retry, not an error
