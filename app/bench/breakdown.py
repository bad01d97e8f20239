"""Where a job's wall time goes: `python -m app.bench.breakdown SB panda 5`.

Runs whole jobs in this process (after one warm-up job) with a timer around the functions that
dominate a job's profile, and prints the wall time per job spent in each, with its call count.
The timed functions overlap (a render happens inside `SimCell.sense`), so the rows do not add
up to the whole.
"""

from __future__ import annotations

import argparse
import collections
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pybullet as p

from app.bench.inprocess import run_one
from app.config import Settings
from app.jobs import hooks
from app.llm import recorder
from app.llm.registry import build_registry
from app.pipeline import geometry, keypoint_check
from app.sim import arm, cell, gripper, motion_clock, primitives
from app.store.db import open_database

SPENT: collections.Counter[str] = collections.Counter()
CALLS: collections.Counter[str] = collections.Counter()


def _timed(owner: Any, name: str, label: str) -> None:
    """Replace owner.name by a wrapper that adds its wall time to SPENT[label]."""
    inner: Callable[..., Any] = getattr(owner, name)

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            SPENT[label] += time.perf_counter() - start
            CALLS[label] += 1

    setattr(owner, name, wrapper)


TIMED = [
    (p, "stepSimulation", "physics steps (stepSimulation)"),
    (p, "getCameraImage", "camera renders (getCameraImage)"),
    (motion_clock.MotionClock, "_track_penetration", "penetration monitor"),
    (recorder.ModuleCaller, "call", "model calls (with the trace recorder)"),
    (arm.Arm, "drive", "arm drive"),
    (hooks.StoreHooks, "step_progress", "store writes of step progress"),
    (cell.SimCell, "__init__", "building the cell"),
    (p, "calculateInverseKinematics", "IK (calculateInverseKinematics)"),
    (gripper.VacuumCup, "follow", "cup placement"),
    (keypoint_check, "refine_keypoint", "keypoint refinement"),
    (primitives, "plan_joint_path", "joint-space planning"),
    (geometry, "surface_heights", "surface heights from depth"),
    (geometry, "frame_pose", "marker pose"),
]
# Each entry names the function where its callers look it up (a module attribute or a class),
# so the wrapper is the one that runs; tests/bench/test_breakdown.py checks each is called.


def main(argv: list[str] | None = None) -> dict[str, tuple[float, int]]:
    """Time `jobs` jobs of one product on one robot, print the breakdown and return it
    (label -> milliseconds per job, calls per job)."""
    ap = argparse.ArgumentParser(prog="python -m app.bench.breakdown")
    ap.add_argument("product", nargs="?", default="SB")
    ap.add_argument("robot", nargs="?", default="panda")
    ap.add_argument("jobs", nargs="?", type=int, default=5)
    args = ap.parse_args(argv)
    originals = [(owner, name, getattr(owner, name)) for owner, name, _label in TIMED]
    for owner, name, label in TIMED:
        _timed(owner, name, label)
    try:
        return _run(args)
    finally:  # the process goes on as it was (a test runs this among others)
        for owner, name, original in originals:
            setattr(owner, name, original)


def _run(args: argparse.Namespace) -> dict[str, tuple[float, int]]:
    """The warm-up job, then the timed ones."""
    placement = {"x": 0.0, "y": 0.0, "z": 0.0}
    with tempfile.TemporaryDirectory() as tmp:
        settings = Settings(database_url=f"sqlite:///{Path(tmp) / 'bench.db'}", workers=0)
        db = open_database(settings.database_url)
        registry = build_registry(settings)
        run_one(db, settings, registry, args.product, placement, robot=args.robot)  # warm-up
        SPENT.clear()
        CALLS.clear()
        start = time.perf_counter()
        for _ in range(args.jobs):
            run_one(db, settings, registry, args.product, placement, robot=args.robot)
        per_job = (time.perf_counter() - start) / args.jobs
        db.dispose()
    print(f"{args.product} on {args.robot}, mean of {args.jobs} jobs: {per_job:.3f} s per job")
    rows = {label: (spent / args.jobs * 1000, CALLS[label] // args.jobs)
            for label, spent in SPENT.most_common()}
    for label, (ms, calls) in rows.items():
        print(f"  {label:42s} {ms:8.1f} ms  x{calls}")
    return rows


if __name__ == "__main__":
    main()
