"""`actflex bench grid` on a tiny grid: real jobs, real worker processes, resumable."""

from __future__ import annotations

import csv
import json
import math
import re

import pytest

from app.bench.rows import write_csv
from app.bench.tables import render_tables
from app.cli import main

PLACEMENTS = json.dumps([{"x": 0.0, "y": 0.0, "z": 0.0}, {"x": 0.1, "y": -0.1, "z": 0.1}])


def test_grid_writes_runs_tables_and_plot_and_resumes(tmp_path, capsys, monkeypatch):
    # The service's queue limit is for its clients; a grid larger than it still runs whole.
    monkeypatch.setenv("ACTFLEX_MAX_QUEUED_JOBS", "1")
    out = tmp_path / "grid"
    args = ["bench", "grid", "--robots", "panda", "--products", "SB", "--placements",
            PLACEMENTS, "--models", '{"goal": "symbolic"}', "--workers", "1", "--out", str(out)]
    main(args)
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert [(r["robot"], r["product"], float(r["x"]), float(r["z"])) for r in rows] == [
        ("panda", "SB", 0.0, 0.0), ("panda", "SB", 0.1, 0.1)]
    for row in rows:
        assert row["status"] == "succeeded", row
        assert 0.0 <= float(row["all"]) <= 1.0
        assert {"d_lid", "d_cell", "d_case"} <= set(row)
        assert int(row["model_calls"]) > 0 and float(row["sim_time_s"]) > 0
        assert row["models"] == "symbolic"
        _assert_perception_columns(row)
    tables = (out / "tables.md").read_text()
    assert "All parts (paper Table 8)" in tables and "(0.688)" in tables  # Panda SB, paper
    assert "Models: symbolic" in tables
    _assert_perception_table(tables, rows)
    assert (out / "grid.png").read_bytes().startswith(b"\x89PNG")
    capsys.readouterr()

    main(args)  # the same command again: nothing new is run
    assert "0 new, 2 already finished" in capsys.readouterr().err
    again = list(csv.DictReader((out / "runs.csv").open()))
    assert [r["job_id"] for r in again] == [r["job_id"] for r in rows]


def _assert_perception_columns(row: dict[str, str]) -> None:
    """SB is lid then cell: one error per step, small, and the median/max agree with them."""
    errors = [float(v) for v in row["perception_errors_mm"].split(";")]
    assert len(errors) == int(row["steps_done"]) == 2, row
    assert all(math.isfinite(e) and 0.0 <= e < 20.0 for e in errors), errors
    median, top = float(row["perception_error_median_mm"]), float(row["perception_error_max_mm"])
    assert top == max(errors) and top >= median >= min(errors)
    assert math.isclose(median, sum(errors) / 2, abs_tol=0.01)


def _assert_perception_table(tables: str, rows: list[dict[str, str]]) -> None:
    """The Perception error table pools the steps of every placement of the cell."""
    assert "### Perception error" in tables
    line = next(x for x in tables.splitlines() if x.startswith("| panda | SB | "))
    steps, median, p95, top = (float(v) for v in re.findall(r"[\d.]+", line.split("SB")[1]))
    pooled = [float(v) for r in rows for v in r["perception_errors_mm"].split(";")]
    assert steps == len(pooled) == 4
    assert top == max(pooled) < 20.0 and median <= p95 <= top


def test_rows_written_before_the_perception_columns_still_report(tmp_path):
    old = {"robot": "panda", "product": "SB", "x": 0.0, "y": 0.0, "z": 0.0, "job_id": "j1",
           "status": "succeeded", "success": 1, "failure_reason": "", "failure_step": "",
           "error": "", "cells": 1.0, "cells_and_case": 1.0, "all": 1.0, "wall_s": 1.0,
           "queue_s": 0.0, "sim_time_s": 5.0, "sim_speedup": 5.0, "model_calls": 3,
           "steps_planned": 2, "steps_done": 2, "planning_time_s": 0.1}
    write_csv([old], tmp_path / "runs.csv")
    (row,) = csv.DictReader((tmp_path / "runs.csv").open())
    assert row["perception_errors_mm"] == row["perception_error_max_mm"] == ""
    assert "| panda | SB | 0 | | | |" in render_tables([old])


def test_grid_runs_several_realism_levels_side_by_side(tmp_path, capsys):
    out = tmp_path / "levels"
    main(["bench", "grid", "--robots", "panda", "--products", "SB", "--placements",
          json.dumps([{"x": 0.0, "y": 0.0, "z": 0.0}]), "--realism", "none,mild", "--seed", "4",
          "--models", '{"goal": "symbolic"}', "--workers", "1", "--out", str(out)])
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert [r["realism"] for r in rows] == ["none", "mild"]  # alternating, in the order given
    assert all(r["status"] == "succeeded" for r in rows), rows
    tables = (out / "tables.md").read_text()
    assert "### All parts by realism level" in tables and "| panda | SB | " in tables
    side = tables.split("### Levels side by side")[1].split("## Realism none")[0]
    level_rows = [line for line in side.splitlines() if line.startswith(("| none", "| mild"))]
    assert [line.split("|")[1].strip() for line in level_rows] == ["none", "mild"]
    assert level_rows[0].rstrip(" |").endswith("1.00")  # the first level is the yardstick
    assert "## Realism none" in tables and "## Realism mild" in tables
    for level in ("none", "mild"):
        assert (out / f"grid-{level}.png").read_bytes().startswith(b"\x89PNG")
    assert "grid-none.png, grid-mild.png" in capsys.readouterr().out


def test_unknown_realism_levels_are_refused(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["bench", "grid", "--realism", "none,foggy", "--out", str(tmp_path)])
    assert "realism levels are none, mild, realistic, harsh" in capsys.readouterr().err
