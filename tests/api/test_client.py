"""The terminal client against a real server: submit and watch a job, list it, read its
trace, answer a question, stop a job, and a refusal said in words; and the form it sends."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from support import wait_for_job

ROOT = Path(__file__).resolve().parents[2]
TASK = "Disassemble the battery pack"


def actflex(server, *args: str, key: str | None = None) -> subprocess.CompletedProcess:
    env = {**os.environ, "ACTFLEX_URL": server.url, "COLUMNS": "200"}
    env.pop("ACTFLEX_API_KEY", None)
    if key:
        env["ACTFLEX_API_KEY"] = key
    return subprocess.run([sys.executable, "-m", "app.cli", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=180)


def test_submit_watch_list_and_trace(server_factory, sb_drawing, tmp_path):
    server = server_factory(ACTFLEX_WORKERS="1")
    drawing = tmp_path / "sb.png"
    drawing.write_bytes(sb_drawing)
    done = actflex(server, "submit", str(drawing), "--task", TASK, "--scene", "SB", "--watch")
    assert done.returncode == 0, done.stderr
    job_id = done.stdout.splitlines()[0]
    assert len(job_id) == 32
    assert "step.succeeded" in done.stdout and "2/2 steps" in done.stdout
    assert done.stdout.rstrip().endswith("succeeded")

    listed = actflex(server, "jobs", "--status", "succeeded")
    assert listed.returncode == 0 and job_id in listed.stdout and "2/2" in listed.stdout
    assert "1 of 1 jobs" in listed.stdout
    # Pages of one job each, followed to the end; a search narrows them.
    second = actflex(server, "submit", str(drawing), "--task", "Open the pack", "--watch")
    assert second.returncode == 0, second.stderr
    paged = actflex(server, "jobs", "--limit", "1", "--all")
    assert paged.returncode == 0 and "2 of 2 jobs" in paged.stdout and job_id in paged.stdout
    found = actflex(server, "jobs", "--q", "open pack")
    assert "1 of 1 jobs" in found.stdout and job_id not in found.stdout
    traced = actflex(server, "trace", job_id)
    assert traced.returncode == 0
    assert all(module in traced.stdout for module in ("goal", "perception", "action"))

    watched = actflex(server, "watch", job_id)  # an ended job: its whole log, then its end
    assert watched.returncode == 0 and "job.succeeded" in watched.stdout


def test_a_question_answered_and_refusals_in_words(server_factory, sb_drawing, tmp_path):
    server = server_factory(ACTFLEX_WORKERS="1")
    drawing = tmp_path / "sb.png"
    drawing.write_bytes(sb_drawing)
    asked = actflex(server, "submit", str(drawing), "--task", TASK, "--scene", "SB",
                    "--scene-options", '{"missing": ["cell"]}')
    job_id = asked.stdout.strip()
    with server.client() as c:
        assert wait_for_job(c, job_id, 120, states=("paused",))["reason"] == "missing_part"
    answered = actflex(server, "answer", job_id, "skip")
    assert answered.returncode == 0 and "answered skip" in answered.stdout
    with server.client() as c:
        assert wait_for_job(c, job_id, 120)["status"] == "succeeded"

    unknown = actflex(server, "stop", "no-such-job")
    assert unknown.returncode == 1
    assert "HTTP 404" in unknown.stderr and "(not_found)" in unknown.stderr
    missing = actflex(server, "submit", str(tmp_path / "none.png"), "--task", TASK)
    assert missing.returncode == 1 and "no drawing at" in missing.stderr
    bad = actflex(server, "submit", str(drawing), "--task", TASK, "--placement", "{oops")
    assert bad.returncode == 1 and "HTTP 422" in bad.stderr


def test_watch_resumes_a_broken_stream_from_the_last_event():
    import httpx

    from app import client as terminal

    seen_from: list[str] = []

    def _event(seq: int, kind: str) -> bytes:
        return (f'id: {seq}\nevent: {kind}\ndata: {{"seq": {seq}, "type": "{kind}", '
                f'"data": {{}}}}\n\n').encode()

    def stream(request: httpx.Request) -> httpx.Response:
        after = request.headers["last-event-id"]
        seen_from.append(after)
        if after == "0":  # the first stream breaks after two events
            def broken():
                yield _event(1, "job.running")
                yield _event(2, "step.started")
                raise httpx.RemoteProtocolError("peer closed the connection")
            return httpx.Response(200, content=broken())
        return httpx.Response(200, content=_event(3, "job.succeeded") + b"event: end\ndata: {}\n\n")

    with httpx.Client(transport=httpx.MockTransport(stream), base_url="http://test") as c:
        got = [e["seq"] for e in terminal.events(c, "j1")]
    assert got == [1, 2, 3] and seen_from == ["0", "2"]


def test_submit_passes_outside_envelope_on(monkeypatch, tmp_path, capsys):
    """`--outside-envelope accept` goes into the job's form as the field the API reads."""
    import argparse

    import httpx

    from app import client

    sent: list[bytes] = []

    def answer(request: httpx.Request) -> httpx.Response:
        sent.append(request.read())
        return httpx.Response(202, json={"id": "j1", "status": "queued"})

    monkeypatch.setattr(client, "connect", lambda: httpx.Client(
        base_url="http://actflex.test", transport=httpx.MockTransport(answer)))
    parser = argparse.ArgumentParser()
    client.add_client_commands(parser.add_subparsers())
    drawing = tmp_path / "sb.png"
    drawing.write_bytes(b"png")
    for extra in ([], ["--outside-envelope", "accept"]):
        args = parser.parse_args(["submit", str(drawing), "--task", TASK, *extra])
        args.func(args)
    plain, insisting = sent
    assert b'name="outside_envelope"' not in plain
    assert b'name="outside_envelope"\r\n\r\naccept' in insisting
    assert capsys.readouterr().out.split() == ["j1", "j1"]
