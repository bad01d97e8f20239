"""The service on both backends with its workers started apart from the API, as on several
machines: `actflex worker --concurrency N` processes that know only the database URL (their
own working directory, their own robot cache) run the queue, an uploaded robot included; a
worker killed with -9 mid-job loses nothing; /api/health lists every worker by heartbeat."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys

import pytest
import yaml
from conftest import BACKENDS, ROOT
from support import wait_for_job
from test_safety_stop_jobs import wait_until

TASK = "Disassemble the battery pack"
# A cube of 0.18 m, for the UR10's base visual (the cylinder it replaces is 0.18 m across).
BOX_OBJ = b"".join(b"v %g %g %g\n" % (x, y, z) for x in (-0.09, 0.09) for y in (-0.09, 0.09)
                   for z in (0.0, 0.08)) + b"""f 1 2 4 3
f 5 7 8 6
f 1 5 6 2
f 3 4 8 7
f 1 3 7 5
f 2 6 8 4
"""


def _workers(url: str, base, concurrency: int = 1, **env: str) -> subprocess.Popen:
    """`actflex worker` started as another host would: its own directory, only the URL."""
    base.mkdir(parents=True, exist_ok=True)
    full = {**os.environ, "ACTFLEX_DATABASE_URL": url, "ACTFLEX_LEASE_SECONDS": "3",
            "ACTFLEX_HEARTBEAT_SECONDS": "0.5", "ACTFLEX_ROBOT_CACHE": str(base / "robots"),
            "ACTFLEX_ROBOT_DIR": "", "PYTHONPATH": str(ROOT), **env}
    log = open(base / "worker.log", "ab")
    return subprocess.Popen([sys.executable, "-m", "app.cli", "worker", "--concurrency",
                             str(concurrency)], cwd=base, env=full, stdout=log,
                            stderr=subprocess.STDOUT, start_new_session=True)


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)


def _submit(client, drawing: bytes, robot: str = "panda", placement: dict | None = None):
    r = client.post("/api/jobs", data={"task": TASK, "robot": robot, "scene": "SB",
                                       "placement": json.dumps(placement or {})},
                    files={"cad_image": ("sb.png", drawing, "image/png")})
    assert r.status_code == 202, r.text
    return r.json()["id"]


def _server(server_factory, request, backend: str, **env: str):
    url = request.getfixturevalue("pg_url") if backend == "postgresql" else None
    extra = {"ACTFLEX_DATABASE_URL": url} if url else {}
    server = server_factory(ACTFLEX_WORKERS="0", ACTFLEX_VISER_PORT="0", **extra, **env)
    return server, url or f"sqlite:///{server.db_path}"


@pytest.mark.parametrize("backend", BACKENDS)
def test_remote_workers_run_an_uploaded_robot_from_the_store(server_factory, request, backend,
                                                              sb_drawing, tmp_path):
    server, url = _server(server_factory, request, backend)
    ur10 = yaml.safe_load((ROOT / "robot_templates" / "ur10.yaml").read_text())
    # The base's visual is a mesh uploaded with the URDF: it too must reach the other host.
    urdf = (ROOT / "robot_templates" / "urdf" / "ur10.urdf").read_bytes().replace(
        b'<cylinder radius="0.09" length="0.08"/></geometry>\n      <material name="grey">',
        b'<mesh filename="meshes/base.obj"/></geometry>\n      <material name="grey">', 1)
    assert b"meshes/base.obj" in urdf
    with server.client() as c:
        body = json.dumps({**ur10, "name": "ur10_shared", "urdf": "mine.urdf"}).encode()

        def upload(*meshes):
            return c.post("/api/robots", files=[
                ("template", ("t.json", body, "application/json")),
                ("urdf", ("mine.urdf", urdf, "application/xml")),
                *(("meshes", (name, data, "application/octet-stream")) for name, data in meshes)])

        for name, why in (("../base.obj", "relative path"), ("/etc/base.obj", "relative path"),
                          ("meshes/other.obj", "does not refer")):
            refused = upload((name, BOX_OBJ))
            assert refused.status_code == 422 and why in refused.json()["detail"], refused.text
        up = upload(("meshes/base.obj", BOX_OBJ))
        assert up.status_code == 201, up.text
        assert c.get("/api/health").json()["backend"] == backend
        workers = _workers(url, tmp_path / "host-b", concurrency=2)
        try:
            live = wait_until(lambda: [w for w in c.get("/api/health").json()["workers"]
                                  if w["host"] == socket.gethostname()][1:] and
                         c.get("/api/health").json()["workers"], 90)
            assert len(live) == 2 and len({w["pid"] for w in live}) == 2
            assert all(w["id"].startswith(socket.gethostname() + ":") for w in live)
            assert all(0 <= w["beat_age_s"] < 3 for w in live)
            jobs = [_submit(c, sb_drawing, "ur10_shared", {"x": 0.1, "y": -0.1, "z": 0.1}),
                    _submit(c, sb_drawing)]
            done = [wait_for_job(c, j, timeout=240) for j in jobs]
            for job in done:
                assert job["status"] == "succeeded", (job["reason"], job["error"])
                assert job["result"]["metrics"]["all"] >= 0.9
            owners = {json.loads(line[6:])["data"].get("worker") for j in jobs
                      for line in c.get(f"/api/jobs/{j}/events").text.splitlines()
                      if line.startswith("data: ") and '"job.running"' in line}
            assert owners <= {w["id"] for w in live}
            stream = c.get(f"/api/jobs/{jobs[0]}/events").text
            seqs = [int(x[4:]) for x in stream.splitlines() if x.startswith("id: ")]
            assert seqs == list(range(1, len(seqs) + 1)) and "event: job.succeeded" in stream
        finally:
            _stop(workers)
        # A clean stop removes both rows at once.
        assert not [w for w in c.get("/api/health").json()["workers"]
                    if w["id"] in {x["id"] for x in live}]
    # The URDF and its mesh came from the store, into the other host's own cache.
    [mesh] = (tmp_path / "host-b" / "robots").glob("*/meshes/base.obj")
    assert mesh.read_bytes() == BOX_OBJ and (mesh.parent.parent / "ur10_shared.urdf").is_file()


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_remote_worker_killed_mid_job_loses_nothing(server_factory, request, backend,
                                                       sb_drawing, tmp_path):
    server, url = _server(server_factory, request, backend, ACTFLEX_LEASE_SECONDS="3")
    paced = {"ACTFLEX_SIM_PACE": "1.0"}  # real time, so the kill lands between steps
    a, b = (_workers(url, tmp_path / "a", **paced), _workers(url, tmp_path / "b", **paced))
    try:
        with server.client() as c:
            wait_until(lambda: len(c.get("/api/health").json()["workers"]) >= 2, 90)
            job_id = _submit(c, sb_drawing)
            job = wait_until(lambda: (j := c.get(f"/api/jobs/{job_id}").json())["steps_done"] >= 1
                        and j, 120)
            assert job["status"] == "running", job
            [runner] = [w for w in c.get("/api/health").json()["workers"]
                        if w["job_id"] == job_id]
            os.kill(runner["pid"], signal.SIGKILL)
            job = wait_for_job(c, job_id, timeout=150)
            assert job["status"] == "succeeded", (job["reason"], job["error"])
            assert job["attempts"] == 2 and job["result"]["metrics"]["all"] >= 0.9
            events = c.get(f"/api/jobs/{job_id}/events").text
            assert "event: job.reclaimed" in events
            trace = c.get(f"/api/jobs/{job_id}/trace").json()
            assert [t["module"] for t in trace].count("goal") == 1
            wait_until(lambda: runner["id"] not in
                  {w["id"] for w in c.get("/api/health").json()["workers"]}, 20)
    finally:
        for proc in (a, b):
            _stop(proc)
