"""`actflex bench waits`: how long a job is still after a person acts on it.

A server of its own (one worker, a temporary SQLite file, the cell at real-time pace unless
told otherwise) runs SB jobs. Each try times, from
the moment the API accepted the request, the first scene frame whose arm joints differ from
the frame before it (the next motion): after an answer "placed" to a missing cell's question,
and after a resume of a job paused at its first step's end. Prints the median and the worst
of each and writes waits.csv.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import httpx

from app.bench.rows import write_rows
from app.bench.serve import poll_until, start_api

TASK = "Disassemble the battery pack"
MOVED_RAD = 1e-3  # a joint this far from the frame before: the arm moves


def run_waits(tries: int, out: Path, pace: float = 1.0) -> list[dict]:
    """`tries` waits of each kind with the cell at `pace` (1: real time, as a person watching
    has it); one row per wait, also written to `out`/waits.csv."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        proc, url = start_api({"ACTFLEX_DATABASE_URL": f"sqlite:///{tmp}/waits.db",
                               "ACTFLEX_SIM_PACE": str(pace)}, workers=1)
        try:
            with httpx.Client(base_url=url, timeout=30) as c:
                drawing = c.get("/api/scenes/SB/cad").content
                for n in range(tries):
                    rows.append({"kind": "answer", "try": n + 1, **_after_answer(c, drawing)})
                    rows.append({"kind": "resume", "try": n + 1, **_after_resume(c, drawing)})
        finally:
            proc.terminate()
            proc.wait(20)
    out.mkdir(parents=True, exist_ok=True)
    write_rows(rows, ["kind", "try", "job", "wait_s"], out / "waits.csv")
    return rows


def _submit(c: httpx.Client, drawing: bytes, **form: str) -> str:
    response = c.post("/api/jobs", data={"task": TASK, "robot": "panda", "scene": "SB", **form},
                      files={"cad_image": ("sb.png", drawing, "image/png")})
    response.raise_for_status()
    return response.json()["id"]


def _after_answer(c: httpx.Client, drawing: bytes) -> dict:
    job = _submit(c, drawing, scene_options=json.dumps({"missing": ["cell"]}))
    prompt = poll_until(lambda: next((p for p in c.get(f"/api/jobs/{job}/prompts").json()
                                 if p["status"] == "open"), None))
    frames = c.get(f"/api/jobs/{job}/frames").json()
    t0 = time.time()
    c.post(f"/api/jobs/{job}/prompts/{prompt['id']}",
           json={"choice": "placed", "simulate": True}).raise_for_status()
    return {"job": job, "wait_s": _next_motion(c, job, frames[-1], t0)}


def _after_resume(c: httpx.Client, drawing: bytes) -> dict:
    job = _submit(c, drawing)
    poll_until(lambda: c.get(f"/api/jobs/{job}").json()["status"] == "running")
    c.post(f"/api/jobs/{job}/pause").raise_for_status()
    poll_until(lambda: c.get(f"/api/jobs/{job}").json()["status"] in ("paused", "succeeded"))
    frames = c.get(f"/api/jobs/{job}/frames").json()
    t0 = time.time()
    c.post(f"/api/jobs/{job}/resume").raise_for_status()
    return {"job": job, "wait_s": _next_motion(c, job, frames[-1], t0)}


def _next_motion(c: httpx.Client, job: str, last: dict, t0: float) -> float:
    """Seconds from `t0` to the worker's record of the first frame after `last` that moved."""
    seq, joints = last["seq"], last["joints"]
    while True:
        for frame in c.get(f"/api/jobs/{job}/frames", params={"after": seq}).json():
            seq = frame["seq"]
            if max(abs(a - b) for a, b in zip(frame["joints"], joints, strict=False)) > MOVED_RAD:
                return round(frame["wall"] - t0, 3)
            joints = frame["joints"]
        time.sleep(0.02)


def format_waits(rows: list[dict]) -> str:
    """Median and worst wait of each kind."""
    lines = []
    for kind in ("answer", "resume"):
        waits = [r["wait_s"] for r in rows if r["kind"] == kind]
        lines.append(f"{kind:>6}: {len(waits)} tries, median {statistics.median(waits):.3f} s, "
                     f"max {max(waits):.3f} s")
    return "\n".join(lines)


def add_waits_parser(kinds: argparse._SubParsersAction) -> None:
    """`actflex bench waits`."""
    waits = kinds.add_parser("waits", help="the wait from an answer or a resume to the arm's "
                             "next motion (median and max)")
    waits.add_argument("--tries", type=int, default=10)
    waits.add_argument("--out", default="bench_out/waits")
    waits.add_argument("--pace", type=float, default=1.0,
                       help="wall seconds per simulated second (1: real time)")
    waits.set_defaults(func=lambda args: print(format_waits(run_waits(
        args.tries, Path(args.out), args.pace))))
