"""The service from a terminal: `actflex submit | jobs | watch | trace | answer | stop`.

It talks to ACTFLEX_URL (default http://127.0.0.1:8000) with ACTFLEX_API_KEY as the bearer
key, over the same HTTP API as everything else. A refusal is printed in words with the
server's reason and the command exits 1; `watch` follows a job's event stream with a progress
bar and one line per step event, and picks the stream up again where it broke off.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

ENDED = ("succeeded", "failed", "cancelled")
STEP_EVENTS = ("step.started", "step.succeeded", "step.failed", "step.skipped", "step.waiting",
               "step.stopped")
console = Console()


class Refused(SystemExit):
    """The server said no (or could not be reached): printed in words, exit status 1."""

    def __init__(self, what: str, response: httpx.Response | None = None,
                 error: Exception | None = None):
        if response is not None:
            try:
                body = response.json()
                said = f"{body.get('detail', response.text)} ({body.get('reason', '?')})"
            except ValueError:
                said = response.text.strip()[:300] or response.reason_phrase
            message = f"{what}: HTTP {response.status_code}: {said}"
        else:
            message = f"{what}: {error}"
        super().__init__(f"actflex: {message}")


def connect() -> httpx.Client:
    """A client for ACTFLEX_URL with ACTFLEX_API_KEY."""
    key = os.environ.get("ACTFLEX_API_KEY")
    return httpx.Client(base_url=os.environ.get("ACTFLEX_URL", "http://127.0.0.1:8000"),
                        headers={"Authorization": f"Bearer {key}"} if key else {},
                        timeout=httpx.Timeout(30.0, read=60.0))


def call(client: httpx.Client, what: str, method: str, path: str, ok: int = 200,
         **kw: Any) -> Any:
    """One request; its JSON answer, or Refused."""
    try:
        response = client.request(method, path, **kw)
    except httpx.HTTPError as exc:
        raise Refused(f"{what} ({client.base_url})", error=exc) from None
    if response.status_code != ok:
        raise Refused(what, response)
    return response.json()


def submit(args: argparse.Namespace) -> None:
    """POST /api/jobs with the drawing; prints the job id (and follows it with --watch)."""
    drawing = Path(args.drawing)
    if not drawing.is_file():
        raise SystemExit(f"actflex: no drawing at {drawing}")
    form = {"task": args.task, "robot": args.robot, "scene": args.scene}
    for field in ("placement", "models", "pipeline", "scene_options", "outside_envelope"):
        if getattr(args, field):
            form[field] = getattr(args, field)
    with connect() as client:
        job = call(client, "submit", "POST", "/api/jobs", ok=202, data=form,
                   files={"cad_image": (drawing.name, drawing.read_bytes())})
        print(job["id"])
        if args.watch:
            follow(client, job["id"])


def jobs(args: argparse.Namespace) -> None:
    """GET /api/jobs as a table, newest first."""
    params: dict[str, Any] = {"limit": args.limit}
    for name in ("status", "robot", "scene", "q"):
        if getattr(args, name, None):
            params[name] = getattr(args, name)
    with connect() as client:
        rows, total = pages(client, params, every=args.all)
    table = Table("id", "status", "robot", "scene", "steps", "created (UTC)", "reason",
                  caption=f"{len(rows)} of {total} jobs")
    for job in rows:
        table.add_row(job["id"], job["status"], job["robot"], job["scene"],
                      f"{job['steps_done']}/{job['steps_planned']}",
                      time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(job["created_at"])),
                      job.get("reason") or "")
    console.print(table)


def pages(client: httpx.Client, params: dict[str, Any], every: bool
          ) -> tuple[list[dict[str, Any]], int]:
    """The first page of GET /api/jobs, or with `every` all of them (following X-Next-Cursor),
    and the total the server counts."""
    rows: list[dict[str, Any]] = []
    cursor = None
    while True:
        try:
            response = client.get("/api/jobs", params={**params, **(
                {"cursor": cursor} if cursor else {})})
        except httpx.HTTPError as exc:
            raise Refused("list jobs", error=exc) from exc
        if response.status_code != 200:
            raise Refused("list jobs", response)
        rows += response.json()
        cursor = response.headers.get("X-Next-Cursor")
        if not (every and cursor):
            return rows, int(response.headers.get("X-Total-Count", len(rows)))


def watch(args: argparse.Namespace) -> None:
    """Follow one job until it ends."""
    with connect() as client:
        follow(client, args.job_id)


def follow(client: httpx.Client, job_id: str) -> None:
    """The job's events as a progress bar and a step log, resumed after a dropped stream;
    exits 1 unless the job succeeded."""
    job = call(client, "read the job", "GET", f"/api/jobs/{job_id}")
    columns = (TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed:.0f}"
               "/{task.total:.0f} steps"), TimeElapsedColumn())
    with Progress(*columns, console=console, transient=False) as progress:
        bar = progress.add_task(f"job {job_id[:8]} {job['status']}",
                                total=max(job["steps_planned"], 1), completed=job["steps_done"])
        for event in events(client, job_id):
            kind, data = event["type"], event.get("data") or {}
            if kind not in STEP_EVENTS and not kind.startswith(("job.", "plan.")):
                continue  # a step's inner progress (frame, keypoint, action...): no line
            progress.console.print(_line(event))
            # The counts the bar shows change only with these events: one read each.
            job = call(client, "read the job", "GET", f"/api/jobs/{job_id}")
            progress.update(bar, total=max(job["steps_planned"], 1), completed=job["steps_done"],
                            description=f"job {job_id[:8]} {job['status']}")
            if kind == "step.waiting":
                progress.console.print(f"  {data.get('error') or 'waiting for a person'}: "
                                       f"actflex answer {job_id} placed|skip|abort")
    job = call(client, "read the job", "GET", f"/api/jobs/{job_id}")
    print(f"{job['status']}" + (f": {job['reason']}: {job['error']}" if job.get("reason")
                                else ""))
    if job["status"] != "succeeded":
        raise SystemExit(1)


def _line(event: dict[str, Any]) -> str:
    """One event as a log line."""
    data = event.get("data") or {}
    step = f"step {data['step']}" if "step" in data else ""
    said = data.get("text") or data.get("reason") or data.get("error") or ""
    return f"{event['seq']:>4} {event['type']:<16} {step:<8} {said}".rstrip()


def events(client: httpx.Client, job_id: str) -> Iterator[dict[str, Any]]:
    """The job's events from the start, until the stream's end; a broken stream is opened
    again from the last event seen (Last-Event-ID), at most 5 times in a row."""
    last, drops = 0, 0
    while True:
        try:
            with client.stream("GET", f"/api/jobs/{job_id}/events",
                               headers={"Last-Event-ID": str(last)}) as response:
                if response.status_code != 200:
                    response.read()
                    raise Refused("follow the job", response)
                for kind, data in _sse(response.iter_lines()):
                    if kind == "end":
                        return
                    event = json.loads(data)
                    last, drops = event["seq"], 0
                    yield event
            return
        except (httpx.TransportError, httpx.RemoteProtocolError) as exc:
            drops += 1
            if drops > 5:
                raise Refused("follow the job", error=exc) from None
            console.print(f"  (the stream broke: {exc}; again from event {last})")
            time.sleep(min(2.0, 0.25 * 2 ** drops))


def _sse(lines: Iterator[str]) -> Iterator[tuple[str, str]]:
    """(event type, data) per server-sent event; comments (keep-alives) skipped."""
    kind, data = "message", []
    for line in lines:
        if not line:
            if data:
                yield kind, "\n".join(data)
            kind, data = "message", []
        elif line.startswith("event:"):
            kind = line[6:].strip()
        elif line.startswith("data:"):
            data.append(line[5:].strip())


def trace(args: argparse.Namespace) -> None:
    """GET /api/jobs/{id}/trace as a table of calls."""
    with connect() as client:
        rows = call(client, "read the trace", "GET", f"/api/jobs/{args.job_id}/trace")
    table = Table("step", "module", "provider", "model", "try", "ok", "ms", "tokens in/out")
    for row in rows:
        tokens = f"{row.get('tokens_in') or '-'}/{row.get('tokens_out') or '-'}"
        table.add_row("" if row["step_index"] is None else str(row["step_index"]),
                      row["module"], row["provider"], row["model"], str(row["attempt"]),
                      "yes" if row["ok"] else "no", f"{row['latency_ms']:.0f}", tokens)
    console.print(table)


def answer(args: argparse.Namespace) -> None:
    """Answer the job's open question (placed, skip or abort)."""
    with connect() as client:
        prompts = call(client, "read the questions", "GET", f"/api/jobs/{args.job_id}/prompts")
        open_ones = [p for p in prompts if p["status"] == "open"]
        if not open_ones:
            raise SystemExit(f"actflex: job {args.job_id} asks nothing now")
        pid = open_ones[-1]["id"]
        call(client, "answer", "POST", f"/api/jobs/{args.job_id}/prompts/{pid}",
             json={"choice": args.choice, "simulate": args.simulate})
    print(f"answered {args.choice}")


