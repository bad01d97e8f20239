"""`actflex bench features`: what rehearsal and episodic memory cost and change, side by side.

Every product at every placement runs with both features on (`pipeline` {"rehearse": true,
"memory": true}) and both off, the two jobs one after the other so that a busy moment of the
machine falls on both. Each setting has its own store, so memory on builds up over the run as
it would for a user (the first job remembers nothing) and memory off never sees it. Plans run
as decoded (`order="right"`: the cost when nothing is wrong) or bottom-first (`"wrong"`: what
the features repair; the off jobs stop at a prompt, so only their statuses compare, and the on
jobs' wall times are compared with the right-order jobs of a `--order both` run).
"""

from __future__ import annotations

import statistics
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from app.bench.inprocess import run_one
from app.bench.rehearsal import WRONG_ORDER, ProductRuns, outcome_columns
from app.bench.rows import print_row, run_into_csv
from app.config import Settings
from app.llm.registry import build_registry
from app.store import queries as q
from app.store.db import Database, open_database

COLUMNS = ["features", "order", "product", "x", "y", "z", "yaw", "status", "prompts",
           "failed_motions", "reorders", "model_calls", "wall_s"]
SETTINGS = {"on": {"rehearse": True, "memory": True}, "off": {"rehearse": False, "memory": False}}


@dataclass
class FeaturesSpec(ProductRuns):
    """What `actflex bench features` runs."""

    orders: list[str] = field(default_factory=lambda: ["right", "wrong"])
    realism: str | None = None  # a realism level for every job's cell (its seed per job)
    out: Path = Path("bench-features")

    def scene_options(self, product: str, index: int) -> dict[str, Any] | None:
        """The job's scene_options: a randomised cell, seeded by product and placement."""
        if self.realism is None:
            return None
        return {"realism": {"level": self.realism,
                            "seed": zlib.crc32(f"{product}:{index}".encode())}}


def _store(base: Path, name: str) -> tuple[Database, Settings, Any]:
    url = f"sqlite:///{base / name}.db"
    settings = Settings(database_url=url, workers=0, viser_port=0)
    return open_database(url), settings, build_registry(settings)


def run_jobs(spec: FeaturesSpec, base: Path) -> list[dict[str, Any]]:
    """Every order, product and placement with the features on, then off; a row per job."""
    stores = {name: _store(base, name) for name in SETTINGS}
    rows = []
    try:
        for order in spec.orders:
            for product in spec.products:
                for index, placement in enumerate(spec.placements):
                    for name, pipeline in SETTINGS.items():
                        db, settings, registry = stores[name]
                        run = run_one(db, settings, registry, product, placement,
                                      robot=spec.robot, pipeline=pipeline,
                                      scene_options=spec.scene_options(product, index),
                                      models=WRONG_ORDER if order == "wrong" else {})
                        rows.append({
                            "features": name, "order": order, "product": product,
                            **{k: placement.get(k, 0.0) for k in ("x", "y", "z", "yaw")},
                            **outcome_columns(db, run),
                            "model_calls": len(q.job_trace(db, run["id"])),
                            "wall_s": run["wall_s"]})
                        print_row(rows[-1], COLUMNS)
    finally:
        for db, _, _ in stores.values():
            db.dispose()
    return rows


def run_features_bench(spec: FeaturesSpec) -> list[dict[str, Any]]:
    """All the jobs, their CSV in `spec.out`; the rows."""
    return run_into_csv(run_jobs, spec, COLUMNS, "features.csv")


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per order, product and setting: jobs, succeeded, prompts, failed motions, median model
    calls and wall time, and the on rows' wall median over the right-order off median."""
    out = []
    for order, product in dict.fromkeys((r["order"], r["product"]) for r in rows):
        baseline = [r["wall_s"] for r in rows
                    if (r["order"], r["product"], r["features"]) == ("right", product, "off")]
        for name in SETTINGS:
            mine = [r for r in rows if (r["order"], r["product"], r["features"]) ==
                    (order, product, name)]
            if not mine:
                continue
            median = statistics.median(r["wall_s"] for r in mine)
            out.append({"order": order, "product": product, "features": name,
                        "jobs": len(mine),
                        "succeeded": sum(r["status"] == "succeeded" for r in mine),
                        "prompts": sum(r["prompts"] for r in mine),
                        "failed_motions": sum(r["failed_motions"] for r in mine),
                        "model_calls": statistics.median(r["model_calls"] for r in mine),
                        "median_wall_s": round(median, 2),
                        "ratio": (round(median / statistics.median(baseline), 2)
                                  if name == "on" and baseline else None)})
    return out


def format_table(rows: list[dict[str, Any]]) -> str:
    """The summary as a Markdown table."""
    lines = ["| plan order | product | rehearsal + memory | jobs | succeeded | prompts | "
             "failed motions | model calls (median) | median wall s | on / right-order off |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    lines += [f"| {r['order']} | {r['product']} | {r['features']} | {r['jobs']} | "
              f"{r['succeeded']} | {r['prompts']} | {r['failed_motions']} | "
              f"{r['model_calls']:g} | {r['median_wall_s']} | "
              f"{'' if r['ratio'] is None else r['ratio']} |" for r in summarise(rows)]
    return "\n".join(lines)
