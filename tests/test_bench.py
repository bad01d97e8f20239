"""`actflex bench grid` on a tiny grid: real jobs, real worker processes, resumable."""

from __future__ import annotations

import csv
import json

from app.cli import main

PLACEMENTS = json.dumps([{"x": 0.0, "y": 0.0, "z": 0.0}, {"x": 0.1, "y": -0.1, "z": 0.1}])


def test_grid_writes_runs_tables_and_plot_and_resumes(tmp_path, capsys):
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
    tables = (out / "tables.md").read_text()
    assert "All parts (paper Table 8)" in tables and "(0.688)" in tables  # Panda SB, paper
    assert (out / "grid.png").read_bytes().startswith(b"\x89PNG")
    capsys.readouterr()

    main(args)  # the same command again: nothing new is run
    assert "0 new, 2 already finished" in capsys.readouterr().err
    again = list(csv.DictReader((out / "runs.csv").open()))
    assert [r["job_id"] for r in again] == [r["job_id"] for r in rows]
