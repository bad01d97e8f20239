"""One whole job run in the calling process (no worker), for tests that need its outcome."""

from __future__ import annotations

import threading
import time
from typing import Any

from app.bench.rows import step_error_mm
from app.config import Settings
from app.jobs.runner import run_job
from app.sim.cad import render_exploded
from app.sim.products import PRODUCTS
from app.store import queries as q
from app.store.db import Database

SYMBOLIC = {m: "symbolic" for m in ("goal", "entity", "perception", "matching", "action")}


def run_one(db: Database, settings: Settings, registry: Any, product: str, placement: dict, *,
            robot: str = "panda", scene_options: dict | None = None,
            models: dict[str, str] | None = None, pipeline: dict | None = None) -> dict:
    """Queue, claim and run one job in this process (every module symbolic unless `models`
    says otherwise); its status, metrics and step errors."""
    extra: dict[str, Any] = {"scene_options": scene_options} if scene_options else {}
    if pipeline:
        extra["pipeline"] = pipeline
    q.create_job(db, cad_bytes=render_exploded(PRODUCTS[product]), media_type="image/png",
                 task=PRODUCTS[product].task, robot=robot, scene=product, placement=placement,
                 models={**SYMBOLIC, **(models or {})}, **extra)
    job = q.claim_job(db, "bench", 600, 3)
    started = time.perf_counter()
    status = run_job(db, settings, registry, job, "bench", threading.Event())
    wall = time.perf_counter() - started
    job, steps = q.job_with_steps(db, job.id)
    errors = [e for e in map(step_error_mm, steps) if e is not None]
    return {"id": job.id, "product": product, "placement": placement, "status": status,
            "reason": job.reason, "error": job.error, "wall_s": round(wall, 1),
            "metrics": (job.result or {}).get("metrics"),
            "components": [(s.entity or {}).get("name") for s in steps], "errors_mm": errors}
