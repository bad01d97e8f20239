"""`actflex bench rehearsal`: plans in the wrong order, with rehearsal on and off.

Each job's goal model is "symbolic:bottom-first" (app/llm/symbolic/provider.py), which lists
the removable parts bottom-first: a cell before the lid resting on it. Every product at every
placement runs twice in one fresh store, with `pipeline.rehearse` on and off. Per job: its
status, the prompts it asked a person, its failed motions (outcomes that did not end well,
each failed seal included) and its wall time. Jobs run in this process one after another with
the symbolic models, so the wall times compare; a job that parks at a prompt stops there,
so its wall time is short of a whole job's. `order="right"` runs the plans as decoded, which
measures what rehearsing costs when nothing is wrong. `cover` gives every job
scene_options.cover on that part (a skirt hides what lies under it from the camera), so the
rows measure rehearsal on parts it cannot see; the CSV's `cover` column names it.
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from app.bench.grid import PAPER_PLACEMENTS
from app.bench.inprocess import run_one
from app.bench.rows import print_row, run_into_csv
from app.config import Settings
from app.llm.registry import build_registry
from app.store import queries as q
from app.store.db import open_database
from app.store.questions import list_prompts

COLUMNS = ["rehearse", "cover", "product", "x", "y", "z", "status", "prompts", "failed_motions",
           "reorders", "wall_s"]
WRONG_ORDER = {"goal": "symbolic:bottom-first"}


@dataclass
class ProductRuns:
    """The jobs of `bench rehearsal` and `bench features`: each product at each placement, on
    one robot (the fields both specs start with)."""

    products: list[str] = field(default_factory=lambda: ["SB", "DB", "FB"])
    placements: list[dict[str, float]] = field(
        default_factory=lambda: [dict(p) for p in PAPER_PLACEMENTS])
    robot: str = "panda"


@dataclass
class RehearsalSpec(ProductRuns):
    """What `actflex bench rehearsal` runs."""

    order: str = "wrong"  # "right": the plans as decoded, for rehearsal's cost alone
    cover: str | None = None  # a part hiding what lies under it (scene_options.cover)
    out: Path = Path("bench-rehearsal")


def failed_motions(db: Any, job_id: str) -> int:
    """Motions of the job that did not end well (each `step.outcome` event whose ok is false)."""
    outcomes = [(e.data or {}).get("outcome") or {} for e in q.events_after(db, job_id, 0, 10_000)
                if e.type == "step.outcome"]
    return sum(1 for o in outcomes if not o.get("ok", True))


def reorders(db: Any, job_id: str) -> int:
    """How often a rehearsal moved a step ahead in the job."""
    return sum(1 for e in q.events_after(db, job_id, 0, 10_000) if e.type == "plan.reordered")


def outcome_columns(db: Any, run: dict[str, Any]) -> dict[str, Any]:
    """A finished job's status, operator prompts, failed motions and reorders (bench columns)."""
    return {"status": run["status"], "prompts": len(list_prompts(db, run["id"])),
            "failed_motions": failed_motions(db, run["id"]), "reorders": reorders(db, run["id"])}


def run_jobs(spec: RehearsalSpec, base: Path) -> list[dict[str, Any]]:
    """Every product and placement, rehearsal on then off; one row per job."""
    url = f"sqlite:///{base / 'rehearsal.db'}"
    settings = Settings(database_url=url, workers=0, viser_port=0)
    db = open_database(url)
    registry = build_registry(settings)
    rows = []
    scene = {"cover": {"part": spec.cover}} if spec.cover else None
    try:
        for product in spec.products:
            for placement in spec.placements:
                for rehearse in (True, False):
                    run = run_one(db, settings, registry, product, placement, robot=spec.robot,
                                  scene_options=scene,
                                  models=WRONG_ORDER if spec.order == "wrong" else {},
                                  pipeline={"rehearse": rehearse, "memory": False})
                    rows.append({"rehearse": "on" if rehearse else "off",
                                 "cover": spec.cover or "", "product": product,
                                 **{k: placement.get(k, 0.0) for k in ("x", "y", "z")},
                                 **outcome_columns(db, run), "wall_s": run["wall_s"]})
                    print_row(rows[-1], COLUMNS)
    finally:
        db.dispose()
    return rows


def run_rehearsal_bench(spec: RehearsalSpec) -> list[dict[str, Any]]:
    """All the jobs, their CSV in `spec.out`; the rows."""
    return run_into_csv(run_jobs, spec, COLUMNS, "rehearsal.csv")


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per product and setting: jobs, succeeded, prompts, failed motions, median wall time,
    and (on the rehearsal rows) the median's ratio to the same product without it."""
    out = []
    for product in dict.fromkeys(r["product"] for r in rows):
        medians = {}
        for setting in ("on", "off"):
            mine = [r for r in rows if r["product"] == product and r["rehearse"] == setting]
            if not mine:
                continue
            medians[setting] = round(statistics.median(r["wall_s"] for r in mine), 2)
            out.append({"product": product, "rehearse": setting, "jobs": len(mine),
                        "succeeded": sum(r["status"] == "succeeded" for r in mine),
                        "prompts": sum(r["prompts"] for r in mine),
                        "failed_motions": sum(r["failed_motions"] for r in mine),
                        "median_wall_s": medians[setting], "ratio": None})
        if "on" in medians and medians.get("off"):
            next(r for r in out if r["product"] == product and r["rehearse"] == "on")[
                "ratio"] = round(medians["on"] / medians["off"], 2)
    return out


def format_table(rows: list[dict[str, Any]]) -> str:
    """The summary as a Markdown table."""
    lines = ["| product | rehearse | jobs | succeeded | prompts | failed motions | "
             "median wall s | on/off |", "|---|---|---:|---:|---:|---:|---:|---:|"]
    lines += [f"| {r['product']} | {r['rehearse']} | {r['jobs']} | {r['succeeded']} | "
              f"{r['prompts']} | {r['failed_motions']} | {r['median_wall_s']} | "
              f"{'' if r['ratio'] is None else r['ratio']} |" for r in summarise(rows)]
    return "\n".join(lines)
