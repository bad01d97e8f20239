"""`actflex bench stops`: safety stops at random moments, and how fast they take effect.

Per pace (wall seconds per simulated second; 1 is real time, 0 as fast as the machine goes) a
worker process runs SB jobs from a fresh store while this process stops them, the way
`POST /api/jobs/{id}/stop` does (`app.store.control.request_stop`, which stores the request's
time), at a seeded random moment after the job was claimed; once the job has parked it is
resumed and stopped again, up to `STOPS_PER_JOB` times, after which it runs to its end and the
next job starts (so resumed jobs are seen to finish). Now and then a second job is submitted
while the worker is busy and stopped while still queued.

For each stop the store says everything measured: request to halt is the worker's
`job.halted` event (the moment its heartbeat saw the stop and the arm was braked) against the
stored request time, request to parked is the `job.paused` event's time. It also checks that
no scene frame after the halt shows the arm anywhere but where it parked.
"""

from __future__ import annotations

import csv
import math
import os
import random
import statistics
import tempfile
import time
from collections import Counter
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from app.bench.workers import WorkerPool
from app.config import Settings
from app.errors import Conflict
from app.sim.cad import render_exploded
from app.sim.products import PRODUCTS
from app.store import control, questions
from app.store import queries as q
from app.store.db import Database, open_database
from app.store.outcome import job_outcome
from app.store.tables import TERMINAL_STATES

SYMBOLIC = dict.fromkeys(("goal", "entity", "perception", "matching", "action"), "symbolic")
COLUMNS = ["pace", "stop", "job", "phase", "module", "step", "outcome", "halt_ms", "parked_ms",
           "held_still"]
QUEUED_SHARE = 0.1  # of the stops, on a job still waiting for the worker
STOPS_PER_JOB = 10  # then the job runs to its end: resumed jobs must finish too


@dataclass
class StopsSpec:
    """What to run: stops per pace, the paces, the seed, a time bound and the output folder."""

    stops: int = 60
    paces: tuple[float, ...] = (1.0, 0.0)
    seed: int = 0
    budget_s: float = 420.0  # per pace: no new stop after this many seconds
    product: str = "SB"
    out: Path = Path("docs/results/stops")
    # The worker's niceness (None: the service's). Niced, it yields to everything else on a
    # shared machine, which then shows in every latency.
    worker_nice: int | None = None
    store: Path | None = None  # where the stores go (kept); None: a temporary folder


def _wait(condition: Any, timeout: float, poll_s: float = 0.02) -> Any:
    """The condition's first true value, or None after `timeout` seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(poll_s)
    return None


def _event(db: Database, job_id: str, kind: str, after: int) -> Any:
    """The job's first event of `kind` with seq > after, or None."""
    return next((e for e in q.events_after(db, job_id, after, 10_000) if e.type == kind), None)


def _last_seq(db: Database, job_id: str) -> int:
    found = q.events_after(db, job_id, 0, 100_000)
    return found[-1].seq if found else 0


def _held_still(db: Database, job_id: str, halted_at: float) -> bool | None:
    """Whether every scene frame recorded after the halt shows the parked pose (None: no
    parked pose to compare with)."""
    state = q.get_job(db, job_id).cell_state
    if not state:
        return None
    pose = np.asarray(state["joints"])
    frames = [f for f in q.scene_frames_after(db, job_id, 0, 1_000_000)
              if (f.data.get("wall") or 0.0) >= halted_at]
    return all(np.allclose(f.data["joints"], pose, atol=1e-4) for f in frames)


