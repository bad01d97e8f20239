"""`actflex bench tools`: the cup alone, the jaws alone and both on a tool changer, side by
side on the products where one tool cannot do a part: SB with a cell whose top will not seal
(`no_seal` over the whole face: the cup cannot, the jaws can) and DBP, whose cells stand 5 mm
apart (no room for a finger beside the first: the jaws cannot, the cup can).

Each run is one in-process job on a store of its own (app/bench/inprocess.py), every module
symbolic, at the nominal placement; a row per step says the tool that took the part, the tool
change before it and its time, or why no tool could.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from typing import Any

from app.bench.inprocess import run_one
from app.bench.jaws import answered
from app.config import Settings
from app.llm.registry import build_registry
from app.store.db import open_database

ROBOTS = ("ur10", "ur10_jaws", "ur10_changer")  # the cup, the jaws, both on a changer
# (product, scene_options, what is special about it)
CASES = [("SB", {"missing": ["lid"], "no_seal": {"part": "cell", "radius": 0.1}},
          "the cell's top does not seal"),
         ("DBP", {"missing": ["lid"]}, "cells 5 mm apart")]


@dataclass
class ToolRow:
    """One step of one run."""

    robot: str
    case: str
    part: str
    status: str
    tool: str
    change: str
    why: str


def run_tools_bench(robots: tuple[str, ...] = ROBOTS) -> list[ToolRow]:
    """Every robot on every case, a row per step."""
    rows: list[ToolRow] = []
    with tempfile.TemporaryDirectory() as folder:
        url = f"sqlite:///{folder}/store.db"
        settings = Settings(database_url=url, workers=0, viser_port=0)
        db, registry = open_database(url), build_registry(settings)
        for product, scene, words in CASES:
            for robot in robots:
                run = run_one(db, settings, registry, product, {}, robot=robot,
                              scene_options=scene, pipeline={"memory": False})
                steps = answered(db, settings, registry, run["id"])
                rows += [_row(robot, f"{product} ({words})", step) for step in steps]
    return rows


def _row(robot: str, case: str, step: Any) -> ToolRow:
    """A step as the table shows it: the tool, a change before it, or why it failed."""
    outcome = step.outcome or {}
    change = outcome.get("tool_change")
    refused = sorted({f"{c['axis']} {c['reason']}"
                      for c in (outcome.get("grasps") or {}).get("refused") or []})
    why = {"succeeded": "", "not_run": "the job ended before it"}.get(
        step.status, f"{step.reason}: {(step.error or '')[:200]}")
    if refused:
        why += ("; " if why else "") + "jaws refused: " + ", ".join(refused)
    return ToolRow(robot=robot, case=case, part=(step.entity or {}).get("name") or "-",
                   status=step.status, tool=outcome.get("tool") or "-",
                   change=f"{change['from']} -> {change['to']}, {change['seconds']:.1f} s"
                   if change else "-", why=why)


def format_table(rows: list[ToolRow]) -> str:
    """The rows as a markdown table."""
    lines = ["| case | robot | part | status | tool | change before | why, and the jaws refused |",
             "|---|---|---|---|---|---|---|"]
    lines += [f"| {r.case} | {r.robot} | {r.part} | {r.status} | {r.tool} | {r.change} | "
              f"{r.why} |" for r in rows]
    return "\n".join(lines)
