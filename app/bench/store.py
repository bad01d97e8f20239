"""`actflex bench store`: the shared store under load, on PostgreSQL or SQLite.

The scenarios: contending claims and reads under writes (`store_load.py`), a chaos run
(`store_chaos.py`) and a grid on separate workers (here), on throw-away PostgreSQL clusters
(`pg_cluster.py`, which the test suite uses too) or SQLite files.
"""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

from app.bench.pg_cluster import PG_BIN_DIRS, TempCluster, pg_bin
from app.bench.store_chaos import CHAOS_MODULES, bench_chaos
from app.bench.store_load import PROMPT, Stores, bench_claims, bench_reads, worker_proc

__all__ = ["CHAOS_MODULES", "PG_BIN_DIRS", "PROMPT", "Stores", "TempCluster", "bench_chaos",
           "bench_claims", "bench_grid", "bench_reads", "pg_bin", "run_store_bench",
           "worker_proc"]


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
    procs = [worker_proc(url, out, f"g{i}", **env) for i in range(workers)]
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
