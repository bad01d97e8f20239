"""`actflex bench service`: the HTTP API under load.

K client threads each submit SB jobs and poll them to the end, keeping K jobs in flight, while
a sampler thread times `GET /api/jobs/{id}` and `GET /api/jobs/{id}/trace` of a job in flight.
With `--start` it first starts a server of its own (`actflex serve` on a free port, a temporary
database, no 3D view) and also reads its workers' peak memory from /proc before stopping it.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import tempfile
import threading
import time
from collections import Counter
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx

from app.bench.memory import peak_rss_mb
from app.bench.serve import start_api

TERMINAL = ("succeeded", "failed", "cancelled")


@dataclass
class ServiceSpec:
    """What to submit, how many at once, and to which server."""

    url: str = "http://127.0.0.1:8000"
    jobs: int = 10
    concurrency: int = 1
    start: bool = False
    workers: int | None = None
    robot: str = "panda"
    scene: str = "SB"
    placement: str = '{"x": 0, "y": 0, "z": 0}'
    models: str | None = None
    sample_s: float = 0.1
    task: str = "Disassemble the battery pack"


def percentile(values: list[float], pct: float) -> float | None:
    """The `pct` percentile by linear interpolation (None for no values)."""
    if not values:
        return None
    ordered = sorted(values)
    rank = (len(ordered) - 1) * pct / 100
    lo = int(rank)
    hi = min(lo + 1, len(ordered) - 1)
    return ordered[lo] + (ordered[hi] - ordered[lo]) * (rank - lo)


@contextmanager
def own_server(workers: int) -> Iterator[tuple[str, subprocess.Popen]]:
    """`actflex serve` on a free port with a temporary database; yields (url, process)."""
    with tempfile.TemporaryDirectory(prefix="actflex-bench-") as tmp:
        log = open(Path(tmp) / "server.log", "wb")  # noqa: SIM115 (closed below)
        try:
            proc, url = start_api({"ACTFLEX_DATABASE_URL": f"sqlite:///{Path(tmp) / 'bench.db'}"},
                                  log=log, workers=workers)
        except RuntimeError as exc:
            log.close()
            raise RuntimeError(f"{exc}: {(Path(tmp) / 'server.log').read_text()[-2000:]}") from None
        try:
            yield url, proc
        finally:
            proc.terminate()
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
            log.close()


class Sampler(threading.Thread):
    """Times job and trace reads of a job in flight every `interval` seconds."""

    def __init__(self, url: str, in_flight: dict[str, float], interval: float):
        super().__init__(name="read-sampler", daemon=True)
        self.url, self.in_flight, self.interval = url, in_flight, interval
        self.job_ms: list[float] = []
        self.trace_ms: list[float] = []
        self.concurrency_seen: list[int] = []
        self.stop = threading.Event()

    def run(self) -> None:
        with httpx.Client(base_url=self.url, timeout=30) as client:
            while not self.stop.wait(self.interval):
                ids = list(self.in_flight)
                if not ids:
                    continue
                job_id = ids[len(self.job_ms) % len(ids)]
                for path, sink in ((f"/api/jobs/{job_id}", self.job_ms),
                                   (f"/api/jobs/{job_id}/trace", self.trace_ms)):
                    t0 = time.perf_counter()
                    client.get(path).raise_for_status()
                    sink.append((time.perf_counter() - t0) * 1000)
                self.concurrency_seen.append(len(ids))


def _one_job(url: str, spec: ServiceSpec, drawing: bytes,
             in_flight: dict[str, float]) -> dict[str, Any]:
    """Submit one job, poll it to its end; the client's wall time and the final job."""
    data = {"task": spec.task, "robot": spec.robot, "scene": spec.scene,
            "placement": spec.placement}
    if spec.models:
        data["models"] = spec.models
    with httpx.Client(base_url=url, timeout=30) as client:
        t0 = time.perf_counter()
        response = client.post("/api/jobs", data=data,
                               files={"cad_image": ("cad.png", drawing, "image/png")})
        if response.status_code != 202:
            raise RuntimeError(f"submit failed: {response.status_code} {response.text}")
        job_id = response.json()["id"]
        in_flight[job_id] = t0
        try:
            while (job := client.get(f"/api/jobs/{job_id}").json())["status"] not in TERMINAL:
                time.sleep(0.05)
        finally:
            in_flight.pop(job_id, None)
        wall = time.perf_counter() - t0
        trace = client.get(f"/api/jobs/{job_id}/trace").json()
    return {"id": job_id, "wall_s": wall, "job": job, "trace": trace}


def _measure(url: str, spec: ServiceSpec) -> dict[str, Any]:
    """Run the load against `url` and summarise it."""
    drawing = httpx.get(f"{url}/api/scenes/{spec.scene}/cad", timeout=30) \
        .raise_for_status().content
    in_flight: dict[str, float] = {}
    sampler = Sampler(url, in_flight, spec.sample_s)
    sampler.start()
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    with ThreadPoolExecutor(spec.concurrency) as pool:
        done = list(pool.map(lambda _: _one_job(url, spec, drawing, in_flight),
                             range(spec.jobs)))
    total = time.perf_counter() - t0
    sampler.stop.set()
    sampler.join()
    return {**summarise(done, sampler, total, spec), "load_average_at_start": load,
            "load_average_at_end": os.getloadavg()[0]}