class StopRun:
    """One pace: a worker, a store, and the stops made on its jobs."""

    def __init__(self, spec: StopsSpec, pace: float, folder: Path):
        self.spec, self.pace = spec, pace
        nice = {} if spec.worker_nice is None else {"worker_nice": spec.worker_nice}
        self.settings = Settings(database_url=f"sqlite:///{folder / f'stops-{pace:g}.db'}",
                                 workers=1, viser_port=0, sim_pace=pace, prompt_timeout_s=0.0,
                                 prompt_timeout_policy="skip", **nice)
        self.db = open_database(self.settings.database_url)
        self.rng = random.Random(f"{spec.seed}:{pace}")
        self.drawing = render_exploded(PRODUCTS[spec.product])
        self.rows: list[dict[str, Any]] = []
        self.finished: list[str] = []  # how each job that ran to its end ended
        # Stops come up to this long after each claim: past the cell's setup and the plan's
        # decoding into the motions, and a job resumed from its stopped step gets further
        # each time (an SB job takes about 20 s of wall time at real time, 12 s at full
        # speed on this machine).
        self.max_delay_s = 6.0 if pace > 0 else 5.0

    def submit(self) -> str:
        product = PRODUCTS[self.spec.product]
        return q.create_job(self.db, cad_bytes=self.drawing, media_type="image/png",
                            task=product.task, robot="panda", scene=self.spec.product,
                            placement={}, models=dict(SYMBOLIC)).id

    def status(self, job_id: str) -> str:
        return q.get_job(self.db, job_id).status

    def run(self, pool: WorkerPool) -> None:
        """Stop, park and resume jobs until enough stops were made or the time is up, then
        let every job left run to its end."""
        started = time.monotonic()
        job_id, waiting = self.submit(), []  # waiting: jobs stopped while queued
        while len(self.rows) < self.spec.stops and time.monotonic() - started < self.spec.budget_s:
            pool.check()
            state = _wait(partial(self.settled, job_id), 60)
            if state is None:
                raise RuntimeError(f"job {job_id} did not run within 60 s")
            if state == "running" and self.stops_on(job_id) >= STOPS_PER_JOB:
                state = _wait(partial(self.ended, job_id), 300) or self.status(job_id)
            elif state == "running":
                if self.rng.random() < QUEUED_SHARE:
                    waiting.append(self.stop_queued())
                time.sleep(self.rng.uniform(0.0, self.max_delay_s))
                self.stop(job_id)
                state = self.status(job_id)
            if state == "paused" and q.get_job(self.db, job_id).reason == "safety_stop":
                control.resume_job(self.db, job_id)  # parked by the stop: carry on
            elif state in TERMINAL_STATES:
                self.finished.append(self.ending(job_id))
                job_id = waiting.pop(0) if waiting else self.submit()
                if self.status(job_id) == "paused":
                    control.resume_job(self.db, job_id)
        self.finish([job_id, *waiting], pool)

    def finish(self, jobs: list[str], pool: WorkerPool, timeout_s: float = 300.0) -> None:
        """Resume the jobs still parked by a stop and wait for all of them to end."""
        for job_id in jobs:
            job = q.get_job(self.db, job_id)
            if job.status == "paused" and job.reason == "safety_stop":
                control.resume_job(self.db, job_id)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not all(map(self.ended, jobs)):
            pool.check()
            time.sleep(0.2)
        self.finished += [self.ending(j) for j in jobs]

    def ending(self, job_id: str) -> str:
        """How a job ended, in words: its outcome's label and the questions it asked."""
        job, steps = q.job_with_steps(self.db, job_id)
        label = job_outcome(job.status, steps)["label"] if job.status in TERMINAL_STATES \
            else f"still {job.status}"
        kinds = sorted({p.kind for p in questions.list_prompts(self.db, job_id)})
        return label + (f" after asking ({', '.join(kinds)})" if kinds else "")

    def stops_on(self, job_id: str) -> int:
        return sum(r["job"] == job_id[:8] for r in self.rows)

    def ended(self, job_id: str) -> str | None:
        state = self.status(job_id)
        return state if state in TERMINAL_STATES else None

    def settled(self, job_id: str) -> str | None:
        """The job's status once a worker runs it or it has ended (None while waiting)."""
        state = self.status(job_id)
        return state if state == "running" or state in TERMINAL_STATES else None

    def stop_queued(self) -> str:
        """Submit a job behind the busy worker and stop it before it is claimed."""
        job_id = self.submit()
        before = _last_seq(self.db, job_id)
        control.request_stop(self.db, job_id)
        self.record(job_id, before)
        return job_id

    def stop(self, job_id: str) -> None:
        """Ask for a safety stop and record what happened once the job parked (or ended)."""
        before = _last_seq(self.db, job_id)
        try:
            control.request_stop(self.db, job_id)
        except Conflict:
            return  # it ended before the stop: no stop made
        _wait(lambda: self.status(job_id) != "running", 30)
        self.record(job_id, before)

    def record(self, job_id: str, before: int) -> None:
        """One row from the store: halt and park latency, phase, whether the arm held still."""
        job = q.get_job(self.db, job_id)
        halt = _event(self.db, job_id, "job.halted", before)
        paused = _event(self.db, job_id, "job.paused", before)
        if halt is None:  # the job ended before its worker saw the stop
            self.rows.append(self._row(job_id, "none", None, job.status, None, None, None))
            return
        phase, _, module = str(halt.data.get("phase")).partition(":")
        parked_ms = None
        if paused is not None and job.stop_requested_at is not None:
            parked_ms = round((paused.created_at - job.stop_requested_at) * 1000.0, 1)
        still = (_held_still(self.db, job_id, halt.data["halted_at"]) if job.status == "paused"
                 else None)
        row = self._row(job_id, phase, halt.data.get("step"), "parked" if paused is not None
                        else job.status, halt.data.get("latency_ms"), parked_ms, still)
        row["module"] = module
        self.rows.append(row)

    def _row(self, job_id: str, phase: str, step: int | None, outcome: str,
             halt_ms: float | None, parked_ms: float | None,
             still: bool | None) -> dict[str, Any]:
        return {"pace": self.pace, "stop": len(self.rows) + 1, "job": job_id[:8],
                "phase": phase, "module": "", "step": step, "outcome": outcome,
                "halt_ms": halt_ms, "parked_ms": parked_ms, "held_still": still}


