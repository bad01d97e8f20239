"""Liveness and what this server runs."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request

from app.api.access import BearerDep, caller, presented_key
from app.api.answers import Health
from app.api.deps import DbDep, SettingsDep
from app.errors import Unauthorized
from app.store import keys
from app.store import queries as q

router = APIRouter(tags=["health"])


@router.get("/health", response_model=Health, response_model_exclude_unset=True)
def health(request: Request, db: DbDep, settings: SettingsDep,
           credentials: BearerDep) -> dict[str, Any]:
    """`{"status": "ok"}` and whether a key is needed, for everyone; with a key (or while the
    service is open) also every live worker of this store on any host (by heartbeat), the
    API's own worker processes, job counts and upload limits (so the monitor checks a drawing
    before sending it)."""
    auth = "keys" if keys.closed(db) else "open"
    try:
        caller(db, presented_key(request, credentials))
    except Unauthorized:
        return {"status": "ok", "auth": auth}
    executor = request.app.state.executor
    # A worker counts as live while its heartbeat is younger than a lease: one that died
    # drops out of the list when its jobs become claimable by others.
    # Ages are told by the store's clock (the database server's on PostgreSQL), the one the
    # workers beat with, whatever this host's clock says.
    beats, now = q.live_workers(db, within_s=max(settings.lease_seconds,
                                                 3 * settings.heartbeat_seconds))
    return {"status": "ok", "auth": auth, "database": _without_password(db.url),
            "backend": db.backend,
            "workers": [{"id": w.id, "host": w.host, "pid": w.pid, "job_id": w.job_id,
                         "jobs_done": w.jobs_done, "beat_age_s": round(now - w.beat_at, 2),
                         "started_at": w.started_at} for w in beats],
            "local_worker_pids": executor.pids() if executor else [],
            "worker_restarts": executor.restarts if executor else 0,
            "jobs": q.count_jobs_by_status(db),
            "limits": {"max_upload_bytes": settings.max_upload_bytes,
                       "max_image_pixels": settings.max_image_pixels,
                       "media_types": ["image/png", "image/jpeg"],
                       "placement": {"x": [-0.3, 0.3], "y": [-0.3, 0.3], "z": [0.0, 0.3]}}}


def _without_password(url: str) -> str:
    """The database URL as it may be shown: a PostgreSQL password is masked."""
    from sqlalchemy.engine import make_url

    try:
        return make_url(url).render_as_string(hide_password=True)
    except Exception:  # not a URL SQLAlchemy reads; show only its scheme
        return url.split("://")[0] + "://..."