def summarise(done: list[dict[str, Any]], sampler: Sampler, total_s: float,
              spec: ServiceSpec) -> dict[str, Any]:
    """The figures the issue asks for, from the finished jobs and the read samples."""
    walls = [d["wall_s"] for d in done]
    sims = [d["job"]["sim_time"] for d in done]
    server = [d["job"]["finished_at"] - d["job"]["created_at"] for d in done
              if d["job"].get("finished_at")]
    steps = sum(len(d["job"].get("steps") or []) for d in done)
    calls = sum(len(d["trace"]) for d in done)
    per_module = Counter(c["module"] for d in done for c in d["trace"])
    statuses = Counter(d["job"]["status"] for d in done)

    def stats(values: list[float], *pcts: float) -> dict[str, float | None]:
        out: dict[str, float | None] = {"median": percentile(values, 50)}
        for pct in pcts:
            out[f"p{pct:g}"] = percentile(values, pct)
        return out

    return {
        "jobs": spec.jobs, "concurrency": spec.concurrency, "robot": spec.robot,
        "scene": spec.scene, "statuses": dict(statuses), "total_wall_s": total_s,
        "job_wall_s": stats(walls, 95), "server_wall_s": stats(server, 95),
        "sim_time_s": stats(sims),
        "sim_over_wall_median": statistics.median(s / w for s, w in zip(sims, walls,
                                                                       strict=True)),
        "job_read_ms": stats(sampler.job_ms, 99), "trace_read_ms": stats(sampler.trace_ms, 99),
        "read_samples": len(sampler.job_ms),
        "jobs_in_flight_while_sampling": stats([float(c) for c in sampler.concurrency_seen]),
        "model_calls_per_step": calls / steps if steps else None,
        "model_calls_per_step_by_module": {m: n / steps for m, n in per_module.items()}
        if steps else {},
    }


def run_service_bench(spec: ServiceSpec) -> dict[str, Any]:
    """Measure a running server, or one started here with `spec.start`."""
    if not spec.start:
        return _measure(spec.url, spec)
    workers = spec.workers or spec.concurrency
    with own_server(workers) as (url, _proc):
        pids = httpx.get(f"{url}/api/health", timeout=10).json().get("local_worker_pids", [])
        report = _measure(url, spec)
        # What the workers ran at (ACTFLEX_WORKER_NICE, 10 unless set), read once they had
        # started for sure (a spawned worker renices itself after its imports).
        report["worker_nice"] = {str(pid): os.getpriority(os.PRIO_PROCESS, pid) for pid in pids}
        report["workers"] = workers
        report["worker_peak_rss_mb"] = {str(pid): peak_rss_mb(pid) for pid in pids}
    return report


def _fmt(stats: dict[str, float | None], unit: str, scale: float = 1.0) -> str:
    suffix = f" {unit}" if unit else ""
    return ", ".join(f"{k} {v * scale:.1f}{suffix}" if v is not None else f"{k} -"
                     for k, v in stats.items())


def format_report(r: dict[str, Any]) -> str:
    """The report as a few plain lines."""
    lines = [
        f"{r['jobs']} {r['scene']} jobs on {r['robot']} at concurrency {r['concurrency']}: "
        f"{json.dumps(r['statuses'])} in {r['total_wall_s']:.1f} s (load average "
        f"{r['load_average_at_start']:.1f} -> {r['load_average_at_end']:.1f}, "
        f"{os.cpu_count()} cores)",
        f"job wall time, submit to end (client): {_fmt(r['job_wall_s'], 's')}",
        f"job wall time, created to finished (server): {_fmt(r['server_wall_s'], 's')}",
        f"simulated time per job: {_fmt(r['sim_time_s'], 's')}; simulated / wall (median) "
        f"{r['sim_over_wall_median']:.1f}x",
        f"GET /api/jobs/{{id}} while jobs run: {_fmt(r['job_read_ms'], 'ms')}",
        f"GET /api/jobs/{{id}}/trace while jobs run: {_fmt(r['trace_read_ms'], 'ms')} "
        f"({r['read_samples']} samples, jobs in flight "
        f"{_fmt(r['jobs_in_flight_while_sampling'], '')})",
        f"model calls per step: {r['model_calls_per_step']:.2f} "
        + json.dumps({m: round(v, 2) for m, v in r["model_calls_per_step_by_module"].items()}),
    ]
    if "worker_peak_rss_mb" in r:
        lines.append("peak RSS per worker: " + ", ".join(
            f"pid {pid} {mb:.0f} MiB" if mb else f"pid {pid} -"
            for pid, mb in r["worker_peak_rss_mb"].items()))
    if r.get("worker_nice"):
        lines.append("worker niceness: " + ", ".join(sorted({str(n) for n in
                                                              r["worker_nice"].values()})))
    return "\n".join(lines)
