"""`actflex bench decode-bombs`: concurrent decompression bombs against `POST /api/cad/decode`.

A 40-megapixel, 16-bit RGBA PNG of smooth gradients compresses to a fraction of a megabyte
and unpacks to 320 MB. The bench sends `count` of them at once to a fresh service and samples,
every 50 ms, the resident memory of the API process and of its children (the decode pool),
then prints each answer and the peaks.
"""

from __future__ import annotations

import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import cv2
import httpx
import numpy as np

from app.bench.memory import rss_mb
from app.bench.serve import start_api

MIB = 1024 * 1024


def bomb_png(side: int = 6324) -> bytes:
    """A side x side 16-bit RGBA PNG (40 MP by default) that compresses to almost nothing."""
    ramp = np.linspace(0, 65535, side, dtype=np.uint16)
    image = np.empty((side, side, 4), np.uint16)
    image[..., 0], image[..., 1] = ramp[:, None], ramp[None, :]
    image[..., 2], image[..., 3] = 30000, 65535
    ok, encoded = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    assert ok
    return encoded.tobytes()


def rss(pid: int) -> int:
    """A process's resident memory in bytes (0 once it is gone)."""
    return round((rss_mb(pid) or 0.0) * 1024 * 1024)


def descendants(pid: int) -> list[int]:
    """Every child, grandchild... of a process (Linux /proc)."""
    found: list[int] = []
    for children in Path(f"/proc/{pid}/task").glob("*/children"):
        try:
            for child in map(int, children.read_text().split()):
                found += [child, *descendants(child)]
        except OSError:
            continue
    return found


class MemoryPeaks(threading.Thread):
    """Samples the resident memory of a process and of its descendants until stopped."""

    def __init__(self, pid: int, every_s: float = 0.05):
        super().__init__(name="memory-peaks", daemon=True)
        self.pid, self.every_s = pid, every_s
        self.own = self.children = 0
        self._stopping = threading.Event()

    def run(self) -> None:
        while not self._stopping.wait(self.every_s):
            self.own = max(self.own, rss(self.pid))
            self.children = max(self.children, sum(map(rss, descendants(self.pid))))

    def stop(self) -> None:
        self._stopping.set()
        self.join(5)


def send_at_once(url: str, data: bytes, count: int) -> list[dict[str, Any]]:
    """`count` decodes of `data` started together; each answer's status, seconds and reason."""
    answers: list[dict[str, Any]] = []

    def one() -> None:
        started = time.monotonic()
        answer = httpx.post(f"{url}/api/cad/decode", timeout=600,
                            files={"image": ("bomb.png", data, "image/png")})
        reason = answer.json().get("reason") if answer.status_code != 200 else "decoded"
        answers.append({"status": answer.status_code, "seconds": round(
            time.monotonic() - started, 1), "reason": reason})

    threads = [threading.Thread(target=one) for _ in range(count)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return answers


def run_bombs(count: int = 4, env: dict[str, str] | None = None) -> dict[str, Any]:
    """A fresh service, `count` bombs at once: the answers and the memory peaks (MiB)."""
    data = bomb_png()
    with tempfile.TemporaryDirectory(prefix="actflex-bombs-") as tmp:
        proc, url = start_api({"ACTFLEX_DATABASE_URL": f"sqlite:///{Path(tmp) / 'b.db'}",
                               **(env or {})})
        try:
            idle = rss(proc.pid)
            peaks = MemoryPeaks(proc.pid)
            peaks.start()
            answers = send_at_once(url, data, count)
            peaks.stop()
        finally:
            proc.terminate()
            proc.wait(30)
    return {"bomb_mib": round(len(data) / MIB, 2), "answers": answers,
            "api_idle_mib": idle // MIB, "api_peak_mib": peaks.own // MIB,
            "decoders_peak_mib": peaks.children // MIB}
