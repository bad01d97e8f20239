"""`actflex bench jaws`: the device taken apart by the Panda with its own hand and with the cup,
side by side: which tool each part got, which parts the jaws refused and why.

Each run is one in-process job on a store of its own (app/bench/inprocess.py), every module
symbolic. A part the camera cannot see asks a person, and the bench answers `skip` (the lid a
person took off: scene_options.missing), as an operator would; a part the plan does not have
(a distractor of the realistic camera's) it answers `ignore`.
"""

from __future__ import annotations

import tempfile
import threading
from collections import Counter
from dataclasses import dataclass
from typing import Any

from app.bench.inprocess import run_one
from app.config import Settings
from app.jobs.runner import run_job
from app.llm.registry import build_registry
from app.store import queries as q
from app.store.db import open_database
from app.store.questions import answer_prompt, list_prompts

# (robot, parts left out of the scene): the hand with the lid on and off, and the cup.
RUNS = [("panda_hand", []), ("panda_hand", ["lid"]), ("panda", [])]
MAX_ANSWERS = 3  # prompts answered per job before the bench gives up on it


@dataclass
class JawRow:
    """One step of one run: what the part was, the tool that took it or why none could."""

    robot: str
    missing: str
    placement: str
    part: str
    status: str
    tool: str
    why: str
    wall_s: float


def run_jaws_bench(product: str = "DEVICE", placements: list[dict[str, float]] | None = None,
                   realism: dict[str, Any] | None = None) -> list[JawRow]:
    """Every run of RUNS on `product` at each placement (the nominal one by default), with
    the camera and cell `realism` (scene_options.realism; None: perfect), a row per step."""
    rows: list[JawRow] = []
    for placement in placements or [{}]:
        rows += _runs_at(product, placement, realism)
    return rows


def _runs_at(product: str, placement: dict[str, float],
             realism: dict[str, Any] | None) -> list[JawRow]:
    """The runs of RUNS at one placement, each on a store of its own."""
    rows: list[JawRow] = []
    with tempfile.TemporaryDirectory() as folder:
        url = f"sqlite:///{folder}/store.db"
        settings = Settings(database_url=url, workers=0, viser_port=0)
        db, registry = open_database(url), build_registry(settings)
        for robot, missing in RUNS:
            scene = {**({"missing": missing} if missing else {}),
                     **({"realism": realism} if realism else {})}
            run = run_one(db, settings, registry, product, placement, robot=robot,
                          scene_options=scene or None, pipeline={"memory": False})
            wall = float(run["wall_s"])
            steps = answered(db, settings, registry, run["id"])
            where = ",".join(f"{k}={v:g}" for k, v in placement.items()) or "nominal"
            rows += [_row(robot, missing, where, step, wall) for step in steps]
    return rows


def answered(db: Any, settings: Settings, registry: Any, job_id: str) -> list[Any]:
    """The job's steps after its questions are answered as an operator would (a missing part
    skipped, an unplanned one ignored) and the job run on, MAX_ANSWERS at most."""
    for _ in range(MAX_ANSWERS):
        open_prompts = [p for p in list_prompts(db, job_id) if p.answer is None]
        if not open_prompts:
            break
        asked = open_prompts[0]
        answer_prompt(db, job_id, asked.id,
                      "skip" if "skip" in (asked.choices or []) else "ignore")
        run_job(db, settings, registry, q.claim_job(db, "bench", 600, 3), "bench",
                threading.Event())
    return q.job_with_steps(db, job_id)[1]


def _row(robot: str, missing: list[str], where: str, step: Any, wall: float) -> JawRow:
    """A step as the table shows it."""
    outcome = step.outcome or {}
    grasps = outcome.get("grasps") or {}
    refused = sorted({f"{c['axis']} {c['reason']}" for c in grasps.get("refused") or []})
    why = step.reason or ""
    if outcome.get("tool") == "parallel_jaw" and grasps.get("feasible"):
        best = grasps["feasible"][0]
        why = f"{best['axis']} side, {best['width_m'] * 100:.1f} cm across"
    if refused:
        why += ("; refused: " if why else "refused: ") + ", ".join(refused)
    return JawRow(robot=robot, missing=",".join(missing) or "-", placement=where,
                  part=(step.entity or {}).get("name") or "?", status=step.status,
                  tool=outcome.get("tool") or "-", why=why, wall_s=wall)


def format_table(rows: list[JawRow]) -> str:
    """The rows as a fixed-width table."""
    head = f"{'robot':<11} {'missing':<8} {'part':<8} {'status':<10} {'tool':<13} why"
    lines = [head, "-" * len(head)]
    lines += [f"{r.robot:<11} {r.missing:<8} {r.part:<8} {r.status:<10} {r.tool:<13} {r.why}"
              for r in rows]
    return "\n".join(lines)


def format_summary(rows: list[JawRow]) -> str:
    """How often each robot's part ended how, with which tool, over the placements run (the
    steps a failed one left unrun are not counted)."""
    placements = len({r.placement for r in rows})
    counts = Counter((r.robot, r.missing, r.part, r.status, r.tool, r.why.split(";")[0]
                      if r.status == "failed" else "") for r in rows if r.status != "not_run")
    head = f"{'robot':<11} {'missing':<8} {'part':<8} {'status':<10} {'tool':<13} {'n':>5}  why"
    lines = [head, "-" * len(head)]
    lines += [f"{robot:<11} {missing:<8} {part:<8} {status:<10} {tool:<13} "
              f"{n:>2}/{placements:<2}  {why}"
              for (robot, missing, part, status, tool, why), n in sorted(counts.items())]
    return "\n".join(lines)
