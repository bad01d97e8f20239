"""`actflex bench grid`: the paper's evaluation grid, every run a real job.

Each robot x product x placement becomes a job in DIR/bench.db through the same intake
validation as `POST /api/jobs`, and spawned worker processes run them with the service's own
worker loop. Nobody answers the robot's questions in a benchmark, so prompts expire at once
and follow `--on-prompt` (skip the step, or fail the job). A re-run of the same command skips
every combination whose job has already finished, and waits for any still queued.

`--realism LEVEL --seed N` runs every job in a randomised cell (scene_options.realism): each
combination gets its own realism seed, derived from N and the combination, so one grid covers
many draws of the cell and a re-run with the same N finds the same jobs again. Several levels
(`--realism none,realistic`) run as one grid whose levels alternate job by job, so the machine's
load falls on each level alike and their costs can be compared within one run; every level of
a combination shares its seed (the same draw of the cell, at another strength).
"""

from __future__ import annotations

import itertools
import json
import os
import random
import sys
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from app.bench.plots import plot_grid
from app.bench.progress import ProgressBar
from app.bench.rows import run_row, write_csv
from app.bench.tables import render_tables
from app.bench.workers import WorkerPool
from app.config import Settings
from app.errors import ActFlexError
from app.jobs.intake import parse_models, submit_job
from app.llm.registry import build_registry
from app.sim.cad import render_exploded
from app.sim.products import PRODUCTS
from app.store import queries as q
from app.store.db import Database, open_database
from app.store.tables import TERMINAL_STATES

PAPER_PLACEMENTS = [{"x": x, "y": y, "z": z} for x, y, z in
                    itertools.product((-0.1, 0.0, 0.1), (-0.1, 0.0), (0.0, 0.1, 0.2))]
PENDING = ("queued", "running", "paused")


def parse_placements(spec: str, seed: int = 0) -> list[dict[str, float]]:
    """`paper` (the 18), `random:N` (uniform over the paper's box, seeded), or a JSON list."""
    if spec == "paper":
        return [dict(p) for p in PAPER_PLACEMENTS]
    if spec.startswith("random:"):
        n = int(spec.split(":", 1)[1])
        rng = random.Random(seed)
        # Rounded to the millimetre so a re-run with the same seed finds its jobs again.
        return [{"x": round(rng.uniform(-0.1, 0.1), 3), "y": round(rng.uniform(-0.1, 0.0), 3),
                 "z": round(rng.uniform(0.0, 0.2), 3)} for _ in range(n)]
    if spec.startswith("["):  # a yaw given is kept (the grid itself runs x, y, z only)
        return [{k: float(p.get(k, 0.0)) for k in ("x", "y", "z")}
                | ({"yaw": float(p["yaw"])} if "yaw" in p else {}) for p in json.loads(spec)]
    raise ValueError(f"placements must be paper, random:N or a JSON list, not {spec!r}")


@dataclass(frozen=True)
class Combo:
    """One run of the grid."""

    robot: str
    product: str
    x: float
    y: float
    z: float
    level: str = "none"  # realism level of the run's cell

    @property
    def placement(self) -> dict[str, float]:
        return {"x": self.x, "y": self.y, "z": self.z}


@dataclass
class GridSpec:
    """What to run and where."""

    robots: list[str]
    products: list[str]
    placements: list[dict[str, float]]
    out: Path
    models: str | None = None  # JSON {module: model id}, as the API takes it
    workers: int = 2
    on_prompt: Literal["skip", "fail"] = "skip"
    report_only: bool = False  # write the outputs from the runs already finished; run nothing
    realism: str | None = None  # realism level(s) of the jobs, comma-separated (None: plain)
    seed: int = 0  # the realism seeds derive from it

    @property
    def levels(self) -> list[str]:
        """The realism levels this grid runs, in the order given ("none" when unset)."""
        return list(dict.fromkeys(v.strip() for v in (self.realism or "none").split(",")))

    def realism_of(self, combo: Combo) -> dict[str, Any] | None:
        """The scene_options.realism a combination's job gets (None: the plain cell)."""
        if combo.level == "none":
            return None
        key = f"{self.seed}:{combo.robot}:{combo.product}:{combo.x:.4f}:{combo.y:.4f}:{combo.z:.4f}"
        return {"level": combo.level, "seed": zlib.crc32(key.encode())}

    def combos(self) -> list[Combo]:
        """Every run; the levels vary fastest, so consecutive jobs alternate between them."""
        return [Combo(r, p, pl["x"], pl["y"], pl["z"], level)
                for r, p, pl, level in itertools.product(self.robots, self.products,
                                                         self.placements, self.levels)]


