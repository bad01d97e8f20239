"""`actflex bench store`'s load: new stores on a backend, workers contending for claims,
API reads while processes write what workers write, and `actflex worker` processes."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from app.bench.pg_cluster import TempCluster
from app.bench.serve import start_api


def _percentile(values: list[float], p: float) -> float:
    ordered = sorted(values)
    if not ordered:
        return float("nan")
    return ordered[min(len(ordered) - 1, int(round(p / 100 * (len(ordered) - 1))))]


class Stores:
    """New, empty stores on one backend: SQLite files in a temp dir, or databases of a
    PostgreSQL cluster (the given URL's server, or a throw-away cluster of our own)."""

    def __init__(self, backend: str, url: str | None = None, base: Path | None = None):
        self.backend, self.base_url = backend, url
        self.base = Path(base or tempfile.mkdtemp(prefix="actflex-bench-store-"))
        self.cluster: TempCluster | None = None
        self._n = 0
        if backend == "postgresql" and url is None:
            self.cluster = TempCluster().init().start()

    def new(self, name: str) -> str:
        self._n += 1
        if self.backend == "sqlite":
            return f"sqlite:///{self.base / f'{name}-{self._n}.db'}"
        if self.cluster is not None:
            return self.cluster.create_database(f"{name}_{self._n}")
        from sqlalchemy import create_engine, text

        admin = create_engine(self.base_url, isolation_level="AUTOCOMMIT")  # type: ignore[arg-type]
        db = f"actflex_bench_{name}_{self._n}_{os.getpid()}"
        with admin.connect() as conn:
            conn.execute(text(f'CREATE DATABASE "{db}"'))
        admin.dispose()
        from sqlalchemy.engine import make_url

        return make_url(self.base_url).set(database=db).render_as_string(hide_password=False)

    def close(self) -> None:
        if self.cluster is not None:
            self.cluster.remove()


def _queue(db, n: int, data: bytes = b"\x89PNG bench") -> list[str]:  # type: ignore[no-untyped-def]
    from app.store import queries as q

    return [q.create_job(db, cad_bytes=data, media_type="image/png", task="bench",
                         robot="panda", scene="SB", placement={}, models={}).id
            for _ in range(n)]


def _claimer(url: str, ready, go, results, index: int) -> None:  # type: ignore[no-untyped-def]
    """One contending worker: claim and finish short jobs until the queue is empty."""
    from app.store import queries as q
    from app.store.db import open_database

    db = open_database(url, upgrade=False)
    owner = f"{os.uname().nodename}:{os.getpid()}:claims{index}"
    db.now()  # connected before the start
    ready.put(index)
    go.wait()
    from sqlalchemy.exc import OperationalError

    mine, empty, timeouts = [], 0, 0
    while empty < 3:
        try:
            job = q.claim_job(db, owner, 30, 2)
        except OperationalError:  # SQLite: the busy timeout ran out waiting for the lock
            timeouts += 1
            continue
        if job is None:
            empty += 1
            time.sleep(0.01)
            continue
        empty = 0
        q.finish_job(db, job.id, owner, status="succeeded", result={})
        mine.append(job.id)
    results.put((index, mine, timeouts))
    db.dispose()


def bench_claims(url: str, workers: int, jobs: int) -> dict:
    """`workers` processes contend for `jobs` queued jobs: each claims one, ends it, and
    claims the next. Every job must be claimed exactly once and end succeeded."""
    import multiprocessing as mp

    from sqlmodel import func, select

    from app.store.db import open_database
    from app.store.tables import Event, Job

    db = open_database(url)
    ids = set(_queue(db, jobs))
    ctx = mp.get_context("spawn")
    ready, go, results = ctx.Queue(), ctx.Event(), ctx.Queue()
    procs = [ctx.Process(target=_claimer, args=(url, ready, go, results, i))
             for i in range(workers)]
    for p in procs:
        p.start()
    for _ in procs:  # every process imported and connected: the start is a real burst
        ready.get(timeout=300)
    start = time.perf_counter()
    go.set()
    done = [results.get(timeout=900) for _ in procs]
    per_worker = {i: mine for i, mine, _ in done}
    lock_timeouts = sum(n for _, _, n in done)
    wall = time.perf_counter() - start - 0.03  # the last worker's three empty polls
    for p in procs:
        p.join(10)
    claimed = [j for mine in per_worker.values() for j in mine]
    with db.read() as s:
        statuses = dict(s.exec(select(Job.status, func.count()).group_by(Job.status)).all())
        running_events = s.exec(select(Event.job_id, func.count()).where(
            Event.type == "job.running").group_by(Event.job_id)).all()
        attempts = set(s.exec(select(Job.attempts)).all())
    db.dispose()
    twice = [j for j, n in running_events if n > 1]
    return {"scenario": "claims", "url_backend": url.split(":")[0], "workers": workers,
            "jobs": jobs, "claimed": len(claimed), "distinct": len(set(claimed)),
            "claimed_twice": len(twice) + len(claimed) - len(set(claimed)),
            "lost": len(ids - set(claimed)), "statuses": statuses,
            "attempts": sorted(attempts), "wall_s": round(wall, 3),
            "claims_per_s": round(len(claimed) / wall, 1), "lock_timeouts": lock_timeouts,
            "per_worker": sorted(len(v) for v in per_worker.values())}


PROMPT = "Find the green cell in the camera frame and answer its pixel. " * 30  # ~2 KB


def _writer(url: str, stop_at: float, results, index: int) -> None:  # type: ignore[no-untyped-def]
    """A worker's writes without the simulation: claim, plan, per step three trace rows,
    the step's progress and a batch of scene frames, then the job's end."""
    from sqlalchemy.exc import OperationalError

    from app.store.db import open_database

    if index >= 0:  # as the service's workers are (ACTFLEX_WORKER_NICE), so the API stays quick
        os.nice(10)
    db = open_database(url, upgrade=False)
    owner = f"{os.uname().nodename}:{os.getpid()}:writer{index}"
    writes = timeouts = 0
    while time.time() < stop_at:
        try:
            writes += _write_one_job(db, owner)
        except OperationalError:  # SQLite: the busy timeout ran out waiting for the lock
            timeouts += 1
    results.put((index, writes, timeouts))
    db.dispose()


def _write_one_job(db, owner: str) -> int:  # type: ignore[no-untyped-def]
    """One job's writes; how many write transactions it took."""
    from app.store import queries as q

    writes = 0
    _queue(db, 1)
    job = q.claim_job(db, owner, 30, 2)
    if job is not None:
        q.record_plan(db, job.id, owner, {"components": ["lid", "cell"]},
                      ["Remove the lid", "Remove the cell", "Remove the case", "Done"])
        writes += 2
        for step in range(4):
            q.update_step(db, job.id, owner, step, status="running",
                          event=("step.started", {}))
            for module in ("entity", "perception", "action"):
                q.add_model_call(db, {"job_id": job.id, "step_index": step, "module": module,
                                      "provider": "symbolic", "model": "symbolic",
                                      "template": module, "template_version": "1",
                                      "prompt": PROMPT, "raw_response": '{"x": 1, "y": 2}',
                                      "parsed": {"x": 1, "y": 2}, "ok": True,
                                      "latency_ms": 1.0}, owner)
            q.add_scene_frames(db, job.id, owner, step,
                               [{"t": i * 0.1, "joints": [0.1] * 7,
                                 "parts": {"p": {"pos": [0, 0, 0], "quat": [0, 0, 0, 1]}}}
                                for i in range(10)])
            q.renew_lease(db, job.id, owner, 30)
            q.finish_step(db, job.id, owner, step, status="succeeded", cell_state={"s": step},
                          sim_time=step, event_data={})
            writes += 7
        q.finish_job(db, job.id, owner, status="succeeded", result={"metrics": {"all": 1}})
        writes += 2
    return writes


def _serve(url: str, base: Path) -> tuple[subprocess.Popen, str]:
    """`actflex serve` on a free loopback port with no workers of its own."""
    log = open(base / "api.log", "ab")  # noqa: SIM115 (the server writes it as long as it runs)
    return start_api({"ACTFLEX_DATABASE_URL": url}, log=log)


def bench_reads(url: str, base: Path, writers: int, seconds: float) -> dict:
    """API reads (GET a job with its steps, GET its trace) while `writers` processes write
    what workers write; latency percentiles per endpoint and the writes achieved."""
    import multiprocessing as mp

    import httpx

    from app.store.db import open_database

    db = open_database(url)
    db.dispose()
    proc, api = _serve(url, base)
    ctx = mp.get_context("spawn")
    results = ctx.Queue()
    try:
        # Seed: finished jobs to read (the same shape the writers make), then the writers.
        seed_stop = time.time() + 3
        _writer(url, seed_stop, results, -1)
        results.get()
        stop_at = time.time() + seconds + 3
        procs = [ctx.Process(target=_writer, args=(url, stop_at, results, i))
                 for i in range(writers)]
        for p in procs:
            p.start()
        time.sleep(3)
        lat: dict[str, list[float]] = {"job": [], "trace": []}
        with httpx.Client(base_url=api, timeout=30) as c:
            ids = [j["id"] for j in c.get("/api/jobs", params={"limit": 20}).json()]
            i = 0
            while time.time() < stop_at:
                job_id = ids[i % len(ids)]
                for kind, path in (("job", f"/api/jobs/{job_id}"),
                                   ("trace", f"/api/jobs/{job_id}/trace")):
                    t = time.perf_counter()
                    c.get(path).raise_for_status()
                    lat[kind].append((time.perf_counter() - t) * 1000)
                i += 1
        done = [results.get(timeout=120) for _ in procs]
        writes = sum(n for _, n, _ in done)
        timeouts = sum(n for _, _, n in done)
        for p in procs:
            p.join(10)
    finally:
        proc.terminate()
        proc.wait(20)
    return {"scenario": "reads", "writers": writers, "seconds": seconds,
            # the writers start 3 s before the reads are timed
            "writes_per_s": round(writes / (seconds + 3), 1), "lock_timeouts": timeouts,
            **{f"{k}_ms": {"n": len(v), "p50": round(_percentile(v, 50), 2),
                           "p99": round(_percentile(v, 99), 2),
                           "max": round(max(v), 2)} for k, v in lat.items()}}


def worker_proc(url: str, base: Path, name: str, **env: str) -> subprocess.Popen:
    """An `actflex worker` process on the store at `url`, logging to base/worker-NAME.log."""
    full = {**os.environ, "ACTFLEX_DATABASE_URL": url, "ACTFLEX_LEASE_SECONDS": "5",
            "ACTFLEX_HEARTBEAT_SECONDS": "1", **env}
    log = open(base / f"worker-{name}.log", "ab")
    return subprocess.Popen([sys.executable, "-m", "app.cli", "worker"], env=full, stdout=log,
                            stderr=subprocess.STDOUT)
