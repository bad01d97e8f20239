"""Whole jobs in-process over products and placements: metrics and per-step perception error.

`python -m app.jobs.product_bench [PRODUCTS] [--grid] [--robot panda]` runs each product's own
drawing through the real runner (symbolic modules, a throwaway SQLite file) and prints one row
per job plus, per product, the median and 95th percentile of the perception error (mm).
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from app.config import Settings
from app.jobs.runner import run_job
from app.llm.registry import build_registry
from app.sim.cad import render_exploded
from app.sim.products import PRODUCTS
from app.store import queries as q
from app.store.db import open_database

GRID = [{"x": x, "y": y, "z": z}
        for x, y, z in itertools.product((-0.1, 0.0, 0.1), (-0.1, 0.0), (0.0, 0.1, 0.2))]
EV_PRODUCTS = ("SB", "DB", "SBDS", "DBDS", "FB")


def run_one(db, settings: Settings, registry, product: str, placement: dict, *,
            robot: str = "panda", scene_options: dict | None = None) -> dict:
    """Queue, claim and run one job in this process; its status, metrics and step errors."""
    task = PRODUCTS[product].task
    kw = {"scene_options": scene_options} if scene_options else {}
    q.create_job(db, cad_bytes=render_exploded(PRODUCTS[product]), media_type="image/png",
                 task=task, robot=robot, scene=product, placement=placement,
                 models={m: "symbolic" for m in ("goal", "entity", "perception", "matching",
                                                 "action")}, **kw)
    job = q.claim_job(db, "bench", 600, 3)
    t0 = time.perf_counter()
    status = run_job(db, settings, registry, job, "bench", threading.Event())
    wall = time.perf_counter() - t0
    job, steps = q.job_with_steps(db, job.id)
    errors = [s.keypoint["error_mm"] for s in steps
              if s.keypoint and s.keypoint.get("error_mm") is not None]
    return {"product": product, "placement": placement, "status": status,
            "reason": job.reason, "error": job.error, "wall_s": round(wall, 1),
            "metrics": (job.result or {}).get("metrics"),
            "components": [(s.entity or {}).get("name") for s in steps], "errors_mm": errors}


def main(argv: list[str] | None = None) -> None:
    """Run the sweep and print rows and a per-product summary."""
    ap = argparse.ArgumentParser(prog="product_bench")
    ap.add_argument("products", nargs="*", default=list(EV_PRODUCTS))
    ap.add_argument("--grid", action="store_true", help="the paper's 18 placements")
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--csv", help="write one row per step to this file")
    args = ap.parse_args(argv)
    placements = GRID if args.grid else [{"x": 0.0, "y": 0.0, "z": 0.0}]
    with tempfile.TemporaryDirectory() as tmp:
        settings = Settings(database_url=f"sqlite:///{Path(tmp) / 'bench.db'}", workers=0)
        db = open_database(settings.database_url)
        registry = build_registry(settings)
        rows = []
        for product in args.products:
            for placement in placements:
                row = run_one(db, settings, registry, product, placement, robot=args.robot)
                rows.append(row)
                print(json.dumps(row), flush=True)
    print("\nproduct  jobs  ok  all(median)  err_median_mm  err_p95_mm  err_max_mm  steps")
    for product in args.products:
        mine = [r for r in rows if r["product"] == product]
        errs = [e for r in mine for e in r["errors_mm"]]
        alls = [r["metrics"]["all"] for r in mine if r["metrics"]]
        ok = sum(r["status"] == "succeeded" for r in mine)
        med = statistics.median(errs) if errs else float("nan")
        p95 = float(np.percentile(errs, 95)) if errs else float("nan")
        print(f"{product:8s} {len(mine):4d} {ok:3d}  {statistics.median(alls):11.3f}  "
              f"{med:13.1f}  {p95:10.1f}  {max(errs, default=float('nan')):10.1f}  {len(errs)}")
    if args.csv:
        with open(args.csv, "w") as f:
            f.write("product,x,y,z,step,error_mm\n")
            for r in rows:
                pl = r["placement"]
                for i, e in enumerate(r["errors_mm"]):
                    f.write(f"{r['product']},{pl['x']},{pl['y']},{pl['z']},{i},{e}\n")


if __name__ == "__main__":
    main()
