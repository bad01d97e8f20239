"""`actflex bench stop-trouble`: the safety stop while the store is in trouble.

For each condition a real service (`actflex serve`, one worker process, the cell paced at real
time) runs SB jobs on a fresh SQLite store; each job is stopped through `POST
/api/jobs/{id}/stop` 1.5 s into its first pick-and-place, while:

- `calm`: nothing else happens (the reference);
- `locked`: another process holds the store's write lock (BEGIN IMMEDIATE) for `lock_s`;
- `disk_full`: the store's file system (a small tmpfs mounted for the run; needs root) is
  filled to the last byte for `lock_s`;
- `streams`: `streams` idle event streams are held open on a parked job.

Per stop it records the answer's status and time, the worker's `job.halted` latency (request to
the moment the heartbeat braked the arm; the control loop holds it still from its next tick),
how long the job took to park (after the trouble ended), whether any scene frame after the
halt shows the arm moved, the median `/api/health` time during the trouble, and what a
submission made during the trouble got (its status and time).
"""

from __future__ import annotations

import asyncio
import contextlib
import csv
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx

from app.bench.serve import start_api
from app.bench.stops import _held_still, _wait
from app.sim.cad import render_exploded
from app.sim.products import SB
from app.store import queries as q
from app.store.db import open_database

CONDITIONS = ("calm", "locked", "disk_full", "streams")
COLUMNS = ["condition", "stop", "answer_status", "answer_ms", "halt_ms", "phase", "parked_s",
           "held_still", "health_median_ms", "submit_status", "submit_s"]
INTO_MOTION_S = 1.5  # after the first action is recorded: the arm is moving


@dataclass
class TroubleSpec:
    """What to run: the conditions, stops per condition, the trouble's size, the output."""

    conditions: tuple[str, ...] = CONDITIONS
    stops: int = 3
    lock_s: float = 10.0  # how long the lock or the full disk lasts
    streams: int = 400
    out: Path = Path("docs/results/stop-trouble")
    notes: list[str] = field(default_factory=list)


@contextlib.contextmanager
def write_lock(db_path: Path, seconds: float) -> Iterator[None]:
    """Another process holds SQLite's write lock on the store for `seconds` from entry."""
    script = ("import sqlite3, sys, time\n"
              "c = sqlite3.connect(sys.argv[1], isolation_level=None, timeout=30)\n"
              "c.execute('BEGIN IMMEDIATE')\n"
              "print('locked', flush=True)\n"
              "time.sleep(float(sys.argv[2]))\n"
              "c.execute('ROLLBACK')\n")
    holder = subprocess.Popen([sys.executable, "-c", script, str(db_path), str(seconds)],
                              stdout=subprocess.PIPE, text=True)
    try:
        if holder.stdout is None or holder.stdout.readline().strip() != "locked":
            raise RuntimeError("the lock holder did not take the lock")
        yield
    finally:
        holder.wait(seconds + 30)


@contextlib.contextmanager
def tmpfs(folder: Path, size_mb: int = 48) -> Iterator[bool]:
    """A small tmpfs mounted on `folder` (True), or nothing when this user cannot mount."""
    folder.mkdir(parents=True, exist_ok=True)
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_mb}m", "tmpfs",
                              str(folder)], capture_output=True).returncode == 0
    try:
        yield mounted
    finally:
        if mounted:
            subprocess.run(["umount", "-l", str(folder)], capture_output=True)


