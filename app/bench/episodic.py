"""`actflex bench memory`: the part whose top centre will not hold the cup, job after job.

Five jobs in a row of one product with `scene_options.no_seal` on one part, first with
episodic memory on (a fresh store: the first job has to search for a grip, the later ones can
recall it), then with memory off (another fresh store). Per job: failed grip attempts (grips
the cup did not seal on), model calls (trace rows) and wall time. Jobs run in this process
with the symbolic models, one after another, so the wall times compare.
"""

from __future__ import annotations

import csv
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from app.bench.inprocess import run_one
from app.config import Settings
from app.llm.registry import build_registry
from app.store import memory as episodes
from app.store import queries as q
from app.store.db import open_database

COLUMNS = ["memory", "job", "status", "failed_grips", "model_calls", "wall_s", "memories"]


@dataclass
class MemorySpec:
    """What `actflex bench memory` runs."""

    product: str = "SB"
    part: str = "lid"
    radius: float = 0.03
    jobs: int = 5
    robot: str = "panda"
    out: Path = Path("bench-memory")


def failed_grips(db: Any, job_id: str) -> int:
    """Grips of the job's steps on which the cup did not seal."""
    return sum(1 for step in q.job_steps(db, job_id)
               for grip in (step.outcome or {}).get("grips") or []
               if grip.get("reason") == "grip_failed")


def run_series(spec: MemorySpec, memory: bool, base: Path) -> list[dict[str, Any]]:
    """`spec.jobs` jobs in one fresh store, memory on or off; one row per job."""
    url = f"sqlite:///{base / ('on' if memory else 'off')}.db"
    settings = Settings(database_url=url, workers=0, viser_port=0)
    db = open_database(url)
    registry = build_registry(settings)
    options = {"no_seal": {"part": spec.part, "radius": spec.radius}}
    rows = []
    try:
        for n in range(1, spec.jobs + 1):
            run = run_one(db, settings, registry, spec.product, {}, robot=spec.robot,
                          scene_options=options, pipeline={"memory": memory})
            rows.append({"memory": "on" if memory else "off", "job": n, "status": run["status"],
                         "failed_grips": failed_grips(db, run["id"]),
                         "model_calls": len(q.job_trace(db, run["id"])),
                         "wall_s": run["wall_s"],
                         "memories": len(episodes.list_experiences(db, limit=1000))})
            print(_line(rows[-1]), file=sys.stderr)
    finally:
        db.dispose()
    return rows


def _line(row: dict[str, Any]) -> str:
    return "  ".join(f"{k}={row[k]}" for k in COLUMNS)


def run_memory_bench(spec: MemorySpec) -> list[dict[str, Any]]:
    """Both series, their CSV in `spec.out`, and the table printed."""
    spec.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        rows = run_series(spec, True, Path(tmp)) + run_series(spec, False, Path(tmp))
    with open(spec.out / "memory.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    """The rows as a Markdown table."""
    lines = ["| memory | job | status | failed grips | model calls | wall s |",
             "|---|---:|---|---:|---:|---:|"]
    lines += [f"| {r['memory']} | {r['job']} | {r['status']} | {r['failed_grips']} | "
              f"{r['model_calls']} | {r['wall_s']} |" for r in rows]
    return "\n".join(lines)
