"""`actflex bench store`'s chaos run: real SB jobs on separate workers while one worker is
killed and PostgreSQL restarted, and the report of whether every job ended intact."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

from app.bench.pg_cluster import TempCluster
from app.bench.store_load import worker_proc

CHAOS_MODULES = ("goal", "entity", "matching", "perception", "action")


def bench_chaos(url: str, base: Path, cluster: TempCluster | None, jobs: int,
                workers: int, timeout_s: float = 900) -> dict:
    """Real SB jobs on separate `actflex worker` processes; one worker is killed with -9
    while it runs a job (a new one is started, as a supervisor would), and, on a cluster of
    our own, PostgreSQL is restarted (immediate stop: a crash) while jobs run. Every job must
    end, succeeded or failed with its reason, with its event log unbroken."""
    from app.store.db import open_database
    from app.store.tables import TERMINAL_STATES

    db = open_database(url)
    ids = _queue_sb_jobs(db, jobs)
    chaos = Chaos(url, base, cluster,
                  {f"w{i}": worker_proc(url, base, f"w{i}") for i in range(workers)})
    try:
        while time.monotonic() - chaos.start < timeout_s:
            now = _jobs_now(db, ids)
            ended = sum(j.status in TERMINAL_STATES for j in now)
            if ended == jobs:
                break
            chaos.strike(now, ended, jobs)
            time.sleep(0.2)
        wall = time.monotonic() - chaos.start
    finally:
        _stop_workers(list(chaos.procs.values()))
    report = _chaos_report(db, base, _jobs_now(db, ids), chaos.log, jobs=jobs, workers=workers,
                           wall=wall)
    db.dispose()
    return report


def _queue_sb_jobs(db, jobs: int) -> list[str]:  # type: ignore[no-untyped-def]
    """`jobs` symbolic SB jobs, placed from x = -0.1 to 0.1 m; their ids."""
    from app.sim.cad import render_exploded
    from app.sim.products import SB
    from app.store import queries as q

    drawing = render_exploded(SB)
    return [q.create_job(db, cad_bytes=drawing, media_type="image/png", task=SB.task,
                         robot="panda", scene="SB",
                         placement={"x": round(-0.1 + 0.2 * i / max(1, jobs - 1), 3),
                                    "y": 0.0, "z": 0.0},
                         models=dict.fromkeys(CHAOS_MODULES, "symbolic")).id
            for i in range(jobs)]


def _read_jobs(db, ids: list[str]) -> list:  # type: ignore[no-untyped-def]
    from sqlmodel import select

    from app.store.tables import Job

    with db.read() as s:
        return list(s.exec(select(Job).where(Job.id.in_(ids))))  # type: ignore[attr-defined]


def _jobs_now(db, ids: list[str]) -> list:  # type: ignore[no-untyped-def]
    """The jobs' rows, read again when a PostgreSQL restart broke the read."""
    from app.store.db import survive_restarts

    return survive_restarts(_read_jobs)(db, ids)