@contextlib.contextmanager
def full_disk(folder: Path) -> Iterator[int]:
    """Fill `folder`'s file system to the last byte; yields the bytes written, frees them."""
    filler = folder / "filler"
    written = 0
    try:
        with filler.open("wb", buffering=0) as out:  # unbuffered: nothing left to flush
            chunk = b"\0" * (1 << 20)
            while True:
                try:
                    written += out.write(chunk) or 0
                except OSError:
                    chunk = chunk[: len(chunk) // 2]  # down to the last few bytes
                    if len(chunk) < 512:
                        break
        yield written
    finally:
        filler.unlink(missing_ok=True)


class IdleStreams(threading.Thread):
    """`count` event streams held open on one job (read as they come, which is never)."""

    def __init__(self, url: str, job_id: str, count: int):
        super().__init__(name="idle-streams", daemon=True)
        self.url, self.job_id, self.count = url, job_id, count
        self.open = 0
        self.ready = threading.Event()
        self._done: asyncio.Event | None = None
        self._loop: asyncio.AbstractEventLoop | None = None

    def run(self) -> None:
        asyncio.run(self._hold())

    async def _hold(self) -> None:
        self._loop, self._done = asyncio.get_running_loop(), asyncio.Event()
        limits = httpx.Limits(max_connections=self.count + 10)
        async with httpx.AsyncClient(base_url=self.url, limits=limits, timeout=None) as client:
            tasks = [asyncio.create_task(self._one(client)) for _ in range(self.count)]
            await self._done.wait()
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)

    async def _one(self, client: httpx.AsyncClient) -> None:
        async with client.stream("GET", f"/api/jobs/{self.job_id}/events") as response:
            if response.status_code != 200:
                raise RuntimeError(f"stream refused: {response.status_code}")
            self.open += 1
            if self.open >= self.count:
                self.ready.set()
            async for _ in response.aiter_raw():
                pass

    def close(self) -> None:
        if self._loop is not None and self._done is not None:
            self._loop.call_soon_threadsafe(self._done.set)
        self.join(10)


def _submit(client: httpx.Client, drawing: bytes) -> str:
    answer = client.post("/api/jobs", data={"task": SB.task, "scene": "SB"},
                         files={"cad_image": ("sb.png", drawing, "image/png")})
    answer.raise_for_status()
    return answer.json()["id"]


def _health_ms(client: httpx.Client, count: int = 10) -> float:
    times = []
    for _ in range(count):
        started = time.perf_counter()
        client.get("/api/health")
        times.append((time.perf_counter() - started) * 1000.0)
    return statistics.median(times)


class TroubleRun:
    """One condition: a service on a fresh store, and the stops made on its jobs."""

    def __init__(self, spec: TroubleSpec, condition: str, folder: Path):
        self.spec, self.condition, self.folder = spec, condition, folder
        folder.mkdir(parents=True, exist_ok=True)
        self.db_path = folder / "store.db"
        self.drawing = render_exploded(SB)
        self.rows: list[dict[str, Any]] = []

    def run(self) -> list[dict[str, Any]]:
        env = {"ACTFLEX_DATABASE_URL": f"sqlite:///{self.db_path}", "ACTFLEX_SIM_PACE": "1.0",
               "ACTFLEX_STOP_DIR": str(self.folder.parent / f"{self.condition}-stop")}
        log = (self.folder.parent / f"{self.condition}-server.log").open("wb")
        proc, url = start_api(env, log=log, workers=1)
        db = open_database(f"sqlite:///{self.db_path}")
        streams = None
        try:
            with httpx.Client(base_url=url, timeout=60) as client:
                if self.condition == "streams":
                    parked = _submit(client, self.drawing)
                    client.post(f"/api/jobs/{parked}/stop")  # parked: its stream stays idle
                    _wait(lambda: q.get_job(db, parked).status == "paused", 60)
                    streams = IdleStreams(url, parked, self.spec.streams)
                    streams.start()
                    if not streams.ready.wait(60):
                        raise RuntimeError(f"only {streams.open} streams opened")
                for number in range(1, self.spec.stops + 1):
                    self.rows.append(self.one_stop(client, db, number))
        finally:
            if streams is not None:
                streams.close()
            db.dispose()
            proc.terminate()
            proc.wait(30)
            log.close()
        return self.rows

    @contextlib.contextmanager
    def trouble(self) -> Iterator[None]:
        """The condition's trouble, for `lock_s` from entry (or as long as the block)."""
        if self.condition == "locked":
            with write_lock(self.db_path, self.spec.lock_s):
                yield
        elif self.condition == "disk_full":
            started = time.monotonic()
            with full_disk(self.folder):
                yield
                time.sleep(max(0.0, self.spec.lock_s - (time.monotonic() - started)))
        else:
            yield

    def one_stop(self, client: httpx.Client, db: Any, number: int) -> dict[str, Any]:
        job_id = _submit(client, self.drawing)
        moving = _wait(lambda: (steps := q.job_steps(db, job_id)) and steps[0].action, 120)
        if not moving:
            raise RuntimeError(f"job {job_id} never reached its first action")
        time.sleep(INTO_MOTION_S)
        submission: dict[str, Any] = {}
        with self.trouble():
            started, sent_at = time.perf_counter(), time.time()
            answer = client.post(f"/api/jobs/{job_id}/stop")
            answer_ms = (time.perf_counter() - started) * 1000.0
            # What a user submitting now sees (it waits for the store, on a thread of its own).
            submitter = threading.Thread(target=self._submit_timed, args=(client, submission))
            submitter.start()
            health = _health_ms(client)
        submitter.join(120)
        stopped = _wait(lambda: q.get_job(db, job_id).status != "running", 120)
        job = q.get_job(db, job_id)
        halts = [e for e in q.events_after(db, job_id, 0, 100_000) if e.type == "job.halted"]
        halt = halts[0].data if halts else {}
        parked_s = None
        if stopped and job.status == "paused":
            parked = [e for e in q.events_after(db, job_id, 0, 100_000)
                      if e.type == "job.paused"]
            # From the stored request, or from the press when the job parked before the
            # store took the request's record (a 202 answer).
            parked_s = round(parked[-1].created_at - (job.stop_requested_at or sent_at), 2)
        still = _held_still(db, job_id, halt["halted_at"]) if halt and job.status == "paused" \
            else None
        client.post(f"/api/jobs/{job_id}/cancel")
        return {"condition": self.condition, "stop": number, "answer_status": answer.status_code,
                "answer_ms": round(answer_ms, 1), "halt_ms": halt.get("latency_ms"),
                "phase": halt.get("phase"), "parked_s": parked_s, "held_still": still,
                "health_median_ms": round(health, 1), **submission}

    def _submit_timed(self, client: httpx.Client, into: dict[str, Any]) -> None:
        started = time.perf_counter()
        answer = client.post("/api/jobs", data={"task": SB.task, "scene": "SB"},
                             files={"cad_image": ("sb.png", self.drawing, "image/png")})
        into.update(submit_status=answer.status_code,
                    submit_s=round(time.perf_counter() - started, 2))
        if answer.status_code == 202:
            client.post(f"/api/jobs/{answer.json()['id']}/cancel")


