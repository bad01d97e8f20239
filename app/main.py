"""The web application: routes, error mapping, and a lifespan that opens the store and starts
the worker processes."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import Depends, FastAPI
from fastapi.staticfiles import StaticFiles

from app.api import (
    access,
    blobs,
    cad,
    control,
    dry_runs,
    events,
    frames,
    health,
    jobs,
    knowledge,
    memories,
    metrics,
    models,
    robots,
    scenes,
    traces,
    viewer,
)
from app.api.decoding import DecodePool
from app.api.docs import add_docs
from app.api.limits import BodySizeLimit, RequestIds, refuse_invalid_utf8
from app.api.problems import add_error_handlers
from app.api.stopping import StopDesk
from app.config import Settings, get_settings
from app.jobs import tracing
from app.jobs.executor import LocalExecutor
from app.llm.registry import build_registry
from app.paths import STATIC_DIR, release
from app.store import queries as q
from app.store.db import Database, open_database
from app.store.keys import closed
from app.store.stop_line import line_for
from app.trust import check_bind


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the app; workers start with it unless `settings.workers` is 0."""
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        app.state.db = open_database(settings.database_url, settings.sqlite_busy_timeout_ms)
        tracing.start()  # only with OTEL_EXPORTER_OTLP_ENDPOINT set
        check_bind(settings, has_keys=closed(app.state.db))
        app.state.executor = None
        if settings.workers > 0:
            app.state.executor = LocalExecutor(settings)
            app.state.executor.start()
        app.state.viewer = _start_viewer(app.state.db, settings)
        app.state.stop_desk = StopDesk(app.state.db,
                                       line_for(settings.database_url, settings.stop_dir))
        app.state.decodes = DecodePool(settings)
        try:
            yield
        finally:
            tracing.shutdown()
            app.state.decodes.close()
            app.state.stop_desk.close()
            if app.state.viewer:
                app.state.viewer.stop()
            if app.state.executor:
                app.state.executor.stop()
            app.state.db.dispose()

    # The docs pages are added by add_docs, with their assets served locally (no CDN).
    app = FastAPI(title="ACT-FLEX", version=release(), lifespan=lifespan, docs_url=None,
                  redoc_url=None)
    app.state.settings = settings
    # The store opens in the lifespan, so replay looks it up on app.state at call time.
    app.state.registry = build_registry(
        settings, recorded=lambda job_id: q.recorded_calls(app.state.db, job_id))

    add_error_handlers(app)  # every error answers with an ErrorBody
    refuse_invalid_utf8()

    _include_routers(app)
    access.install(app, settings)
    add_docs(app)
    if STATIC_DIR.is_dir():
        app.mount("/", StaticFiles(directory=STATIC_DIR, html=True), name="static")
    # The limit wraps everything, so an oversized body is refused before any parsing.
    app.add_middleware(BodySizeLimit, max_bytes=settings.max_upload_bytes + 64 * 1024)
    app.add_middleware(RequestIds)  # outermost: a refused request has its id too
    return app


def _include_routers(app: FastAPI) -> None:
    """Every router, each guarded by the role its writes need."""
    # Reads need any key (once keys exist); writes need the role each router names. Health
    # answers everyone, with its details for callers with a key only.
    app.include_router(health.router, prefix="/api")
    for module, write_role in ((jobs, "operator"), (events, "operator"), (control, "operator"),
                               (cad, "operator"),
                               (traces, "operator"), (frames, "operator"), (blobs, "operator"),
                               (models, "operator"), (viewer, "operator"), (robots, "admin"),
                               (scenes, "admin"), (knowledge, "admin"), (memories, "admin")):
        app.include_router(module.router, prefix="/api",
                           dependencies=[Depends(access.require(write_role))],
                           responses={**access.REFUSALS,
                                      **(access.THROTTLED if module is jobs else {})})
    # Prometheus scrapes /metrics, outside /api: a read, so any key once keys exist.
    app.include_router(metrics.router, dependencies=[Depends(access.require("operator"))],
                       responses=access.REFUSALS)


def _start_viewer(db: Database, settings: Settings) -> Any:
    """The viser 3D view on settings.host:viser_port, or None when the port setting is 0."""
    if settings.viser_port <= 0:
        return None
    from app.viz.viewer import Viewer  # viser and trimesh load only when the view is on

    viewer = Viewer(db, settings, workspaces=dry_runs.workspace_of)
    viewer.start()
    return viewer
