"""A worker's memory over many jobs: `actflex bench worker-memory --jobs 300`.

Runs SB jobs through the service's own worker loop (`serve_forever`) in this process, in
batches, and reads the resident set size (VmRSS) after each batch: after the first job, the
20th and every 20th after it. Prints the curve and the growth from the 20th job to the last,
and writes worker_memory.csv.
"""

from __future__ import annotations

import csv
import os
import tempfile
import time
from pathlib import Path

from app.bench.inprocess import SYMBOLIC
from app.bench.memory import rss_mb
from app.config import Settings
from app.jobs.worker import serve_forever
from app.sim.cad import render_exploded
from app.sim.products import PRODUCTS
from app.store import queries as q
from app.store.db import open_database


def marks(jobs: int, every: int = 20) -> list[int]:
    """The job counts after which memory is read: 1, then every `every`, and the last."""
    return sorted({1, *range(every, jobs + 1, every), jobs})


def run(jobs: int, realism: str, product: str, out: Path) -> list[tuple[int, float, float]]:
    """(jobs done, RSS in MiB, seconds so far) after each batch; writes the CSV."""
    rows: list[tuple[int, float, float]] = []
    drawing = render_exploded(PRODUCTS[product])
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        settings = Settings(database_url=f"sqlite:///{Path(tmp) / 'store.db'}", workers=0,
                            heartbeat_seconds=0.5)
        db = open_database(settings.database_url)
        done = 0
        for mark in marks(jobs):
            for seed in range(done, mark):  # a new camera and light each job
                q.create_job(db, cad_bytes=drawing, media_type="image/png",
                             task=PRODUCTS[product].task, robot="panda", scene=product,
                             placement={}, models=SYMBOLIC,
                             scene_options={"realism": {"level": realism, "seed": seed}})
            done += serve_forever(settings, max_jobs=mark - done)
            resident = rss_mb(os.getpid()) or 0.0
            rows.append((done, round(resident, 1), round(time.perf_counter() - started, 1)))
            print(f"after job {done:4d}: {rows[-1][1]:6.1f} MiB  ({rows[-1][2]:.0f} s)",
                  flush=True)
        db.dispose()
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "worker_memory.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["jobs", "rss_mib", "elapsed_s"])
        writer.writerows(rows)
    return rows


def summary(rows: list[tuple[int, float, float]]) -> str:
    """The first, 20th and last readings and the growth between the 20th and the last."""
    by_jobs = {jobs: rss for jobs, rss, _ in rows}
    last_jobs, last = rows[-1][0], rows[-1][1]
    twentieth = by_jobs.get(20, rows[0][1])
    growth = (last - twentieth) / twentieth * 100
    return (f"RSS after job 1: {by_jobs[1]:.0f} MiB, job 20: {twentieth:.0f} MiB, "
            f"job {last_jobs}: {last:.0f} MiB (max {max(by_jobs.values()):.0f}); "
            f"20th to last: {growth:+.1f} %")
