"""Jobs: submit, list, read, cancel, re-run, stream events, read the trace."""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import AsyncIterator
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Literal

from fastapi import APIRouter, Depends, File, Form, Header, Query, Request, Response, UploadFile
from fastapi.responses import StreamingResponse
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool

from app.api import pages
from app.api.access import actor, submitter
from app.api.deps import MAX_ROW_ID, AfterSeq, DbDep, RegistryDep, SettingsDep
from app.api.schemas import ErrorBody, JobCreated, JobPublic, TraceRecord, error_responses
from app.errors import Busy
from app.jobs import tracing
from app.jobs.intake import rerun_job, submit_job
from app.jobs.options import ModelChoice, Placement, SceneOptions, form_json_schema
from app.jobs.otel import otel_trace
from app.jobs.telemetry import CHECKS
from app.pipeline.schemas import PipelineOptions
from app.store import control
from app.store import queries as q
from app.store.tables import TERMINAL_STATES

router = APIRouter(prefix="/jobs", tags=["jobs"], responses=error_responses(422))
KEEP_ALIVE_S = 15.0  # an idle stream sends a comment line this often


@router.post("", status_code=202, response_model=JobCreated,
             responses=error_responses(415, 503, 507))
async def create_job(db: DbDep, settings: SettingsDep, registry: RegistryDep,
                     cad_image: UploadFile = File(..., description="PNG or JPEG drawing"),
                     task: str = Form(..., description="e.g. 'Disassemble the battery pack'"),
                     robot: str = Form("panda"), scene: str = Form("SB"),
                     placement: str | None = Form(
                         None, description='JSON {"x", "y", "z", "yaw"}: where the product '
                                           'stands (contentSchema: Placement)',
                         json_schema_extra=form_json_schema(Placement)),
                     models: str | None = Form(
                         None, description='JSON {module: "provider:model"} (contentSchema: '
                                           'ModelChoice)',
                         json_schema_extra=form_json_schema(ModelChoice)),
                     scene_options: str | None = Form(
                         None, description='JSON {"disturb", "missing", "knock_off", '
                                           '"no_seal", "realism"}: the simulated world '
                                           '(contentSchema: SceneOptions)',
                         json_schema_extra=form_json_schema(SceneOptions)),
                     pipeline: str | None = Form(
                         None, description='JSON {"entities": "per_step"|"plan", '
                                           '"presence": "matching"|"perception", "memory": '
                                           'true|false, "lookahead": "auto"|"on"|"off"}: '
                                           'model calls per step (two by default, '
                                           'the paper\'s four with per_step and matching; '
                                           'the action asked while perception is), '
                                           'episodic memory on or off (contentSchema: '
                                           'PipelineOptions)',
                         json_schema_extra=form_json_schema(PipelineOptions)),
                     outside_envelope: Literal["refuse", "accept"] = Form(
                         "refuse", description='a placement outside the envelope the robot '
                                               'proved at its dry run: "refuse" (422) or '
                                               '"accept" (queued, the job carries a warning '
                                               'in its warnings that names the values and '
                                               'the envelope)'),
                     who: str | None = Depends(submitter),
                     ) -> JobCreated:
    """Queue a disassembly job for an uploaded exploded-view drawing."""
    data = await cad_image.read()
    job = await run_in_threadpool(submit_job, db, settings, registry, data=data, task=task,
                                  robot=robot, scene=scene, placement=placement, models=models,
                                  scene_options=scene_options, pipeline=pipeline,
                                  submitted_by=who, outside_envelope=outside_envelope)
    tracing.submitted(job)
    return JobCreated(id=job.id, status=job.status)


@router.get("", response_model=list[JobPublic], responses=error_responses(422))
def list_jobs(db: DbDep, response: Response, limit: int = Query(50, ge=1, le=500),
              status: str | None = None, robot: str | None = None, scene: str | None = None,
              submitted_by: str | None = None,
              since: float | None = Query(None, description="created at or after (Unix s)"),
              search: str | None = Query(None, alias="q", max_length=200,
                                         description="words of the task (all of them), or "
                                                     "the start of the job's id"),
              cursor: str | None = Query(None, max_length=200,
                                         description="X-Next-Cursor of the page before")
              ) -> list[JobPublic]:
    """The newest jobs first, without their steps (their outcome from step counts); each
    filter given narrows the list. A page that may have more after it says where they start
    in `X-Next-Cursor` (and a `Link` with rel="next"); `X-Total-Count` counts them all."""
    only = q.JobFilter(status=status, robot=robot, scene=scene, submitted_by=submitted_by,
                       since=since, q=search or None)
    jobs = q.list_jobs(db, limit=limit, only=only, before=pages.read_cursor(cursor))
    response.headers["X-Total-Count"] = str(q.count_jobs(db, only))
    if len(jobs) == limit:
        nxt = pages.make_cursor(jobs[-1].created_at, jobs[-1].id)
        response.headers["X-Next-Cursor"] = nxt
        response.headers["Link"] = f'</api/jobs?{pages.query_with(only, limit, nxt)}>; rel="next"'
    counts = q.step_status_counts(db, [j.id for j in jobs])
    return [JobPublic.of(j, counts=counts.get(j.id, {})) for j in jobs]


@router.get("/{job_id}", response_model=JobPublic, responses=error_responses(404))
def get_job(job_id: str, db: DbDep) -> JobPublic:
    """One job with its steps and result."""
    job, steps = q.job_with_steps(db, job_id)
    return JobPublic.of(job, steps)


@router.post("/{job_id}/cancel", response_model=JobPublic,
             responses=error_responses(403, 404, 409))