def run_trouble(spec: TroubleSpec) -> tuple[list[dict[str, Any]], list[str]]:
    """Every condition in turn; writes stop-trouble.csv and summary.md; (rows, summary)."""
    spec.out.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="actflex-trouble-") as scratch:
        for condition in spec.conditions:
            folder = Path(scratch) / condition
            with tmpfs(folder) if condition == "disk_full" else _plain(folder) as ready:
                if not ready:
                    spec.notes.append(f"{condition}: skipped (mounting a tmpfs needs root)")
                    continue
                rows += TroubleRun(spec, condition, folder).run()
    with (spec.out / "stop-trouble.csv").open("w", newline="") as out:
        writer = csv.DictWriter(out, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    summary = [f"{spec.stops} stops per condition, SB at real time, one worker, "
               f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}; lock and full disk "
               f"last {spec.lock_s:g} s, {spec.streams} idle streams.", "",
               "| condition | stops | answer | answer median ms | halt median ms | halt max ms "
               "| parked median s | arm moved after halt | health median ms |",
               "|---|---|---|---|---|---|---|---|---|"]
    for condition in spec.conditions:
        mine = [r for r in rows if r["condition"] == condition]
        if mine:
            summary.append(_summary_row(condition, mine))
    summary += ["", *spec.notes]
    (spec.out / "summary.md").write_text("\n".join(summary) + "\n")
    return rows, summary


def _median(values: list[float], fmt: str = ".0f") -> str:
    return format(statistics.median(values), fmt) if values else "-"


def _summary_row(condition: str, mine: list[dict[str, Any]]) -> str:
    """One condition's line of the summary table."""
    halts = [r["halt_ms"] for r in mine if r["halt_ms"] is not None]
    parks = [r["parked_s"] for r in mine if r["parked_s"] is not None]
    codes = ", ".join(sorted({str(r["answer_status"]) for r in mine}))
    moved = sum(r["held_still"] is False for r in mine)
    return (f"| {condition} | {len(mine)} | {codes} | {_median([r['answer_ms'] for r in mine])} "
            f"| {_median(halts)} | {max(halts) if halts else '-'} | {_median(parks, '.1f')} "
            f"| {moved} | {_median([r['health_median_ms'] for r in mine])} |")


@contextlib.contextmanager
def _plain(folder: Path) -> Iterator[bool]:
    folder.mkdir(parents=True, exist_ok=True)
    yield True
