"""`actflex bench push`: what the live trace push (app/jobs/tracing.py) adds to a job's wall
time, against the push off, side by side.

A receiver of its own on 127.0.0.1 takes OTLP/HTTP posts (it decodes each request and counts
its spans, answering as a collector does); the jobs run in this process, one after the other,
alternating push on and push off so that a busy moment of the machine falls on both. Each
setting has its own store. The wall time of a job is measured around `run_job` and includes
the flush at its end; the first pair warms the process up and is not counted.
"""

from __future__ import annotations

import os
import statistics
import threading
import time
from dataclasses import dataclass
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

from app.bench.inprocess import run_one
from app.bench.rows import print_row, run_into_csv
from app.config import Settings
from app.jobs import tracing
from app.llm.registry import build_registry
from app.store.db import open_database

COLUMNS = ["push", "pair", "status", "wall_s", "spans_received"]
WARM_UP_PAIRS = 1


@dataclass
class PushSpec:
    """What `actflex bench push` runs."""

    pairs: int = 20
    product: str = "SB"
    out: Path = Path("bench-push")


class Receiver:
    """An OTLP/HTTP trace receiver on loopback that counts the spans it is sent (and keeps
    them with `keep`, for tests: each span's protobuf message)."""

    def __init__(self, keep: bool = False) -> None:
        from opentelemetry.proto.collector.trace.v1.trace_service_pb2 import (
            ExportTraceServiceRequest,
            ExportTraceServiceResponse,
        )

        receiver, self.spans, self._lock = self, 0, threading.Lock()
        self.kept: list[Any] = []
        answer = ExportTraceServiceResponse().SerializeToString()

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:  # noqa: N802 (http.server's naming)
                body = self.rfile.read(int(self.headers.get("content-length") or 0))
                request = ExportTraceServiceRequest.FromString(body)
                spans = [span for rs in request.resource_spans for scope in rs.scope_spans
                         for span in scope.spans]
                with receiver._lock:
                    receiver.spans += len(spans)
                    if keep:
                        receiver.kept += spans
                self.send_response(200)
                self.send_header("Content-Type", "application/x-protobuf")
                self.send_header("Content-Length", str(len(answer)))
                self.end_headers()
                self.wfile.write(answer)

            def log_message(self, *_args: Any) -> None:
                pass

        self._httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self._httpd.server_address[1]}"
        threading.Thread(target=self._httpd.serve_forever, daemon=True).start()

    def stop(self) -> None:
        self._httpd.shutdown()
        self._httpd.server_close()


def run_jobs(spec: PushSpec, base: Path) -> list[dict[str, Any]]:
    """`spec.pairs` pairs of jobs (after the warm-up pair), push on then off; a row per job."""
    receiver = Receiver()
    os.environ["OTEL_EXPORTER_OTLP_ENDPOINT"] = receiver.url
    pusher = tracing.start()
    stores = {}
    for name in ("on", "off"):
        url = f"sqlite:///{base / name}.db"
        settings = Settings(database_url=url, workers=0, viser_port=0)
        stores[name] = (open_database(url), settings, build_registry(settings))
    rows = []
    try:
        for pair in range(WARM_UP_PAIRS + spec.pairs):
            for name in ("on", "off") if pair % 2 == 0 else ("off", "on"):
                db_settings = stores[name]
                tracing.use(pusher if name == "on" else None)
                before = receiver.spans
                started = time.perf_counter()
                run = run_one(*db_settings, spec.product, {})  # type: ignore[misc]
                wall = time.perf_counter() - started
                time.sleep(0.05)  # the flush's answer is in; count what it carried
                rows.append({"push": name, "pair": pair - WARM_UP_PAIRS, "status": run["status"],
                             "wall_s": round(wall, 4), "spans_received": receiver.spans - before})
                print_row(rows[-1], COLUMNS)
    finally:
        tracing.use(pusher)
        tracing.shutdown()
        os.environ.pop("OTEL_EXPORTER_OTLP_ENDPOINT", None)
        receiver.stop()
        for db, _, _ in stores.values():
            db.dispose()
    return [r for r in rows if r["pair"] >= 0]


def summary(rows: list[dict[str, Any]]) -> str:
    """The medians side by side, the median of the per-pair ratios, and the spans sent."""
    wall = {name: [r["wall_s"] for r in rows if r["push"] == name] for name in ("on", "off")}
    on, off = statistics.median(wall["on"]), statistics.median(wall["off"])
    ratios = [a["wall_s"] / b["wall_s"] for a, b in zip(
        (r for r in rows if r["push"] == "on"), (r for r in rows if r["push"] == "off"),
        strict=True)]
    spans = [r["spans_received"] for r in rows if r["push"] == "on"]
    statuses = sorted({r["status"] for r in rows})
    return "\n".join([
        "| push | jobs | median wall s | spans a job (median) |", "|---|---|---|---|",
        f"| off | {len(wall['off'])} | {off:.3f} | 0 |",
        f"| on | {len(wall['on'])} | {on:.3f} | {statistics.median(spans):.0f} |",
        "",
        f"on/off, medians: {on / off:.4f} ({(on / off - 1) * 100:+.2f} %); median of the "
        f"per-pair ratios: {statistics.median(ratios):.4f}; statuses: {', '.join(statuses)}"])


def run_push_bench(spec: PushSpec) -> list[dict[str, Any]]:
    """Run the pairs; rows are written to push.csv in `spec.out`."""
    return run_into_csv(run_jobs, spec, COLUMNS, "push.csv")
