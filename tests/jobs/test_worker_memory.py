"""A worker's memory stays flat over its jobs: each job's cyclic garbage (frames, depth maps
held in reference cycles) is collected when the job ends, not whenever the collector's oldest
generation next runs (before, realistic-camera jobs grew a worker by about 7 MiB each)."""

from __future__ import annotations

import ctypes
import ctypes.util
import os

from app.bench.memory import rss_mb
from app.config import Settings
from app.jobs.worker import give_back_freed_memory, serve_forever
from app.sim.cad import render_exploded
from app.sim.products import PRODUCTS
from app.store import queries as q
from app.store.db import open_database

SYMBOLIC = {m: "symbolic" for m in ("goal", "entity", "perception", "matching", "action")}


def _rss_mib() -> float:
    return rss_mb(os.getpid())


def _queue(db, seeds: range) -> None:
    drawing = render_exploded(PRODUCTS["SB"])
    for seed in seeds:
        q.create_job(db, cad_bytes=drawing, media_type="image/png", task=PRODUCTS["SB"].task,
                     robot="panda", scene="SB", placement={}, models=SYMBOLIC,
                     scene_options={"realism": {"level": "realistic", "seed": seed}})


def test_realistic_jobs_do_not_grow_a_worker(tmp_path):
    settings = Settings(database_url=f"sqlite:///{tmp_path / 'store.db'}", workers=0,
                        heartbeat_seconds=0.5)
    db = open_database(settings.database_url)
    _queue(db, range(6))
    assert serve_forever(settings, max_jobs=6) == 6  # warm: caches, renderer, OCR engine
    settled = _rss_mib()
    _queue(db, range(6, 16))
    assert serve_forever(settings, max_jobs=10) == 10
    grown = _rss_mib() - settled
    assert grown < 30, f"the worker grew {grown:.0f} MiB over 10 jobs"
    db.dispose()


def test_freed_heap_goes_back_to_the_system():
    libc = ctypes.CDLL(ctypes.util.find_library("c"))
    libc.malloc.restype = ctypes.c_void_p
    libc.free.argtypes = [ctypes.c_void_p]
    give_back_freed_memory()  # what earlier tests freed goes first
    before = _rss_mib()
    blocks = [libc.malloc(4096) for _ in range(40_000)]  # 160 MiB in blocks under mmap's
    for block in blocks:
        ctypes.memset(block, 1, 4096)  # touched, so resident
    grown = _rss_mib() - before  # less where the blocks reused free memory already resident
    for block in blocks:
        libc.free(block)
    give_back_freed_memory()  # free() alone keeps some or all of it (measured: 55-100 %)
    assert grown > 60
    assert _rss_mib() - before < 0.2 * grown, "malloc_trim left the freed blocks resident"
