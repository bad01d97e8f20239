"""The store's public queries, one import away: `from app.store import queries as q`.
Callers pass a `Database`; nothing outside `app/store` issues SQL. This module only gathers
the names; each lives in the module of its aggregate:

- `jobs.py`: submission with admission (`create_job`, `admit`, `Admission`) and reading jobs,
  their steps and counts (`get_job`, `list_jobs`, `JobFilter`, `count_jobs`, `job_steps`,
  `job_with_steps`, `step_status_counts`, `count_jobs_by_status`, `count_rows`).
- `leases.py`: a worker's hold on a job: the row lock (`lock_job`, `locked_job`,
  `owned_job`), `claim_job`, `renew_lease`, `job_requests` (`Requests`), `requeue_job`,
  `finish_job` and `end_steps`.
- `steps.py`: the plan and its steps as the worker writes them (`record_plan`,
  `reorder_steps`, `amend_steps`, `update_plan`, `update_step`, `finish_step`).
- `event_log.py`: a job's events (`add_event`, `add_job_event`, `events_after`,
  `EVENTS_CHANNEL`); the event types are in `events.py`.
- `trace.py`: model-call rows (`add_model_call`, `job_trace`, `recorded_calls`,
  `get_model_call`, `call_totals`).
- `frames.py`: scene frames (`add_scene_frames`, `scene_frames_after`,
  `newest_scene_frame_seq`).
- `blobs.py`: content-addressed blobs (`put_blob`, `save_blob`, `get_blob`).
- `products.py`: uploaded products (`save_product`, `product_specs`, `product_spec`).
- `workers.py`: workers' heartbeats (`worker_beat`, `worker_gone`, `live_workers`).
- `shared.py`: what they share (`clock`, `get_row`).

The helpers that work inside a caller's transaction (`clock`, `lock_job`, `locked_job`,
`owned_job`, `add_event`, `end_steps`) are public: `control.py` (pause, stop, resume, cancel)
and `questions.py` (a person's prompts) build on them.
"""

from __future__ import annotations

import time  # noqa: F401  (tests patch `app.store.queries.time.time`)

from app.errors import LeaseLost
from app.store.blobs import get_blob, put_blob, save_blob
from app.store.event_log import EVENTS_CHANNEL, add_event, add_job_event, events_after
from app.store.frames import add_scene_frames, newest_scene_frame_seq, scene_frames_after
from app.store.jobs import (
    Admission,
    JobFilter,
    admit,
    count_jobs,
    count_jobs_by_status,
    count_rows,
    create_job,
    get_job,
    job_steps,
    job_with_steps,
    list_jobs,
    step_status_counts,
)
from app.store.leases import (
    Requests,
    claim_job,
    end_steps,
    finish_job,
    job_requests,
    lock_job,
    locked_job,
    owned_job,
    renew_lease,
    requeue_job,
)
from app.store.products import product_spec, product_specs, save_product
from app.store.shared import clock, get_row
from app.store.steps import (
    amend_steps,
    finish_step,
    record_plan,
    reorder_steps,
    update_plan,
    update_step,
)
from app.store.trace import (
    add_model_call,
    call_totals,
    get_model_call,
    job_trace,
    recorded_calls,
)
from app.store.workers import live_workers, worker_beat, worker_gone

__all__ = [
    "EVENTS_CHANNEL",
    "Admission",
    "LeaseLost",
    "Requests",
    "add_event",
    "add_job_event",
    "add_model_call",
    "call_totals",
    "add_scene_frames",
    "admit",
    "amend_steps",
    "claim_job",
    "clock",
    "count_jobs_by_status",
    "count_rows",
    "create_job",
    "end_steps",
    "events_after",
    "finish_job",
    "finish_step",
    "get_blob",
    "JobFilter",
    "count_jobs",
    "get_job",
    "get_model_call",
    "get_row",
    "job_requests",
    "job_steps",
    "job_trace",
    "job_with_steps",
    "list_jobs",
    "live_workers",
    "lock_job",
    "locked_job",
    "newest_scene_frame_seq",
    "owned_job",
    "product_spec",
    "product_specs",
    "put_blob",
    "record_plan",
    "recorded_calls",
    "renew_lease",
    "reorder_steps",
    "requeue_job",
    "save_blob",
    "save_product",
    "scene_frames_after",
    "step_status_counts",
    "update_plan",
    "update_step",
    "worker_beat",
    "worker_gone",
]
