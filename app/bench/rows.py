"""One flat row per finished run, read back from the store, and the runs.csv file."""

from __future__ import annotations

import csv
import math
import statistics
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from app.store import queries as q
from app.store.db import Database
from app.store.outcome import job_outcome

METRICS = ("cells", "cells_and_case", "all")
PERCEPTION_COLUMNS = ("perception_error_median_mm", "perception_error_max_mm",
                      "perception_errors_mm")
BASE_COLUMNS = ("robot", "product", "x", "y", "z", "realism", "job_id", "status", "outcome",
                "success", "failure_reason", "failure_step", "error", *METRICS, "wall_s", "queue_s",
                "sim_time_s", "sim_speedup", "models", "model_calls", "steps_planned", "steps_done",
                "planning_time_s", *PERCEPTION_COLUMNS, "parts_by_cup", "parts_by_jaws",
                "tool_changes", "tool_change_s")


def _failure(job: Any, steps: list[Any]) -> tuple[str, str]:
    """The run's failure reason and the step it happened at ('' if the run went through).

    A job can succeed with a step skipped (an unanswered prompt under the skip policy), so
    the first step that did not succeed is reported too."""
    bad = next((s for s in steps if s.status in ("failed", "skipped")), None)
    step = str(bad.index) if bad is not None else ""
    if job.status != "succeeded":
        return job.reason or job.status, step
    if bad is not None:
        return f"step_{bad.status}:{bad.reason or '?'}", step
    return "", ""


def step_error_mm(step: Any) -> float | None:
    """The step's perception error against ground truth (mm), if it recorded one."""
    value = (step.keypoint or {}).get("error_mm")
    return float(value) if value is not None else None


def perception_columns(steps: list[Any]) -> dict[str, Any]:
    """Median and max of the run's step errors, and every step's error joined by ';'.

    The list keeps one slot per step, in step order, left empty where a step has no error,
    so the n-th value belongs to step n."""
    per_step = [step_error_mm(s) for s in steps]
    errors = [e for e in per_step if e is not None]
    return {"perception_error_median_mm": round(statistics.median(errors), 2) if errors else None,
            "perception_error_max_mm": max(errors, default=None),
            "perception_errors_mm": ";".join("" if e is None else f"{e:g}" for e in per_step)}


def tool_columns(steps: list[Any]) -> dict[str, Any]:
    """The tool each step that ran took its part with, and the tool changes made before."""
    outcomes = [s.outcome or {} for s in steps if s.status == "succeeded"]
    changes = [c for s in steps for c in (s.outcome or {}).get("tool_changes") or []]
    return {"parts_by_cup": sum(o.get("tool") == "suction" for o in outcomes),
            "parts_by_jaws": sum(o.get("tool") == "parallel_jaw" for o in outcomes),
            "tool_changes": len(changes),
            "tool_change_s": round(sum(c["seconds"] for c in changes), 3)}


def parse_errors(row: dict[str, Any]) -> list[float]:
    """The step errors of a row (from run_row or runs.csv); none for rows written without them."""
    raw = row.get("perception_errors_mm") or ""
    return [float(v) for v in str(raw).split(";") if v.strip()]


def run_row(db: Database, job_id: str) -> dict[str, Any]:
    """Everything the benchmark reports about one job."""
    job, steps = q.job_with_steps(db, job_id)
    calls = q.job_trace(db, job_id)
    result = job.result or {}
    metrics = result.get("metrics") or {}
    placement = job.placement or {}
    reason, step = _failure(job, steps)
    wall = (job.finished_at - job.started_at) if job.finished_at and job.started_at else None
    planning = sum(seg.get("planning_time_s") or 0.0
                   for s in steps for seg in ((s.outcome or {}).get("segments") or []))
    row: dict[str, Any] = {
        "robot": job.robot, "product": job.scene, "x": placement.get("x"),
        "y": placement.get("y"), "z": placement.get("z"),
        "realism": ((job.scene_options or {}).get("realism") or {}).get("level", "none"),
        "job_id": job.id,
        # "succeeded (partial)" when a rule, a person or the step policy skipped a step.
        "status": job.status, "outcome": job_outcome(
            job.status, steps, (job.result or {}).get("left_in_place"))["label"],
        "success": int(job.status == "succeeded" and not reason),
        "failure_reason": reason, "failure_step": step, "error": (job.error or "")[:200],
        **{m: metrics.get(m) for m in METRICS},
        "wall_s": round(wall, 3) if wall is not None else None,
        "queue_s": round(job.started_at - job.created_at, 3) if job.started_at else None,
        "sim_time_s": round(job.sim_time, 3),
        "sim_speedup": round(job.sim_time / wall, 2) if wall else None,
        "models": models_label(job.models or {}), "model_calls": len(calls),
        "steps_planned": job.steps_planned,
        "steps_done": job.steps_done, "planning_time_s": round(planning, 3),
        **perception_columns(steps), **tool_columns(steps),
    }
    for part, dist in sorted((result.get("distances") or {}).items()):
        row[f"d_{part}"] = dist
    return row


def models_label(models: dict[str, str]) -> str:
    """The models a job ran on, short: one id when every module used it, else module=id pairs."""
    ids = set(models.values())
    if len(ids) == 1:
        return ids.pop()
    return " ".join(f"{module}={model}" for module, model in sorted(models.items()))


def write_rows(rows: list[dict[str, Any]], columns: list[str], path: Path) -> None:
    """A bench's rows as CSV with these columns, in that order."""
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)


def print_row(row: dict[str, Any], columns: list[str]) -> None:
    """A bench's row as `column=value` pairs on stderr, as the run goes."""
    print("  ".join(f"{k}={row[k]}" for k in columns), file=sys.stderr)


def run_into_csv(run_jobs: Callable[[Any, Path], list[dict[str, Any]]], spec: Any,
                 columns: list[str], name: str) -> list[dict[str, Any]]:
    """`run_jobs(spec, folder)` with a throw-away folder, its rows written as CSV `name` in
    `spec.out`; the rows."""
    spec.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        rows = run_jobs(spec, Path(tmp))
    write_rows(rows, columns, spec.out / name)
    return rows


def write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    """runs.csv: the base columns, then one d_<part> column per part seen in any run."""
    parts = sorted({k for r in rows for k in r if k.startswith("d_")})
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=[*BASE_COLUMNS, *parts], restval="")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: "" if v is None or (isinstance(v, float) and math.isnan(v))
                             else v for k, v in row.items()})
