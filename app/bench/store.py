"""`actflex bench store`: the shared store under load, on PostgreSQL or SQLite.

A throw-away PostgreSQL cluster (`TempCluster`: initdb and pg_ctl in a temp dir, listening on
127.0.0.1 and a unix socket there) serves the test suite and the benchmarks alike.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from app.bench.serve import free_port, start_api

PG_BIN_DIRS = ("/usr/lib/postgresql/15/bin", "/usr/lib/postgresql/16/bin",
               "/usr/lib/postgresql/17/bin")


def pg_bin(name: str) -> str | None:
    """The path of a PostgreSQL server program (initdb, pg_ctl), or None."""
    for d in PG_BIN_DIRS:
        if (Path(d) / name).is_file():
            return str(Path(d) / name)
    return shutil.which(name)


class TempCluster:
    """A PostgreSQL cluster in a temporary directory, for tests and benchmarks.

    The server refuses to run as root, so as root its programs run as the `postgres` user
    (Debian's package makes it) through runuser."""

    def __init__(self, base: Path | None = None, port: int | None = None):
        self.base = Path(base or tempfile.mkdtemp(prefix="actflex-pg-"))
        self.data = self.base / "data"
        self.sock = self.base / "sock"
        self.log = self.base / "server.log"
        self.port = port or free_port()
        self.user = "actflex"

    def _run(self, *argv: str, check: bool = True) -> subprocess.CompletedProcess:
        prefix = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
        done = subprocess.run([*prefix, *argv], capture_output=True, text=True)
        if check and done.returncode:
            raise RuntimeError(f"{Path(argv[0]).name} failed: {done.stderr.strip()[-800:]}")
        return done

    def init(self) -> TempCluster:
        initdb = pg_bin("initdb")
        if initdb is None:
            raise RuntimeError("PostgreSQL's initdb is not installed (Debian: apt-get install "
                               "postgresql)")
        self.base.mkdir(parents=True, exist_ok=True)
        self.sock.mkdir(exist_ok=True)
        if os.geteuid() == 0:
            shutil.chown(self.base, "postgres")
            shutil.chown(self.sock, "postgres")
        self._run(initdb, "-D", str(self.data), "-U", self.user, "--auth=trust",
                  "--encoding=UTF8", "--no-sync")
        conf = self.data / "postgresql.conf"
        with conf.open("a") as f:
            f.write(f"\nlisten_addresses = '127.0.0.1'\nport = {self.port}\n"
                    f"unix_socket_directories = '{self.sock}'\nmax_connections = 300\n"
                    "shared_buffers = 64MB\n"
                    # Fast, and still durable across a crash of the server (an immediate stop):
                    # what it wrote is in the OS's cache. Commits stay synchronous: with
                    # synchronous_commit off a crash loses the last commits (measured: a
                    # finished job came back as running after a restart).
                    "fsync = off\nfull_page_writes = off\n")
        return self

    def start(self) -> TempCluster:
        self._run(pg_bin("pg_ctl") or "pg_ctl", "-D", str(self.data), "-l", str(self.log),
                  "-w", "-t", "60", "start")
        return self

    def stop(self, mode: str = "fast") -> None:
        self._run(pg_bin("pg_ctl") or "pg_ctl", "-D", str(self.data), "-m", mode, "-w",
                  "stop", check=False)

    def restart(self, mode: str = "immediate") -> float:
        """Stop the server (immediate: as a crash would) and start it again; seconds down."""
        start = time.monotonic()
        self.stop(mode)
        self.start()
        return time.monotonic() - start

    def create_database(self, name: str) -> str:
        """A new database; its SQLAlchemy URL."""
        psql = pg_bin("psql") or "psql"
        self._run(psql, "-h", str(self.sock), "-p", str(self.port), "-U", self.user,
                  "-d", "postgres", "-c", f'CREATE DATABASE "{name}"')
        return self.url(name)

    def url(self, name: str = "postgres") -> str:
        return f"postgresql+psycopg://{self.user}@127.0.0.1:{self.port}/{name}"

    def remove(self) -> None:
        self.stop("immediate")
        shutil.rmtree(self.base, ignore_errors=True)


# ---- the benchmarks ----------------------------------------------------------------------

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


def _worker_proc(url: str, base: Path, name: str, **env: str) -> subprocess.Popen:
    import sys

    full = {**os.environ, "ACTFLEX_DATABASE_URL": url, "ACTFLEX_LEASE_SECONDS": "5",
            "ACTFLEX_HEARTBEAT_SECONDS": "1", **env}
    log = open(base / f"worker-{name}.log", "ab")
    return subprocess.Popen([sys.executable, "-m", "app.cli", "worker"], env=full, stdout=log,
                            stderr=subprocess.STDOUT)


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
                  {f"w{i}": _worker_proc(url, base, f"w{i}") for i in range(workers)})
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
        self.procs[name + "b"] = _worker_proc(self.url, self.base, name + "b")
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


