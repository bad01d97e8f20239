"""The event types a job's event stream can carry."""

from __future__ import annotations

from fastapi import APIRouter
from pydantic import BaseModel

from app.store.events import EVENT_TYPES

router = APIRouter(prefix="/events", tags=["jobs"])


class EventType(BaseModel):
    """One type of event in `GET /api/jobs/{id}/events` (the SSE `event:` field)."""

    type: str
    meaning: str


@router.get("/types", response_model=list[EventType])
def event_types() -> list[EventType]:
    """Every event type the service writes (a client listens for these by name)."""
    return [EventType(type=t, meaning=m) for t, m in EVENT_TYPES.items()]
