"""`actflex bench grid --workers 0` on both backends: the grid is queued in the shared store
and run by an `actflex worker` started apart (as on another host); its rows are the jobs'."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys

import pytest
from conftest import BACKENDS, ROOT

from app.cli import main

PLACEMENTS = json.dumps([{"x": 0.0, "y": 0.0, "z": 0.0}])


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_grid_waits_for_workers_started_apart(backend, request, tmp_path, monkeypatch, capsys):
    out = tmp_path / "grid"
    out.mkdir()
    url = request.getfixturevalue("pg_url") if backend == "postgresql" else \
        f"sqlite:///{(out / 'bench.db').resolve()}"
    monkeypatch.setenv("ACTFLEX_DATABASE_URL", url)
    env = {**os.environ, "ACTFLEX_DATABASE_URL": url, "ACTFLEX_PROMPT_TIMEOUT_S": "0",
           "PYTHONPATH": str(ROOT)}
    worker = subprocess.Popen([sys.executable, "-m", "app.cli", "worker"], cwd=tmp_path,
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        main(["bench", "grid", "--robots", "panda", "--products", "SB", "--placements",
              PLACEMENTS, "--workers", "0", "--out", str(out)])
    finally:
        worker.send_signal(signal.SIGTERM)
        worker.wait(30)
    assert "waiting for workers started apart" in capsys.readouterr().err
    [row] = list(csv.DictReader((out / "runs.csv").open()))
    assert (row["robot"], row["product"], row["status"]) == ("panda", "SB", "succeeded"), row
    assert float(row["all"]) >= 0.9 and int(row["model_calls"]) > 0
    assert (out / "bench.db").exists() == (backend == "sqlite")