@dataclass
class GridReport:
    """What a grid invocation did."""

    rows: list[dict[str, Any]]
    submitted: int
    skipped: int
    wall_s: float
    peak_rss_mb: dict[int, float]


def bench_settings(out: Path, workers: int, on_prompt: str, jobs: int = 0) -> Settings:
    """The service's settings (environment included) pointed at DIR/bench.db.

    The queue limit guards a shared service against its clients; the grid's store is its own,
    so it admits the whole grid (`jobs`) at once."""
    room = max(jobs, Settings().max_queued_jobs)
    return Settings(database_url=grid_store_url(out), workers=workers,
                    viser_port=0, prompt_timeout_s=0.0, prompt_timeout_policy=on_prompt,
                    max_queued_jobs=room)


def _key(robot: str, product: str, placement: dict, models: dict,
         realism: dict | None = None) -> tuple:
    return (robot, product, *(round(float(placement.get(k, 0.0)), 4) for k in "xyz"),
            json.dumps(realism, sort_keys=True), json.dumps(models, sort_keys=True))


def _job_realism(job: Any) -> dict | None:
    """A stored job's realism options, None for the plain cell (level none included)."""
    realism = (job.scene_options or {}).get("realism")
    return None if not realism or realism.get("level") == "none" else realism


def existing_jobs(db: Database, models: dict[str, str]) -> dict[tuple, Any]:
    """The store's jobs by combination; a finished job wins over an unfinished one."""
    found: dict[tuple, Any] = {}
    for job in reversed(q.list_jobs(db, limit=1_000_000)):  # oldest first, newest wins
        key = _key(job.robot, job.scene, job.placement or {}, job.models or {},
                   _job_realism(job))
        old = found.get(key)
        if old is None or job.status in TERMINAL_STATES or old.status not in TERMINAL_STATES:
            found[key] = job
    return {k: v for k, v in found.items() if k[-1] == json.dumps(models, sort_keys=True)}


def queue_missing(db: Database, settings: Settings, spec: GridSpec) -> tuple[dict, int, int]:
    """Job id per combination, submitting the ones the store lacks; (ids, submitted, skipped)."""
    registry = build_registry(settings)
    models = parse_models(spec.models, settings, registry)
    have = existing_jobs(db, models)
    drawings: dict[str, bytes] = {}
    ids: dict[Combo, str] = {}
    submitted = skipped = 0
    for combo in spec.combos():
        realism = spec.realism_of(combo)
        job = have.get(_key(combo.robot, combo.product, combo.placement, models, realism))
        if job is not None:
            ids[combo] = job.id
            skipped += job.status in TERMINAL_STATES
            continue
        if combo.product not in drawings:
            drawings[combo.product] = render_exploded(PRODUCTS[combo.product])
        job = submit_job(db, settings, registry, data=drawings[combo.product],
                         task=PRODUCTS[combo.product].task, robot=combo.robot,
                         scene=combo.product, placement=json.dumps(combo.placement),
                         models=json.dumps(models),
                         scene_options=json.dumps({"realism": realism}) if realism else None)
        ids[combo] = job.id
        submitted += 1
    return ids, submitted, skipped


def finished_ids(db: Database, settings: Settings, spec: GridSpec) -> dict[Combo, str]:
    """Job id per combination whose job has finished (nothing is submitted)."""
    models = parse_models(spec.models, settings, build_registry(settings))
    have = existing_jobs(db, models)
    found = {c: have.get(_key(c.robot, c.product, c.placement, models, spec.realism_of(c)))
             for c in spec.combos()}
    return {c: job.id for c, job in found.items()
            if job is not None and job.status in TERMINAL_STATES}


def wait_for_jobs(db: Database, pool: WorkerPool, total: int, poll_s: float = 0.5) -> None:
    """Block until no job in the store is queued, running or paused, drawing the progress."""
    bar = ProgressBar(total)
    failed_before = q.count_jobs_by_status(db).get("failed", 0)
    try:
        while True:
            counts = q.count_jobs_by_status(db)
            pending = sum(counts.get(s, 0) for s in PENDING)
            bar.update(max(0, total - pending), counts.get("failed", 0) - failed_before,
                       counts.get("running", 0))
            if pending == 0:
                return
            pool.check()
            time.sleep(poll_s)
    finally:
        bar.close()


