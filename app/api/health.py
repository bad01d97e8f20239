"""Liveness and what this server runs."""

from __future__ import annotations

from fastapi import APIRouter, Request

from app.api.deps import DbDep
from app.store import queries as q

router = APIRouter(tags=["health"])


@router.get("/health")
def health(request: Request, db: DbDep) -> dict:
    """`{"status": "ok"}` plus the worker processes and job counts."""
    executor = request.app.state.executor
    return {"status": "ok", "database": db.url,
            "workers": executor.pids() if executor else [],
            "worker_restarts": executor.restarts if executor else 0,
            "jobs": q.count_jobs_by_status(db)}
