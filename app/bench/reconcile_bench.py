"""`actflex bench reconcile`: plans that under-count, with the camera's check on and off.

Each product at each placement runs as in-process jobs (SQLite, pybullet DIRECT, symbolic
modules) with three plans: `right` (the symbolic decoder's own), `one` (a fake goal model on
127.0.0.1 that gives one copy of each repeated part: one cell where FB has four) and `no-lid`
(one that leaves the lid out), each with `pipeline.reconcile` "amend" and "off", one after
the other so that a busy moment of the machine falls on both. A job that asks about a region
the plan does not name gets the answer 'remove' (what a person would say of a lid) and runs
on. A row per job: its status, the questions it asked, its outcome label, the steps the camera
added, what the final look left, metrics.all and wall time (of its first run); the summary per
plan, product and mode.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from app.bench.fake_models import FakeModelServer, Faults
from app.bench.grid import PAPER_PLACEMENTS
from app.bench.inprocess import run_one
from app.bench.rows import write_rows
from app.config import Settings
from app.jobs.runner import run_job
from app.llm.registry import build_registry
from app.store import queries as q
from app.store.db import open_database
from app.store.outcome import job_outcome
from app.store.questions import answer_prompt, list_prompts

COLUMNS = ["plan", "mode", "robot", "product", "x", "y", "z", "status", "asked", "outcome",
           "steps",
           "added", "left_in_place", "all", "wall_s"]
PLANS = {"right": None, "one": Faults(plan_copies=1), "no-lid": Faults(plan_forgets=("lid",))}


@dataclass
class ReconcileSpec:
    """What to run: robots, products, placements (indices into the paper's 18), plans."""

    robots: list[str] = field(default_factory=lambda: ["panda", "ur10"])
    products: list[str] = field(default_factory=lambda: ["FB", "DB", "SBDS", "DBDS"])
    placements: list[int] = field(default_factory=lambda: list(range(18)))
    plans: list[str] = field(default_factory=lambda: ["right", "one", "no-lid"])
    out: Path = Path("bench-reconcile")


def run_reconcile_bench(spec: ReconcileSpec) -> list[dict[str, Any]]:
    """Every job of the spec, reconcile on and off; reconcile.csv in `spec.out`; the rows."""
    spec.out.mkdir(parents=True, exist_ok=True)
    servers = {name: FakeModelServer("openai", faults=faults).start()
               for name, faults in PLANS.items() if faults is not None and name in spec.plans}
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="actflex-reconcile-") as tmp:
        try:
            for name in spec.plans:
                server = servers.get(name)
                url = f"sqlite:///{Path(tmp) / f'{name}.db'}"
                settings = Settings(database_url=url, workers=0, viser_port=0,
                                    prompt_timeout_s=0.0, prompt_timeout_policy="skip",
                                    **({"openai_base_url": server.url} if server else {}))
                db, registry = open_database(url), build_registry(settings)
                models = {"goal": "openai:fake"} if server else {}
                for robot in spec.robots:
                    for product in spec.products:
                        for index in spec.placements:
                            for mode in ("amend", "off"):
                                rows.append(_one(db, settings, registry, name, mode, robot,
                                                 product, PAPER_PLACEMENTS[index], models))
                db.dispose()
        finally:
            for server in servers.values():
                server.stop()
    write_rows(rows, COLUMNS, spec.out / "reconcile.csv")
    return rows


def _one(db: Any, settings: Settings, registry: Any, plan: str, mode: str, robot: str,
         product: str, placement: dict[str, float], models: dict[str, str]) -> dict[str, Any]:
    run = run_one(db, settings, registry, product, placement, robot=robot, models=models,
                  pipeline={"reconcile": mode})
    asked = _answer_remove(db, settings, registry, run)
    job, steps = q.job_with_steps(db, run["id"])
    left = (job.result or {}).get("left_in_place") or []
    row = {"plan": plan, "mode": mode, "robot": robot, "product": product,
           **{k: placement.get(k, 0.0) for k in ("x", "y", "z")}, "status": job.status,
           "asked": asked,
           "outcome": job_outcome(job.status, steps, left)["label"], "steps": len(steps),
           "added": len((job.plan or {}).get("added_from_camera") or []),
           "left_in_place": "; ".join(x["words"] for x in left),
           "all": ((job.result or {}).get("metrics") or {}).get("all"),
           "wall_s": run["wall_s"]}
    print("  ".join(f"{k}={row[k]}" for k in COLUMNS), file=sys.stderr)
    return row


def _answer_remove(db: Any, settings: Settings, registry: Any, run: dict[str, Any]) -> int:
    """A person's answer to each region the plan does not name: 'remove' (what they would say
    of a lid), then the job runs on; how many such questions the job asked."""
    asked = 0
    while asked < 3 and q.get_job(db, run["id"]).status == "paused":
        open_prompts = [p for p in list_prompts(db, run["id"])
                        if p.status == "open" and p.kind == "unplanned_part"]
        if not open_prompts:
            break
        answer_prompt(db, run["id"], open_prompts[0].id, "remove")
        asked += 1
        claimed = q.claim_job(db, "bench", 600, 3)
        run_job(db, settings, registry, claimed, "bench", threading.Event())
    return asked


def summarise(rows: list[dict[str, Any]]) -> list[str]:
    """A markdown table per plan, robot, product and mode; then the plain-success check."""
    lines = ["| plan | robot | product | reconcile | jobs | plain succeeded | partial | "
             "other | all (mean) | all (min) | wall median s |", "|---|---|---|---|---|---|"
             "---|---|---|---|---|"]
    keys = dict.fromkeys((r["plan"], r["robot"], r["product"], r["mode"]) for r in rows)
    for plan, robot, product, mode in keys:
        mine = [r for r in rows if (r["plan"], r["robot"], r["product"], r["mode"]) ==
                (plan, robot, product, mode)]
        scores = [r["all"] for r in mine if r["all"] is not None]
        plain = sum(r["outcome"] == "succeeded" for r in mine)
        partial = sum(r["outcome"] == "succeeded (partial)" for r in mine)
        lines.append(f"| {plan} | {robot} | {product} | {mode} | {len(mine)} | {plain} | "
                     f"{partial} | {len(mine) - plain - partial} | "
                     f"{statistics.mean(scores):.3f} | {min(scores):.3f} | "
                     f"{statistics.median(r['wall_s'] for r in mine):.1f} |"
                     if scores else f"| {plan} | {robot} | {product} | {mode} | {len(mine)} "
                     f"| {plain} | {partial} | - | - | - | - |")
    hidden = [r for r in rows if r["mode"] == "amend" and r["outcome"] == "succeeded"
              and r["all"] is not None and r["all"] < 0.95]
    lines += ["", f"jobs with reconcile on that ended a plain `succeeded` with metrics.all "
                  f"under 0.95: {len(hidden)}"]
    return lines