def run_grid(spec: GridSpec) -> GridReport:
    """Queue what is missing, run it with `spec.workers` processes, write the three outputs."""
    unknown = sorted(set(spec.products) - set(PRODUCTS))
    if unknown:
        raise ActFlexError(f"unknown products {unknown}; available: {', '.join(PRODUCTS)}")
    spec.out.mkdir(parents=True, exist_ok=True)
    settings = bench_settings(spec.out, spec.workers, spec.on_prompt, len(spec.combos()))
    db = open_database(settings.database_url, settings.sqlite_busy_timeout_ms)
    start = time.perf_counter()
    load = os.getloadavg()[0]  # other work on the machine skews every wall time reported
    peaks: dict[int, float] = {}
    try:
        if spec.report_only:
            ids, submitted, skipped = finished_ids(db, settings, spec), 0, 0
        else:
            ids, submitted, skipped = queue_missing(db, settings, spec)
        pending = 0 if spec.report_only else len(ids) - skipped
        if pending:
            pool = grid_pool(settings, spec.workers)
            pool.start()
            try:
                wait_for_jobs(db, pool, pending)
            finally:
                pool.stop()
                peaks = pool.peaks_mb
        wall = time.perf_counter() - start
        rows = [run_row(db, ids[c]) for c in spec.combos() if c in ids]
    finally:
        db.dispose()
    # A report of earlier runs says nothing of the load they ran under.
    write_outputs(rows, spec, wall if pending else None, peaks, load if pending else None)
    return GridReport(rows, submitted, skipped, wall, peaks)


def write_outputs(rows: list[dict[str, Any]], spec: GridSpec, wall_s: float | None,
                  peaks: dict[int, float], load: float | None = None) -> None:
    """runs.csv, tables.md and grid.png (one grid-LEVEL.png per level of several)."""
    write_csv(rows, spec.out / "runs.csv")
    levels = spec.levels
    header = (f"Robots {', '.join(spec.robots)}; products {', '.join(spec.products)}; "
              f"{len(spec.placements)} placements; models {spec.models or 'server default'}; "
              f"realism {', '.join(levels)}"
              + (f" (seed {spec.seed})" if levels != ["none"] else "") + "; "
              f"{spec.workers} worker process(es) on {os.cpu_count()} cores"
              + (f", load average {load:.1f} at the start." if load is not None else "."))
    if peaks:
        header += (" Peak resident memory per worker: "
                   + ", ".join(f"{mb:.0f} MiB" for mb in peaks.values()) + ".")
    (spec.out / "tables.md").write_text(render_tables(rows, wall_s=wall_s, header=header))
    if len(levels) == 1:
        plot_grid(rows, spec.out / "grid.png")
        return
    for level in levels:
        plot_grid([r for r in rows if r["realism"] == level], spec.out / f"grid-{level}.png")


# ---- a grid run by workers started apart (--workers 0), on a shared store ----------------


def grid_store_url(out: Path) -> str:
    """The grid's store: DIR/bench.db, or the PostgreSQL database ACTFLEX_DATABASE_URL names
    (shared with workers on other hosts)."""
    url = os.environ.get("ACTFLEX_DATABASE_URL", "")
    if url.startswith("postgresql"):
        return url
    return f"sqlite:///{(out / 'bench.db').resolve()}"


class RemoteWorkers:
    """--workers 0: the grid's jobs are run by `actflex worker` processes started apart, on
    this host or any other that reaches the store; there is nothing to start or stop here,
    and the grid waits until the queue is empty."""

    peaks_mb: dict[int, float] = {}

    def start(self) -> None:
        print("bench grid: jobs queued; waiting for workers started apart (actflex worker "
              "--concurrency N, on any host with ACTFLEX_DATABASE_URL)", file=sys.stderr)

    def check(self) -> None:
        pass

    def stop(self, timeout: float = 10.0) -> None:
        pass


def grid_pool(settings: Settings, workers: int) -> WorkerPool | RemoteWorkers:
    """The grid's own worker processes, or none with --workers 0."""
    return WorkerPool(settings, workers) if workers > 0 else RemoteWorkers()
