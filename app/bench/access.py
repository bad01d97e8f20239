"""`actflex bench access`: admission control under a burst, and what a key costs a read.

Starts its own server (no workers, so nothing leaves the queue) on 127.0.0.1 with a small
queue, fires concurrent submissions with no key, then with two keys, and times reads of one job
without and with a key. Prints the figures and writes them to a CSV.
"""

from __future__ import annotations

import csv
import statistics
import subprocess
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import httpx

from app.bench.serve import start_api
from app.sim.cad import render_exploded
from app.sim.products import SB
from app.store import keys
from app.store.db import open_database


@dataclass
class AccessSpec:
    """The burst: how many submissions, how many at once, and the limits they meet."""

    burst: int = 100
    concurrency: int = 16
    max_queued: int = 50
    per_key: int = 30
    reads: int = 200
    out: Path = Path("docs/results/access")


def _serve(db_path: Path, spec: AccessSpec) -> tuple[subprocess.Popen, str]:
    """`actflex serve` with no workers and the spec's limits; waits until it answers."""
    try:
        return start_api({"ACTFLEX_DATABASE_URL": f"sqlite:///{db_path}",
                          "ACTFLEX_MAX_QUEUED_JOBS": str(spec.max_queued),
                          "ACTFLEX_MAX_JOBS_PER_KEY": str(spec.per_key)})
    except RuntimeError as exc:
        raise SystemExit(f"bench access: {exc}") from None


def _burst(url: str, drawing: bytes, n: int, concurrency: int, key: str | None) -> list[int]:
    """The status codes of n concurrent submissions."""
    headers = {"Authorization": f"Bearer {key}"} if key else {}

    def submit(_: int) -> int:
        return httpx.post(f"{url}/api/jobs", headers=headers, timeout=120,
                          files={"cad_image": ("cad.png", drawing, "image/png")},
                          data={"task": "Disassemble the battery pack"}).status_code

    with ThreadPoolExecutor(concurrency) as pool:
        return list(pool.map(submit, range(n)))


def _read_ms(url: str, job_id: str, n: int, key: str | None) -> float:
    """Median wall time of n reads of one job, in ms."""
    headers = {"Authorization": f"Bearer {key}"} if key else {}
    times = []
    with httpx.Client(base_url=url, headers=headers) as client:
        for _ in range(n):
            start = time.perf_counter()
            client.get(f"/api/jobs/{job_id}").raise_for_status()
            times.append((time.perf_counter() - start) * 1000)
    return statistics.median(times)


def _pause_and_resume(url: str, drawing: bytes, spec: AccessSpec, key: str) -> tuple[int, int]:
    """Pause the key's queued jobs, submit as many again, resume the paused ones: how many
    submissions, then how many resumes, were accepted (the limit must hold on resume)."""
    with httpx.Client(base_url=url, headers={"Authorization": f"Bearer {key}"},
                      timeout=60) as c:
        mine = [j["id"] for j in c.get("/api/jobs", params={"status": "queued", "limit": 500}
                                       ).json() if j.get("submitted_by") == "bench-a"]
        for job_id in mine:
            c.post(f"/api/jobs/{job_id}/pause")
        again = _burst(url, drawing, len(mine), spec.concurrency, key)
        resumed = [c.post(f"/api/jobs/{job_id}/resume").status_code for job_id in mine]
    return again.count(202), resumed.count(200)


def run_access_bench(spec: AccessSpec) -> list[dict[str, object]]:
    """Every figure as one row: what was measured, its value, and its unit."""
    drawing = render_exploded(SB)
    with tempfile.TemporaryDirectory() as scratch:
        db_path = Path(scratch) / "access.db"
        proc, url = _serve(db_path, spec)
        try:
            codes = _burst(url, drawing, spec.burst, spec.concurrency, None)
            job_id = httpx.get(f"{url}/api/jobs", params={"limit": 1}).json()[0]["id"]
            open_ms = _read_ms(url, job_id, spec.reads, None)
            db = open_database(f"sqlite:///{db_path}")
            first, second = (keys.create_key(db, "bench-a", "operator"),
                             keys.create_key(db, "bench-b", "operator"))
            keyed_ms = _read_ms(url, job_id, spec.reads, first)
            # Empty the queue (cancel everything) so the per-key share is what binds next.
            with httpx.Client(base_url=url, headers={"Authorization": f"Bearer {first}"}) as c:
                for job in c.get("/api/jobs", params={"limit": 500}).json():
                    c.post(f"/api/jobs/{job['id']}/cancel")
            mine = _burst(url, drawing, spec.per_key + 10, spec.concurrency, first)
            other = _burst(url, drawing, 10, spec.concurrency, second)
            bypass = _pause_and_resume(url, drawing, spec, first)
            for name in ("bench-a", "bench-b"):  # every key revoked: the service stays closed
                keys.revoke_key(db, name)
            db.dispose()
            closed = (httpx.get(f"{url}/api/jobs").status_code,
                      _burst(url, drawing, 1, 1, None)[0],
                      httpx.get(f"{url}/api/health").json().get("auth"))
        finally:
            proc.terminate()
            proc.wait(30)
    return [
        {"figure": f"open burst accepted (queue limit {spec.max_queued})",
         "value": codes.count(202), "unit": f"of {spec.burst}"},
        {"figure": "open burst refused with 429", "value": codes.count(429),
         "unit": f"of {spec.burst}"},
        {"figure": "other statuses in the burst", "value": len(codes) - codes.count(202)
         - codes.count(429), "unit": "requests"},
        {"figure": f"one key's burst accepted (share {spec.per_key})", "value": mine.count(202),
         "unit": f"of {len(mine)}"},
        {"figure": "a second key's submissions accepted meanwhile", "value": other.count(202),
         "unit": f"of {len(other)}"},
        {"figure": "paused its queued jobs, submitted as many again: accepted",
         "value": bypass[0], "unit": f"of {spec.per_key}"},
        {"figure": "then resumed the paused ones: accepted", "value": bypass[1],
         "unit": f"of {spec.per_key}"},
        {"figure": "every key revoked, no key: GET /api/jobs, POST /api/jobs, health auth",
         "value": " / ".join(map(str, closed)), "unit": "status / status / mode"},
        {"figure": "GET /api/jobs/{id} median, open", "value": round(open_ms, 2), "unit": "ms"},
        {"figure": "GET /api/jobs/{id} median, with a key", "value": round(keyed_ms, 2),
         "unit": "ms"},
    ]


def write_report(rows: list[dict[str, object]], out: Path) -> Path:
    """access.csv in `out`; returns its path."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "access.csv"
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["figure", "value", "unit"])
        writer.writeheader()
        writer.writerows(rows)
    return path
