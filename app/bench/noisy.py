"""`actflex bench noisy`: whole jobs against a loopback model server as imperfect as a 7B VLM.

Every module runs on an OpenAI-compatible fake server (`app.bench.fake_models`) that answers
from the request like a good model would, then adds the faults of `--faults` (seeded). Each
layout (the paper's four calls a step, or the fewer-calls `pipeline` options) runs the same
jobs against the perfect server and the noisy one, in this process, one after another, and the
report gives per configuration: jobs that succeeded, mean "all parts" score, model calls per
step (median and 95th percentile, every HTTP request counted) and wall time per job, plus the
actions that reached the cell and were not a deposit pick-and-place or a bounded drag (judged
from the robot template's own deposit, not by the pipeline's rule code).
"""

from __future__ import annotations

import csv
import json
import math
import statistics
import sys
import tempfile
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from app.bench.fake_models import FakeModelServer, Faults
from app.bench.grid import PAPER_PLACEMENTS
from app.config import Settings
from app.jobs.intake import robot_library
from app.jobs.runner import run_job
from app.jobs.telemetry import CHECKS
from app.llm.registry import build_registry
from app.pipeline.loop import MODULES
from app.sim.cad import render_exploded
from app.sim.products import PRODUCTS
from app.sim.world import DEPOSIT_WORLD
from app.store import queries as q
from app.store.db import open_database

MODEL = "openai:fake-vlm-7b"
PAPER = {"entities": "per_step", "presence": "matching"}  # four calls a step
LAYOUTS = {"paper": PAPER, "plan-entities": {**PAPER, "entities": "plan"},
           "two-calls": {"entities": "plan", "presence": "perception"},  # the default
           # the default without the action asked while perception is (one call at a time)
           "no-lookahead": {"entities": "plan", "presence": "perception", "lookahead": "off"},
           "rehearse": {**PAPER, "rehearse": True}}  # the paper's calls, each pick rehearsed
# The imperfect model: 20 px keypoint noise, a quarter of the keypoints on a wrong
# object, 15 % broken JSON, 10 % quoted numbers, 10 % one-element lists.
NOISY = Faults(seed=1, keypoint_noise_px=20, wrong_object=0.25, bad_box=0.1, broken_json=0.15,
               quoted_numbers=0.1, list_wrapped=0.1, bad_action=0.1)
DEPOSIT_TOLERANCE_M = 0.05
MAX_DRAG_M = 0.15


@dataclass
class NoisySpec:
    """What to run."""

    products: list[str] = field(default_factory=lambda: ["SB", "DB"])
    placements: list[dict[str, float]] = field(
        default_factory=lambda: [dict(p) for p in PAPER_PLACEMENTS])
    robot: str = "panda"
    layouts: list[str] = field(default_factory=lambda: ["paper", "two-calls"])
    faults: Faults = NOISY
    out: Path | None = None


def run_noisy(spec: NoisySpec) -> list[dict[str, Any]]:
    """Every layout x (perfect, noisy) x product x placement; one row per job."""
    servers = {"perfect": FakeModelServer("openai").start(),
               "noisy": FakeModelServer("openai", faults=spec.faults).start()}
    rows = []
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for layout in spec.layouts:
                for server_name, server in servers.items():
                    settings = Settings(database_url=f"sqlite:///{tmp}/{layout}-{server_name}.db",
                                        openai_base_url=server.url, viser_port=0, workers=0,
                                        prompt_timeout_s=0.0, prompt_timeout_policy="fail",
                                        model_backoff_s=0.05)
                    rows += _run_config(spec, settings, layout, server_name)
    finally:
        for server in servers.values():
            server.stop()
    if spec.out:
        spec.out.mkdir(parents=True, exist_ok=True)
        _write_csv(rows, spec.out / "noisy_runs.csv")
    return rows


