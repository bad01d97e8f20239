"""Episodic memory: list, search, read and forget the experiences jobs left behind."""

from __future__ import annotations

from fastapi import APIRouter, Query, Response
from pydantic import BaseModel

from app.api import pages
from app.api.deps import DbDep, RowId
from app.api.schemas import error_responses
from app.errors import BadInput
from app.store import memory as store
from app.store.tables import Experience

router = APIRouter(prefix="/memories", tags=["memories"])


class MemoryOut(BaseModel):
    """One experience: a finished step of a job, as later jobs of the robot recall it."""

    id: int
    job_id: str
    step_index: int
    robot: str
    signature: list[str]
    product: str
    part_name: str
    part_color: str | None
    part_type: str | None
    step_text: str
    status: str
    reason: str | None
    grip_offset: list[float] | None  # [along, across] the top face, fractions of half-sizes
    grip_offset_m: list[float] | None
    failed_grips: list[dict]
    answer: str | None
    created_at: float


def _out(row: Experience) -> MemoryOut:
    return MemoryOut(**{**row.model_dump(), "failed_grips": row.failed_grips or []})


@router.get("", response_model=list[MemoryOut], responses=error_responses(422))
def list_memories(db: DbDep, response: Response,
                  q: str | None = Query(None, max_length=200,
                                        description="words of the part, product, robot or "
                                                    "step"),
                  robot: str | None = Query(None, max_length=200),
                  limit: int = Query(100, ge=1, le=1000),
                  cursor: str | None = Query(None, max_length=200,
                                             description="X-Next-Cursor of the page before")
                  ) -> list[MemoryOut]:
    """Experiences, newest first, at most `limit` a page; a full page names the next in
    `X-Next-Cursor` (pass it as `?cursor=`)."""
    after = pages.read_cursor(cursor)
    before = None if after is None else (after[0], _row_id(after[1], cursor))
    rows = store.list_experiences(db, q, robot, limit, before)
    if len(rows) == limit:
        response.headers["X-Next-Cursor"] = pages.make_cursor(rows[-1].created_at,
                                                              str(rows[-1].id))
    return [_out(row) for row in rows]


def _row_id(text: str, cursor: str | None) -> int:
    """The experience id a cursor names."""
    if not text.isdigit():
        raise BadInput(f"cursor {str(cursor)[:40]!r} is not one this server gave")
    return int(text)


@router.get("/{memory_id}", response_model=MemoryOut, responses=error_responses(404, 422))
def get_memory(memory_id: RowId, db: DbDep) -> MemoryOut:
    """One experience, with the job it came from."""
    return _out(store.get_experience(db, memory_id))


@router.delete("/{memory_id}", status_code=204, response_class=Response,
               responses=error_responses(404, 422))
def delete_memory(memory_id: RowId, db: DbDep) -> Response:
    """Forget one experience: later jobs no longer recall it."""
    store.delete_experience(db, memory_id)
    return Response(status_code=204)
