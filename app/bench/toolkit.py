"""`actflex bench toolkit`: what an operator's tools see of the service, printed.

A server of its own (one worker, JSON logs, the trace push to Arize Phoenix when it is
installed, started on 127.0.0.1 with a temporary store) runs 5 SB jobs, the first through
`actflex submit --watch`. Then: the job's span tree as Phoenix stores it, a `/metrics` scrape,
the JSON log lines of one job, and paging through `--many` jobs queued straight into a second
server's store (no worker) with `actflex jobs --all`, timed.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

from app.bench.serve import free_port, start_api
from app.sim.cad import render_exploded
from app.sim.products import SB
from app.store import queries as q
from app.store.db import open_database

TASK = "Disassemble the battery pack"


def tour(many: int) -> None:
    """Print each of the operator's views (see the module's docstring)."""
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        phoenix, phoenix_url = _phoenix(work)
        env = {"ACTFLEX_DATABASE_URL": f"sqlite:///{work}/a.db", "ACTFLEX_LOG_FORMAT": "json"}
        if phoenix_url:
            env |= {"OTEL_EXPORTER_OTLP_ENDPOINT": phoenix_url,
                    "OTEL_EXPORTER_OTLP_HEADERS": "x-project-name=toolkit"}
        log = open(work / "server.log", "wb")
        proc, url = start_api(env, workers=1, log=log)
        try:
            drawing = work / "sb.png"
            drawing.write_bytes(render_exploded(SB))
            watched = _actflex(url, "submit", str(drawing), "--task", TASK, "--watch")
            print("## actflex submit --watch\n" + watched)
            job_id = watched.splitlines()[0]
            with httpx.Client(base_url=url, timeout=60) as c:
                for _ in range(4):
                    _actflex(url, "submit", str(drawing), "--task", TASK, "--watch")
                metrics = c.get("/metrics").text
            print("## GET /metrics after 5 jobs (actflex_ lines)")
            print("\n".join(line for line in metrics.splitlines()
                            if line.startswith("actflex_") and "_bucket" not in line))
            time.sleep(1.0)
            lines = [ln for ln in (work / "server.log").read_text().splitlines()
                     if job_id in ln][:8]
            print("## JSON log lines of job " + job_id + "\n" + "\n".join(lines))
            if phoenix_url:
                print("## the job's spans as Phoenix stores them")
                print(_span_tree(phoenix_url, job_id))
        finally:
            proc.terminate()
            proc.wait(20)
            if phoenix is not None:
                phoenix.kill()
        _paging(work, many)


def _actflex(url: str, *args: str) -> str:
    env = {**os.environ, "ACTFLEX_URL": url, "COLUMNS": "120"}
    return subprocess.run([sys.executable, "-m", "app.cli", *args], env=env, check=True,
                          capture_output=True, text=True, timeout=300).stdout


def _phoenix(work: Path) -> tuple[subprocess.Popen | None, str | None]:
    """Phoenix on loopback ports of its own, or (None, None) when it is not installed."""
    try:
        import phoenix  # noqa: F401
    except ImportError:
        return None, None
    port, grpc = free_port(), free_port()
    env = {**os.environ, "PHOENIX_PORT": str(port), "PHOENIX_GRPC_PORT": str(grpc),
           "PHOENIX_HOST": "127.0.0.1", "PHOENIX_WORKING_DIR": str(work / "phoenix"),
           "PHOENIX_TELEMETRY_ENABLED": "false"}
    proc = subprocess.Popen([sys.executable, "-m", "phoenix.server.main", "serve"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    for _ in range(300):
        try:
            if httpx.get(f"{url}/healthz", timeout=1).status_code == 200:
                return proc, url
        except httpx.HTTPError:
            time.sleep(0.2)
    proc.kill()
    return None, None


def _span_tree(url: str, job_id: str) -> str:
    """The job's spans from Phoenix's REST API, indented under their parents."""
    time.sleep(2.0)  # the batch processor's last export
    body = httpx.get(f"{url}/v1/projects/toolkit/spans", params={"limit": 1000}, timeout=10)
    spans = [s for s in body.json()["data"] if s["context"]["trace_id"] == job_id]
    kids: dict[str | None, list[dict]] = {}
    for s in spans:
        kids.setdefault(s["parent_id"], []).append(s)
    out: list[str] = []

    def walk(parent: str | None, depth: int) -> None:
        for s in sorted(kids.get(parent, []), key=lambda s: s["start_time"]):
            attrs = s.get("attributes") or {}
            model = attrs.get("gen_ai.request.model")
            out.append(f"{'  ' * depth}{s['name']}" + (f"  [{model}]" if model else ""))
            walk(s["context"]["span_id"], depth + 1)

    walk(None, 0)
    return "\n".join(out)


def _paging(work: Path, many: int) -> None:
    """`many` queued jobs in a store no worker reads, listed page by page."""
    db = open_database(f"sqlite:///{work}/many.db")
    drawing = render_exploded(SB)
    for _ in range(many):
        q.create_job(db, cad_bytes=drawing, media_type="image/png", task=TASK, robot="panda",
                     scene="SB", placement={}, models={})
    db.dispose()
    proc, url = start_api({"ACTFLEX_DATABASE_URL": f"sqlite:///{work}/many.db"}, workers=0)
    try:
        start = time.perf_counter()
        listed = _actflex(url, "jobs", "--limit", "100", "--all")
        took = time.perf_counter() - start
        print(f"## actflex jobs --limit 100 --all over {many} jobs: {took:.2f} s")
        print(listed.rstrip().splitlines()[-1])
    finally:
        proc.terminate()
        proc.wait(20)


def add_toolkit_parser(kinds: argparse._SubParsersAction) -> None:
    """`actflex bench toolkit`."""
    parser = kinds.add_parser("toolkit", help="what an operator's tools see: the span tree in "
                              "Phoenix, /metrics, JSON logs, submit --watch, paging")
    parser.add_argument("--many", type=int, default=1200, help="jobs to page through")
    parser.set_defaults(func=lambda args: tour(args.many))
