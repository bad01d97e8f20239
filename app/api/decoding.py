"""Drawing decodes for `POST /api/cad/decode`, in child processes with a memory limit.

A drawing is decoded in memory: a 40 MP 16-bit RGBA PNG unpacks to hundreds of megabytes and
the decoder's arrays to several times that. Decoded in the API process, four such uploads at
once took it to 2.9 GB. So each decode runs in one of `decode_workers` child processes whose
address space is capped at `decode_memory_mb` (RLIMIT_AS), and at most `decode_queue` more
wait for one; past that the API answers 503 with Retry-After. A decode that runs into the cap
is a 413, and the pool replaces a child that died. The children are started on the first
decode, so a service that never decodes on its own pays nothing for them.
"""

from __future__ import annotations

import asyncio
import hashlib
import logging
import multiprocessing
import os
import resource
import threading
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from app.config import Settings
from app.errors import ActFlexError, Busy, TooLarge, by_name
from app.pipeline.schemas import Plan

log = logging.getLogger(__name__)
_child: dict[str, Any] = {}  # in a child: its settings and model registry
PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _start_child(settings: Settings, api_pid: int) -> None:
    """A child's set-up: die with the API, the memory cap, then the registry it decodes with."""
    import ctypes
    import signal

    from app.llm.registry import build_registry

    try:  # the kernel kills a child whose API died, however it died (Linux)
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
        pass
    if os.getppid() != api_pid:  # it died before the line above
        os._exit(1)
    if settings.decoder != "rules":  # the network is a fixed cost, loaded under no cap
        from app.llm.symbolic.drawing.segmenter import load

        load()
    cap = settings.decode_memory_mb * 1024 * 1024
    resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
    _child.update(settings=settings, registry=build_registry(settings))


def _decode_here(data: bytes, task: str, model_id: str) -> tuple[str, Any]:
    """In a child: ("plan", the plan's fields) or ("error", what went wrong), never a raise
    (an exception of ours may not survive the trip back)."""
    from app.llm.base import ImageInput
    from app.llm.recorder import ModuleCaller
    from app.pipeline.loop import JobInput, decode_plan

    settings = _child["settings"]
    job = JobInput(task=task, cad=ImageInput(png=data, sha256=hashlib.sha256(data).hexdigest()),
                   models={"goal": model_id})
    caller = ModuleCaller(registry=_child["registry"], sink=lambda _row: 0,
                          retries=settings.model_retries)
    try:
        return "plan", decode_plan(job, caller).model_dump(mode="json")
    except MemoryError:
        return "error", {"kind": "TooLarge", "reason": TooLarge.reason,
                         "message": "decoding this drawing needs more memory than a decode may "
                                    f"take ({settings.decode_memory_mb} MB, "
                                    "ACTFLEX_DECODE_MEMORY_MB); send a smaller image"}
    except ActFlexError as exc:
        return "error", {"kind": type(exc).__name__, "reason": exc.reason, "message": str(exc)}


def _raised(error: dict[str, Any]) -> ActFlexError:
    """The child's error as the API's exception (same status, reason and message)."""
    kind = by_name(error["kind"])
    try:
        return kind(error["message"], reason=error["reason"])
    except TypeError:  # a class that wants more than a message: its family's base will do
        return ActFlexError(error["message"], reason=error["reason"])


class DecodePool:
    """The API process's decode children and the count of decodes in flight."""

    def __init__(self, settings: Settings):
        self.settings = settings
        self.capacity = settings.decode_workers + settings.decode_queue
        self._pool: ProcessPoolExecutor | None = None
        self._lock = threading.Lock()
        self._in_flight = 0

    def _executor(self) -> ProcessPoolExecutor:
        if self._pool is None:
            # spawn: a fork of the API would carry its threads' locks and its memory along
            self._pool = ProcessPoolExecutor(self.settings.decode_workers,
                                             mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_start_child,
                                             initargs=(self.settings, os.getpid()))
        return self._pool

    async def decode(self, data: bytes, task: str, model_id: str) -> Plan:
        """The plan of one drawing; Busy when every child and queue place is taken."""
        with self._lock:
            if self._in_flight >= self.capacity:
                raise Busy(f"{self._in_flight} drawings are being decoded or wait for it, the "
                           f"most this server takes (ACTFLEX_DECODE_WORKERS + "
                           "ACTFLEX_DECODE_QUEUE); try again shortly", retry_after_s=5)
            self._in_flight += 1
            pool = self._executor()
        try:
            kind, value = await asyncio.wrap_future(
                pool.submit(_decode_here, data, task, model_id))
        except BrokenProcessPool:
            self._replace(pool)
            raise TooLarge("the decoder's process died while decoding this drawing (out of "
                           "memory?); send a smaller image") from None
        finally:
            with self._lock:
                self._in_flight -= 1
        if kind == "plan":
            return Plan(**value)
        raise _raised(value)

    def _replace(self, broken: ProcessPoolExecutor) -> None:
        with self._lock:
            if self._pool is broken:
                self._pool = None
        broken.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)