def cancel_job(job_id: str, request: Request, db: DbDep) -> JobPublic:
    """Cancel a queued or paused job at once; a running one stops at its next step. A
    safety-stopped job is cancelled by its owner or an admin (403 for others)."""
    job = control.request_cancel(db, job_id, actor(request))
    tracing.ended_here(job, lambda: q.call_totals(db, job_id, leave_out=CHECKS))
    return JobPublic.of(job)


TRACE_PAGE = 1000  # trace rows a page at most: a job's whole trace is usually under 100


class RerunRequest(BaseModel):
    models: dict[str, str] | None = Field(
        None, description='modules to swap, e.g. {"perception": "ollama:qwen2.5vl:7b"}; the '
                          "others replay the job's recorded answers")


@router.post("/{job_id}/rerun", status_code=202, response_model=JobCreated,
             responses=error_responses(404, 409))
def rerun(job_id: str, db: DbDep, settings: SettingsDep, registry: RegistryDep,
          body: RerunRequest | None = None,
          who: str | None = Depends(submitter)) -> JobCreated:
    """Re-run an ended job from its recorded answers (`replay:<id>`), optionally swapping
    some modules to other models; 409 while the job is still going."""
    job = rerun_job(db, settings, registry, job_id, body.models if body else None, who)
    return JobCreated(id=job.id, status=job.status)


@router.get("/{job_id}/trace", response_model=list[TraceRecord] | dict[str, Any],
            responses=error_responses(404))
def job_trace(job_id: str, db: DbDep, response: Response,
              fmt: Literal["json", "otel"] = Query(
                  "json", alias="format",
                  description="otel: OpenTelemetry GenAI spans as OTLP/JSON"),
              module: str | None = None, ok: bool | None = None,
              after: int = Query(0, ge=0, le=MAX_ROW_ID, description="X-Next-Cursor of the "
                                 "page before (a row id)"),
              limit: int = Query(TRACE_PAGE, ge=1, le=TRACE_PAGE)
              ) -> list[TraceRecord] | dict[str, Any]:
    """The job's model calls in order, filtered by `module` and `ok`, at most `limit` a page
    (a full page names the next in `X-Next-Cursor`); or the whole job as one OpenTelemetry
    trace."""
    if fmt == "otel":
        job, steps = q.job_with_steps(db, job_id)
        return otel_trace(job, steps, q.job_trace(db, job_id),
                          q.call_totals(db, job_id, leave_out=CHECKS))
    q.get_job(db, job_id)  # 404 for an unknown job
    rows = q.job_trace(db, job_id, module=module, ok=ok, after=after, limit=limit)
    if len(rows) == limit:
        response.headers["X-Next-Cursor"] = str(rows[-1].id)
    return rows


@router.get("/{job_id}/events", response_class=StreamingResponse, responses={
    200: {"description": "server-sent events, one per line group; `event: end` closes it",
          "content": {"text/event-stream": {"schema": {"type": "string",
                                                       "contentMediaType": "text/event-stream"}}}},
    503: {"model": ErrorBody, "description": "this server holds its most event streams; "
                                             "see Retry-After"},
    **error_responses(404)})
async def job_events(job_id: str, db: DbDep, settings: SettingsDep, after: AfterSeq = 0,
                     last_event_id: str | None = Header(None)) -> StreamingResponse:
    """Server-sent events from seq `after` (or Last-Event-ID); ends once the job has ended."""
    wake = db.event_wake()
    if wake.streams >= settings.max_event_streams:
        raise Busy(f"this server holds {wake.streams} event streams, its most "
                   "(ACTFLEX_MAX_EVENT_STREAMS); try again later", retry_after_s=5)
    await _read(q.get_job, db, job_id)
    if last_event_id and last_event_id.isdigit() and int(last_event_id) <= MAX_ROW_ID:
        after = max(after, int(last_event_id))
    return StreamingResponse(_event_stream(db, job_id, after), media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})


# Event streams read on threads of their own: however many are open, they never queue ahead
# of other routes (a safety stop, health) on the shared thread pool.
_STREAM_READS = ThreadPoolExecutor(4, thread_name_prefix="event-read")


async def _read(fn: Any, *args: Any) -> Any:
    return await asyncio.get_running_loop().run_in_executor(_STREAM_READS, fn, *args)


async def _event_stream(db: DbDep, job_id: str, after: int) -> AsyncIterator[str]:
    # A stream waits, without reading, until the store's wake says the job has new events
    # (NOTIFY on PostgreSQL, one shared poll on SQLite), or the wake's re-read time passed.
    wake = db.event_wake()
    sub = wake.subscribe(job_id)
    try:
        async for chunk in _events(db, job_id, after, sub):
            yield chunk
    finally:
        sub.close()


async def _events(db: DbDep, job_id: str, after: int, sub) -> AsyncIterator[str]:  # type: ignore[no-untyped-def]
    idle = 0.0
    while True:
        sub.clear()  # before the read: an event committed after it wakes the wait below
        events = await _read(q.events_after, db, job_id, after)
        for e in events:
            after = e.seq
            payload = json.dumps({"seq": e.seq, "type": e.type, "data": e.data,
                                  "created_at": e.created_at})
            yield f"id: {e.seq}\nevent: {e.type}\ndata: {payload}\n\n"
        if events:
            idle = 0.0
            continue
        job = await _read(q.get_job, db, job_id)
        if job.status in TERMINAL_STATES:
            # Re-read once: the terminal event is written in the same transaction as the status.
            if not await _read(q.events_after, db, job_id, after):
                yield "event: end\ndata: {}\n\n"
                return
            continue
        started = time.monotonic()
        await sub.wait(min(sub.wake.REREAD_S, KEEP_ALIVE_S))
        idle += time.monotonic() - started
        if idle >= KEEP_ALIVE_S:
            idle = 0.0
            yield ": keep-alive\n\n"
