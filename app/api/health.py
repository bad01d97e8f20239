"""Liveness and what this server runs."""

from __future__ import annotations

from fastapi import APIRouter, Request

from app.api.deps import DbDep, SettingsDep
from app.store import queries as q

router = APIRouter(tags=["health"])


@router.get("/health")
def health(request: Request, db: DbDep, settings: SettingsDep) -> dict:
    """`{"status": "ok"}` plus the worker processes, job counts and the upload limits (so the
    monitor checks a drawing before sending it)."""
    executor = request.app.state.executor
    return {"status": "ok", "database": db.url,
            "workers": executor.pids() if executor else [],
            "worker_restarts": executor.restarts if executor else 0,
            "jobs": q.count_jobs_by_status(db),
            "limits": {"max_upload_bytes": settings.max_upload_bytes,
                       "max_image_pixels": settings.max_image_pixels,
                       "media_types": ["image/png", "image/jpeg"],
                       "placement": {"x": [-0.3, 0.3], "y": [-0.3, 0.3], "z": [0.0, 0.3]}}}