def _run_config(spec: NoisySpec, settings: Settings, layout: str,
                server: str) -> list[dict[str, Any]]:
    db = open_database(settings.database_url)
    registry = build_registry(settings)
    template = robot_library(settings, db).load(spec.robot)
    deposit = tuple(template.deposit) if template.deposit else \
        tuple(template.to_base(DEPOSIT_WORLD))
    rows = []
    for product in spec.products:
        for placement in spec.placements:
            job = q.create_job(db, cad_bytes=render_exploded(PRODUCTS[product]),
                               media_type="image/png", task=PRODUCTS[product].task,
                               robot=spec.robot, scene=product, placement=placement,
                               models=dict.fromkeys(MODULES, MODEL),
                               pipeline=LAYOUTS[layout])
            claimed = q.claim_job(db, "bench", 600, 3)
            started = time.perf_counter()
            run_job(db, settings, registry, claimed, "bench", threading.Event())
            wall = time.perf_counter() - started
            done, steps = q.job_with_steps(db, job.id)
            trace = q.job_trace(db, job.id)
            # Model calls only: the checks' rows (the plan against the camera) ask no model.
            calls = [sum(1 for t in trace if t.step_index == s.index and t.module not in CHECKS)
                     for s in steps if s.status == "succeeded"]
            rows.append({
                "layout": layout, "server": server, "product": product,
                "placement": json.dumps(placement), "status": done.status,
                "reason": done.reason or "", "all": ((done.result or {}).get("metrics") or {})
                .get("all"), "wall_s": round(wall, 2), "calls_per_step": calls,
                "repairs": sum(1 for t in trace if t.repairs),
                "rejected": sum(1 for t in trace if not t.ok),
                "forbidden_actions": _forbidden(steps, deposit)})
            row = rows[-1]
            print(f"{layout} {server} {product} {row['placement']}: {row['status']} "
                  f"{row['reason']} all={row['all']} calls={row['calls_per_step']} "
                  f"{row['wall_s']} s", file=sys.stderr, flush=True)
    db.dispose()
    return rows


def _forbidden(steps: list[Any], deposit: tuple[float, ...]) -> int:
    """Executed actions that were neither a pick-and-place to the deposit nor a short drag."""
    bad = 0
    for step in steps:
        if not step.outcome or not step.action:
            continue
        action = step.action
        if action["type"] == "pick_and_place":
            ok = math.dist(action["move_to"], deposit) <= DEPOSIT_TOLERANCE_M
        else:
            ok = math.dist(action["move_from"][:2], action["move_to"][:2]) <= MAX_DRAG_M
        bad += not ok
    return bad


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One line per layout x server."""
    out = []
    keys = sorted({(r["layout"], r["server"]) for r in rows},
                  key=lambda k: (list(LAYOUTS).index(k[0]), k[1] != "perfect"))
    for layout, server in keys:
        group = [r for r in rows if (r["layout"], r["server"]) == (layout, server)]
        calls = sorted(c for r in group for c in r["calls_per_step"])
        scores = [r["all"] for r in group if r["all"] is not None]
        out.append({
            "layout": layout, "server": server, "jobs": len(group),
            "succeeded": sum(r["status"] == "succeeded" for r in group),
            "mean_all": round(statistics.fmean(scores), 4) if scores else None,
            "calls_median": statistics.median(calls) if calls else None,
            "calls_p95": calls[min(len(calls) - 1, math.ceil(0.95 * len(calls)) - 1)]
            if calls else None,
            "wall_median_s": round(statistics.median(r["wall_s"] for r in group), 2),
            "forbidden_actions": sum(r["forbidden_actions"] for r in group),
            "failures": sorted({r["reason"] for r in group if r["status"] != "succeeded"})})
    return out


def format_summary(summary: list[dict[str, Any]], faults: Faults) -> str:
    """A plain-text table of `summarise`'s lines."""
    lines = [f"faults of the noisy server: {json.dumps(asdict(faults))}",
             f"{'layout':14s} {'server':8s} {'ok/jobs':>8s} {'mean all':>9s} "
             f"{'calls/step med':>15s} {'p95':>4s} {'wall/job':>9s} {'forbidden':>9s}  failures"]
    for s in summary:
        mean = f"{s['mean_all']:.4f}" if s["mean_all"] is not None else "n/a"
        lines.append(f"{s['layout']:14s} {s['server']:8s} {s['succeeded']:>3d}/{s['jobs']:<4d} "
                     f"{mean:>9s} {s['calls_median']!s:>15s} {s['calls_p95']!s:>4s} "
                     f"{s['wall_median_s']:>8.2f}s {s['forbidden_actions']:>9d}  "
                     f"{', '.join(s['failures']) or '-'}")
    return "\n".join(lines)


def _write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow({**row, "calls_per_step": ";".join(map(str, row["calls_per_step"]))})