def percentile(values: list[float], share: float) -> float:
    """The nearest-rank percentile (with fewer than 100 values p99 is the largest)."""
    ordered = sorted(values)
    return ordered[max(0, math.ceil(share * len(ordered)) - 1)]


def summary_lines(rows: list[dict[str, Any]]) -> list[str]:
    """Median and p99 of request-to-halt and request-to-parked, per pace and per phase."""
    lines = ["| pace | phase | stops | halt median ms | halt p99 ms | halt max ms "
             "| parked median ms | parked p99 ms |", "|---|---|---|---|---|---|---|---|"]
    for pace in sorted({r["pace"] for r in rows}, reverse=True):
        mine = [r for r in rows if r["pace"] == pace and r["halt_ms"] is not None]
        phases = sorted({r["phase"] for r in mine}, key=lambda p: -sum(
            r["phase"] == p for r in mine))
        for phase in ["all", *phases]:
            group = [r for r in mine if phase in ("all", r["phase"])]
            halts = [float(r["halt_ms"]) for r in group]
            parks = [float(r["parked_ms"]) for r in group if r["parked_ms"] is not None]
            name = "real time" if pace == 1 else "full speed" if pace == 0 else f"{pace:g}"
            lines.append(
                f"| {name} | {phase} | {len(group)} | {statistics.median(halts):.0f} "
                f"| {percentile(halts, 0.99):.0f} | {max(halts):.0f} "
                f"| {statistics.median(parks):.0f} | {percentile(parks, 0.99):.0f} |"
                if parks else f"| {name} | {phase} | {len(group)} | "
                f"{statistics.median(halts):.0f} | {percentile(halts, 0.99):.0f} "
                f"| {max(halts):.0f} | - | - |")
    return lines


def _counted(counts: Counter) -> str:
    return ", ".join(f"{n} {what}" for what, n in sorted(counts.items()))


def run_stops(spec: StopsSpec) -> tuple[list[dict[str, Any]], list[str]]:
    """Every pace in turn; writes stops.csv and summary.md to spec.out; (rows, summary)."""
    spec.out.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    notes: list[str] = []
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="actflex-stops-") as scratch:
        folder = spec.store or Path(scratch)
        folder.mkdir(parents=True, exist_ok=True)
        for pace in spec.paces:
            run = StopRun(spec, pace, folder)
            pool = WorkerPool(run.settings, 1)
            pool.start()
            started = time.monotonic()
            try:
                run.run(pool)
            finally:
                pool.stop()
                run.db.dispose()
            rows += run.rows
            moved = sum(r["held_still"] is False for r in run.rows)
            outcomes = Counter(r["outcome"] for r in run.rows)
            ends = Counter(run.finished)
            notes.append(f"pace {pace:g}: {len(run.rows)} stops in "
                         f"{time.monotonic() - started:.0f} s ({_counted(outcomes)}); arm moved "
                         f"after a halt: {moved}; jobs run to their end after their stops: "
                         f"{_counted(ends) or 'none'}")
    with (spec.out / "stops.csv").open("w", newline="") as out:
        writer = csv.DictWriter(out, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    nice = Settings().worker_nice if spec.worker_nice is None else spec.worker_nice
    header = (f"{spec.stops} stops per pace (seed {spec.seed}), {spec.product} jobs, one worker "
              f"process (nice {nice}) on {os.cpu_count()} cores, load average {load:.1f} at "
              "the start.")
    summary = [header, "", *summary_lines(rows), "", *notes]
    (spec.out / "summary.md").write_text("\n".join(summary) + "\n")
    return rows, summary
