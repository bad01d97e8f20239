"""`POST /api/cad/decode` decodes in a child process with a memory cap: decompression bombs sent
at once hit the cap (413) or wait their turn (503 past the queue), the API process stays
small, and an ordinary drawing decodes afterwards. A real service on 127.0.0.1."""

from __future__ import annotations

import time
from pathlib import Path

from app.bench.decode_bombs import MIB, MemoryPeaks, bomb_png, descendants, rss, send_at_once


def test_bombs_at_once_hit_the_decoders_cap_not_the_api(server_factory, sb_drawing):
    server = server_factory(ACTFLEX_WORKERS="0", ACTFLEX_DECODE_MEMORY_MB="768",
                            ACTFLEX_DECODE_QUEUE="2")
    idle = rss(server.proc.pid)
    peaks = MemoryPeaks(server.proc.pid)
    peaks.start()
    answers = send_at_once(server.url, bomb_png(), 4)  # one decodes, two wait, one is refused
    peaks.stop()
    statuses = sorted(a["status"] for a in answers)
    assert statuses == [413, 413, 413, 503], answers
    assert peaks.own - idle < 150 * MIB, (idle // MIB, peaks.own // MIB)
    assert 0 < peaks.children < 900 * MIB, peaks.children // MIB
    with server.client() as c:
        decoded = c.post("/api/cad/decode", files={"image": ("sb.png", sb_drawing, "image/png")})
        assert decoded.status_code == 200, decoded.text
        assert "cell" in decoded.json()["components"]
    children = descendants(server.proc.pid)
    assert children, "the decode child runs beside the API"
    server.proc.kill()  # however the API dies, its decode children go with it
    server.proc.wait(10)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(Path(f"/proc/{pid}").exists() for pid in children):
        time.sleep(0.1)
    assert not any(Path(f"/proc/{pid}").exists() for pid in children)