def bench_grid(url: str, base: Path, grid_args: list[str], workers: int) -> dict:
    """A small grid (`actflex bench grid --workers 0`) run by `workers` separate `actflex
    worker` processes on this store: wall time from submission to the last job, and each
    run's status and all-parts score."""
    import csv
    import sys

    out = base / f"grid-{abs(hash(url)) % 10**8}"
    out.mkdir(parents=True, exist_ok=True)
    if url.startswith("sqlite"):
        url = f"sqlite:///{(out / 'bench.db').resolve()}"  # where bench grid keeps its store
    env = {"ACTFLEX_PROMPT_TIMEOUT_S": "0", "ACTFLEX_PROMPT_TIMEOUT_POLICY": "skip"}
    from app.store.db import open_database

    open_database(url).dispose()  # the schema first, so workers and grid agree on it
    procs = [_worker_proc(url, out, f"g{i}", **env) for i in range(workers)]
    try:
        time.sleep(8)  # the workers imported and polling
        load = os.getloadavg()[0]
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "app.cli", "bench", "grid", *grid_args,
                        "--workers", "0", "--out", str(out)], check=True, capture_output=True,
                       env={**os.environ, "ACTFLEX_DATABASE_URL": url, **env})
        wall = time.perf_counter() - start
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(30)
    rows = list(csv.DictReader((out / "runs.csv").open()))
    return {"scenario": "grid", "workers": workers, "wall_s": round(wall, 1),
            "load": round(load, 1), "runs": len(rows),
            "succeeded": sum(r["status"] == "succeeded" for r in rows),
            "all": [round(float(r["all"]), 4) for r in rows]}


def run_store_bench(backends: list[str], scenarios: list[str], url: str | None,
                    claim_workers: int, claims: int, writers: int, seconds: float,
                    chaos_jobs: int, chaos_workers: int, grid_args: list[str] | None = None,
                    rounds: int = 1) -> list[dict]:
    """Each scenario on each backend, on new stores; the results as dicts. The grid runs
    `rounds` times per backend, the backends' order reversed every other round, so the
    machine's other load falls on both alike."""
    out = []
    if "grid" in scenarios:
        stores = {b: Stores(b, url if b == "postgresql" else None) for b in backends}
        try:
            for r in range(rounds):
                for backend in (backends if r % 2 == 0 else backends[::-1]):
                    result = bench_grid(stores[backend].new("grid"), stores[backend].base,
                                        grid_args or [], 2)
                    out.append({"backend": backend, **result})
                    print(_line(out[-1]), flush=True)
        finally:
            for st in stores.values():
                st.close()
    for backend in backends:
        stores = Stores(backend, url if backend == "postgresql" else None)
        try:
            if "claims" in scenarios:
                out.append({"backend": backend, **bench_claims(stores.new("claims"),
                                                               claim_workers, claims)})
                print(_line(out[-1]), flush=True)
            if "reads" in scenarios:
                out.append({"backend": backend, **bench_reads(stores.new("reads"), stores.base,
                                                              writers, seconds)})
                print(_line(out[-1]), flush=True)
            if "chaos" in scenarios:
                out.append({"backend": backend, **bench_chaos(
                    stores.new("chaos"), stores.base, stores.cluster, chaos_jobs,
                    chaos_workers)})
                print(_line(out[-1]), flush=True)
        finally:
            stores.close()
    return out


def _line(r: dict) -> str:
    if r["scenario"] == "claims":
        return (f"[{r['backend']}] claims: {r['workers']} processes, {r['jobs']} jobs: "
                f"{r['claimed']} claimed ({r['distinct']} distinct, {r['claimed_twice']} "
                f"twice, {r['lost']} lost), {r['claims_per_s']} claims/s, "
                f"{r['wall_s']} s; per worker {min(r['per_worker'])}-{max(r['per_worker'])}; "
                f"{r['lock_timeouts']} claims gave up waiting for the lock")
    if r["scenario"] == "grid":
        return (f"[{r['backend']}] grid: {r['runs']} runs on {r['workers']} separate workers, "
                f"{r['succeeded']} succeeded, {r['wall_s']} s wall (load {r['load']}), "
                f"all parts {r['all']}")
    if r["scenario"] == "reads":
        j, t = r["job_ms"], r["trace_ms"]
        return (f"[{r['backend']}] reads while {r['writers']} writers write "
                f"({r['writes_per_s']} writes/s, {r['lock_timeouts']} gave up on the lock): "
                f"GET job p50 {j['p50']} p99 {j['p99']} ms "
                f"(n={j['n']}), GET trace p50 {t['p50']} p99 {t['p99']} ms")
    return (f"[{r['backend']}] chaos: {r['jobs']} SB jobs on {r['workers']} workers, "
            f"{r['wall_s']} s: {r['statuses']}, not ended {len(r['not_ended'])}, "
            f"reclaimed {r['reclaimed_events']}, broken event logs {r['event_logs_broken']}, "
            f"ends the store lost {len(r['worker_said_otherwise'])}, "
            f"mean all {r['mean_all']}; " + "; ".join(r["log"])
            + "".join(f"; failed {f['job']}: {f['reason']} ({f['error']})" for f in r["failed"]))