class Chaos:
    """The faults of a chaos run: one worker killed, then (on our own cluster) one restart."""

    def __init__(self, url: str, base: Path, cluster: TempCluster | None,
                 procs: dict[str, subprocess.Popen]):
        self.url, self.base, self.cluster, self.procs = url, base, cluster, procs
        self.log: list[str] = []
        self.start = time.monotonic()
        self.killed = self.restarted = False

    def strike(self, now: list, ended: int, jobs: int) -> None:
        """The next fault, once its moment has come: the kill first, then the restart once a
        third of the jobs have ended and one is still running."""
        if not self.killed:
            self.kill_a_worker(now)
        elif self.cluster is not None and not self.restarted and ended >= max(1, jobs // 3) \
                and any(j.status == "running" for j in now):
            self.restart_store(now)

    def kill_a_worker(self, now: list) -> None:
        """Kill -9 a worker in the middle of a job (past its first step) and start another."""
        victim = next((j for j in now if j.status == "running" and j.steps_done >= 1
                       and j.lease_owner), None)
        pid = int(victim.lease_owner.split(":")[1]) if victim else None
        name = next((n for n, p in self.procs.items() if p.pid == pid), None)
        if not (victim and name):
            return
        self.procs[name].kill()
        self.procs[name].wait(10)
        self.log.append(f"{self._elapsed()}: killed worker pid {pid} "
                        f"(-9) in step {victim.steps_done} of job {victim.id[:8]}")
        self.procs[name + "b"] = worker_proc(self.url, self.base, name + "b")
        self.killed = True

    def restart_store(self, now: list) -> None:
        """Crash PostgreSQL (immediate stop) and start it again while jobs run."""
        assert self.cluster is not None
        down_s = self.cluster.restart("immediate")
        self.log.append(f"{self._elapsed()}: PostgreSQL restarted "
                        f"(immediate stop, {down_s:.1f} s down) with "
                        f"{sum(j.status == 'running' for j in now)} job(s) running")
        self.restarted = True

    def _elapsed(self) -> str:
        return f"{time.monotonic() - self.start:.1f} s"


def _stop_workers(procs: list[subprocess.Popen]) -> None:
    """Ask every worker still alive to stop; kill one that does not within 30 s."""
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(30)
        except subprocess.TimeoutExpired:
            p.kill()


def _worker_said(base: Path) -> dict[str, str]:
    """The end of each job as its worker logged it ("job <id> -> <status>")."""
    said = {}
    for log_file in base.glob("worker-*.log"):
        for line in log_file.read_text(errors="replace").splitlines():
            if " -> " in line:
                job_id, _, status = line.split(" job ")[-1].partition(" -> ")
                said[job_id.strip()] = status.strip()
    return said


def _event_logs(db, final: list) -> tuple[int, int]:  # type: ignore[no-untyped-def]
    """How many of the jobs' event logs have a gap in their seq, and how many reclaims the
    store recorded."""
    from sqlmodel import select

    from app.store.tables import Event

    broken = 0
    with db.read() as s:
        for j in final:
            seqs = list(s.exec(select(Event.seq).where(Event.job_id == j.id)
                               .order_by(Event.seq)))
            broken += seqs != list(range(1, len(seqs) + 1))
        reclaimed = len(list(s.exec(select(Event.id).where(Event.type == "job.reclaimed"))))
    return broken, reclaimed


def _chaos_report(db, base: Path, final: list, log: list[str], *,  # type: ignore[no-untyped-def]
                  jobs: int, workers: int, wall: float) -> dict:
    """The run as `actflex bench store` prints it: statuses, failures, attempts, and whether
    the workers' logs and the event logs agree with the store."""
    from app.store.tables import TERMINAL_STATES

    said = _worker_said(base)  # what a worker logged as a job's end must be what was kept
    mismatched = [j.id[:8] for j in final
                  if said.get(j.id) in TERMINAL_STATES and said[j.id] != j.status]
    broken, reclaimed = _event_logs(db, final)
    return {"scenario": "chaos", "jobs": jobs, "workers": workers, "wall_s": round(wall, 1),
            "log": log, "statuses": {st: sum(j.status == st for j in final)
                                     for st in sorted({j.status for j in final})},
            "failed": [{"job": j.id[:8], "reason": j.reason, "error": (j.error or "")[:160]}
                       for j in final if j.status == "failed"],
            "not_ended": [j.id[:8] for j in final if j.status not in TERMINAL_STATES],
            "attempts": sorted(j.attempts for j in final), "reclaimed_events": reclaimed,
            "event_logs_broken": broken, "worker_said_otherwise": mismatched,
            "mean_all": round(sum((j.result or {}).get("metrics", {}).get("all", 0)
                                  for j in final) / max(1, len(final)), 4)}
