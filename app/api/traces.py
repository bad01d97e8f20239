"""One trace row by id."""

from __future__ import annotations

from fastapi import APIRouter

from app.api.deps import DbDep, RowId
from app.api.schemas import TraceRecord, error_responses
from app.store import queries as q

router = APIRouter(prefix="/traces", tags=["trace"])


@router.get("/{call_id}", response_model=TraceRecord, responses=error_responses(404, 422))
def get_trace(call_id: RowId, db: DbDep) -> TraceRecord:
    """One model call: prompt, images, raw answer, parsed JSON, validation errors, latency."""
    return q.get_model_call(db, call_id)