def stop(args: argparse.Namespace) -> None:
    """A safety stop of the job's motion."""
    with connect() as client:
        done = call(client, "stop", "POST", f"/api/jobs/{args.job_id}/stop", ok=202)
    print(json.dumps(done))


def add_client_commands(sub: argparse._SubParsersAction) -> None:
    """submit, jobs, watch, trace, answer and stop."""
    s = sub.add_parser("submit", help="submit a drawing as a job (ACTFLEX_URL, ACTFLEX_API_KEY)")
    s.add_argument("drawing")
    s.add_argument("--task", required=True)
    s.add_argument("--robot", default="panda")
    s.add_argument("--scene", default="SB")
    s.add_argument("--placement", help='JSON, e.g. {"x": 0.05, "y": 0, "z": 0}')
    s.add_argument("--models", help='JSON {module: model id}')
    s.add_argument("--pipeline", help="JSON job layout")
    s.add_argument("--scene-options", dest="scene_options", help="JSON scene options")
    s.add_argument("--outside-envelope", dest="outside_envelope", choices=("refuse", "accept"),
                   help="a placement outside the robot's proved envelope: refused (the "
                        "server's default) or accepted with a warning")
    s.add_argument("--watch", action="store_true", help="follow the job until it ends")
    s.set_defaults(func=submit)
    j = sub.add_parser("jobs", help="the newest jobs on the server")
    j.add_argument("--status")
    j.add_argument("--robot")
    j.add_argument("--scene")
    j.add_argument("--q", help="words of the task, or the start of a job id")
    j.add_argument("--limit", type=int, default=20, help="jobs a page")
    j.add_argument("--all", action="store_true", help="every page, not only the first")
    j.set_defaults(func=jobs)
    for name, fn, text in (("watch", watch, "follow a job's events until it ends"),
                           ("trace", trace, "a job's model calls as a table"),
                           ("stop", stop, "a safety stop of a job's motion")):
        p = sub.add_parser(name, help=text)
        p.add_argument("job_id")
        p.set_defaults(func=fn)
    a = sub.add_parser("answer", help="answer the question a job asks (a missing part)")
    a.add_argument("job_id")
    a.add_argument("choice", choices=("placed", "skip", "abort"))
    a.add_argument("--simulate", action="store_true",
                   help="in the simulated cell, 'placed' first puts the part back")
    a.set_defaults(func=answer)
