"""Who may command the robot: API keys and roles, the monitor's session cookie, Host and
Origin checks, the loopback-only open mode, admission control, and the 3D view's websocket."""

from __future__ import annotations

import asyncio
import os
import subprocess
import sys
import threading
import time

import httpx
import pytest
import websockets
from conftest import ROOT, free_port

from app.store import keys
from app.store import queries as q
from app.store.db import open_database


def _db(server):
    return open_database(f"sqlite:///{server.db_path}")


def _submit(client: httpx.Client, drawing: bytes, **headers: str) -> httpx.Response:
    return client.post("/api/jobs", files={"cad_image": ("cad.png", drawing, "image/png")},
                       data={"task": "Disassemble the battery pack", "scene": "SB"},
                       headers=headers)


@pytest.fixture(scope="module")
def keyed(server_factory):
    """A server without workers whose store has an admin, an operator and a revoked key."""
    server = server_factory(ACTFLEX_WORKERS="0", ACTFLEX_MAX_JOBS_PER_KEY="2")
    db = _db(server)
    made = {"admin": keys.create_key(db, "alice", "admin"),
            "operator": keys.create_key(db, "bob", "operator"),
            "revoked": keys.create_key(db, "carol", "operator")}
    keys.revoke_key(db, "carol")
    db.dispose()
    return server, made


def test_open_service_answers_without_a_key(server_factory, sb_drawing):
    server = server_factory(ACTFLEX_WORKERS="0", ACTFLEX_VISER_PORT="0")
    with server.client() as c:
        assert c.get("/api/session").json() == {"mode": "open", "name": None, "role": None}
        assert _submit(c, sb_drawing).status_code == 202
        assert "workers" in c.get("/api/health").json()


def test_reads_and_writes_need_a_key_of_the_right_role(keyed, sb_drawing):
    server, made = keyed
    with server.client() as c:
        refused = c.get("/api/jobs")
        assert refused.status_code == 401
        assert refused.headers["www-authenticate"] == "Bearer"
        assert refused.json()["reason"] == "unauthorized"
        assert _submit(c, sb_drawing).status_code == 401
        # Health still answers, without what only a key holder may see.
        assert c.get("/api/health").json() == {"status": "ok", "auth": "keys"}
        paths = c.get("/openapi.json").json()["paths"]  # closed: a key, optional on health
        assert paths["/api/jobs"]["get"]["security"] == [{"HTTPBearer": []}]
        assert paths["/api/health"]["get"]["security"] == [{}, {"HTTPBearer": []}]

        bad = {"Authorization": f"Bearer {made['revoked']}"}
        assert c.get("/api/jobs", headers=bad).status_code == 401
        assert c.get("/api/jobs", headers={"Authorization": "Bearer afx_guess"}).status_code == 401

        operator = {"Authorization": f"Bearer {made['operator']}"}
        assert c.get("/api/jobs", headers=operator).status_code == 200
        created = _submit(c, sb_drawing, **operator)
        assert created.status_code == 202
        job = c.get(f"/api/jobs/{created.json()['id']}", headers=operator).json()
        assert job["status"] == "queued"
        # Knowledge can forbid steps, robots and products change the cell: admin only.
        doc = {"title": "Lid rule", "text": "Do not remove the blue lid."}
        forbidden = c.post("/api/knowledge", json=doc, headers=operator)
        assert forbidden.status_code == 403, forbidden.text
        assert "admin" in forbidden.json()["detail"]
        assert c.post("/api/scenes", json={"name": "x"}, headers=operator).status_code == 403

        admin = {"Authorization": f"Bearer {made['admin']}"}
        assert c.post("/api/knowledge", json=doc, headers=admin).status_code == 201
        assert c.post(f"/api/jobs/{job['id']}/cancel", headers=admin).status_code == 200


def test_revoking_a_key_takes_effect_at_once(keyed):
    server, _ = keyed
    db = _db(server)
    key = keys.create_key(db, "dave", "operator")
    with server.client(headers={"Authorization": f"Bearer {key}"}) as c:
        assert c.get("/api/jobs").status_code == 200
        keys.revoke_key(db, "dave")
        assert c.get("/api/jobs").status_code == 401
    db.dispose()


def test_revoking_every_key_leaves_the_service_closed_until_opened(server_factory):
    server = server_factory(ACTFLEX_WORKERS="0", ACTFLEX_VISER_PORT="0")
    db = _db(server)
    keys.create_key(db, "only", "admin")
    keys.revoke_key(db, "only")  # the last key: the service stays closed, it does not open
    with server.client() as c:
        assert c.get("/api/jobs").status_code == 401
        assert c.post("/api/jobs/x/cancel").status_code == 401
        assert c.get("/api/health").json()["auth"] == "keys"
        env = {**os.environ, "ACTFLEX_DATABASE_URL": f"sqlite:///{server.db_path}"}
        opened = subprocess.run([sys.executable, "-m", "app.cli", "keys", "open"], cwd=ROOT,
                                env=env, capture_output=True, text=True, timeout=60)
        assert opened.returncode == 0, opened.stderr
        assert c.get("/api/jobs").status_code == 200  # opened by hand, on loopback
    keys.create_key(db, "again", "admin")
    with pytest.raises(Exception, match="live keys"):
        keys.reopen(db)  # never while a live key exists
    db.dispose()


def test_a_stopped_job_is_resumed_or_cancelled_by_its_owner_or_an_admin(keyed, sb_drawing):
    server, made = keyed
    db = _db(server)
    owner = {"Authorization": f"Bearer {keys.create_key(db, 'fay', 'operator')}"}
    other = {"Authorization": f"Bearer {keys.create_key(db, 'gus', 'operator')}"}
    admin = {"Authorization": f"Bearer {made['admin']}"}
    db.dispose()
    with server.client() as c:
        job_id = _submit(c, sb_drawing, **owner).json()["id"]
        stopped = c.post(f"/api/jobs/{job_id}/stop", headers=other)  # anyone may stop
        assert stopped.status_code == 200 and stopped.json()["reason"] == "safety_stop"
        for verb in ("resume", "cancel"):
            refused = c.post(f"/api/jobs/{job_id}/{verb}", headers=other)
            assert refused.status_code == 403, refused.text
            assert "fay" in refused.json()["detail"]
        assert c.post(f"/api/jobs/{job_id}/resume", headers=admin).status_code == 200
        c.post(f"/api/jobs/{job_id}/stop", headers=other)
        assert c.post(f"/api/jobs/{job_id}/cancel", headers=owner).status_code == 200
    db = _db(server)
    said = {e.type: e.data for e in q.events_after(db, job_id)}
    db.dispose()
    assert said["job.resumed"]["by"] == "alice" and said["job.cancelled"]["by"] == "fay"


def test_pausing_and_resuming_does_not_get_past_the_queue_limit(keyed, sb_drawing):
    server, _ = keyed
    db = _db(server)
    key = {"Authorization": f"Bearer {keys.create_key(db, 'hal', 'operator')}"}
    db.dispose()
    with server.client(headers=key) as c:
        first = [_submit(c, sb_drawing).json()["id"] for _ in range(2)]
        for job_id in first:
            assert c.post(f"/api/jobs/{job_id}/pause").status_code == 200
        again = [_submit(c, sb_drawing) for _ in range(2)]  # paused jobs hold no slot
        assert [r.status_code for r in again] == [202, 202]
        for job_id in first:
            refused = c.post(f"/api/jobs/{job_id}/resume")
            assert refused.status_code == 429 and refused.json()["reason"] == "queue_full"
            assert c.get(f"/api/jobs/{job_id}").json()["status"] == "paused"
    db = _db(server)
    queued = [j for j in q.list_jobs(db, status="queued") if j.submitted_by == "hal"]
    db.dispose()
    assert len(queued) == 2


def test_a_dry_run_takes_an_admin_and_a_robot_has_one_at_a_time(keyed):
    server, made = keyed
    operator = {"Authorization": f"Bearer {made['operator']}"}
    admin = {"Authorization": f"Bearer {made['admin']}"}
    url = "/api/robots/uarm_swift_pro/validation"
    with server.client() as c, server.client() as c2:
        refused = c.get(url, params={"quick": "true"}, headers=operator)
        assert refused.status_code == 403 and "admin" in refused.json()["detail"]
        first: dict = {}
        # The full run (every corner: seconds) first, so that it is surely still running when
        # the quick one asks; a quick run can be over in less than a second.
        runner = threading.Thread(target=lambda: first.update(
            answer=c2.get(url, headers=admin)))
        runner.start()
        time.sleep(1.0)  # the full run is under way in its child
        other = c.get(url, params={"quick": "true"}, headers=admin)  # must wait its turn
        runner.join(60)
        assert other.status_code == 503 and other.headers["retry-after"], other.text
        assert first["answer"].status_code == 200
        kept = c.get(url, headers=operator)  # kept: any key reads it
        assert kept.status_code == 200 and kept.json()["validation"] == first["answer"].json()[
            "validation"]


def test_the_monitor_signs_in_with_a_session_cookie(keyed):
    server, made = keyed
    with server.client() as c:
        assert c.post("/api/session", json={"key": "afx_wrong"}).status_code == 401
        signed = c.post("/api/session", json={"key": made["operator"]})
        assert signed.status_code == 200 and signed.json()["name"] == "bob"
        cookie = signed.headers["set-cookie"].lower()
        assert "httponly" in cookie and "samesite=strict" in cookie and "max-age" not in cookie
        # The cookie now carries the key: lists, images and the event stream need no header.
        assert c.get("/api/jobs").status_code == 200
        assert c.get("/api/session").json()["role"] == "operator"
        c.delete("/api/session")
        c.cookies.clear()
        assert c.get("/api/jobs").status_code == 401


def test_foreign_hosts_and_origins_are_refused(keyed, sb_drawing):
    server, made = keyed
    operator = {"Authorization": f"Bearer {made['operator']}"}
    with server.client() as c:
        # DNS rebinding: the attacker's name resolves to us, the Host header still says theirs.
        rebound = c.get("/api/jobs", headers={**operator, "Host": "evil.example:8000"})
        assert rebound.status_code == 403 and "Host" in rebound.json()["detail"]
        assert c.get("/api/jobs", headers={**operator, "Host": "localhost"}).status_code == 200
        cross = _submit(c, sb_drawing, **operator, Origin="http://evil.example")
        assert cross.status_code == 403 and "cross-origin" in cross.json()["detail"]
        assert _submit(c, sb_drawing, **operator, Origin="null").status_code == 403
        same = _submit(c, sb_drawing, **operator, Origin=server.url)
        assert same.status_code == 202, same.text


def test_a_key_holder_has_a_bounded_share_of_the_queue(keyed, sb_drawing):
    server, made = keyed
    db = _db(server)
    key = keys.create_key(db, "erin", "operator")
    db.dispose()
    with server.client(headers={"Authorization": f"Bearer {key}"}) as c:
        assert [_submit(c, sb_drawing).status_code for _ in range(2)] == [202, 202]
        full = _submit(c, sb_drawing)
        assert full.status_code == 429
        assert full.json()["reason"] == "queue_full"
        assert 1 <= int(full.headers["retry-after"]) <= 300
        # Another key is not held back by erin's share.
        other = {"Authorization": f"Bearer {made['admin']}"}
        assert _submit(c, sb_drawing, **other).status_code == 202


def test_the_whole_queue_is_bounded(server_factory, sb_drawing):
    server = server_factory(ACTFLEX_WORKERS="0", ACTFLEX_VISER_PORT="0",
                            ACTFLEX_MAX_QUEUED_JOBS="3")
    with server.client() as c:
        codes = [_submit(c, sb_drawing).status_code for _ in range(5)]
        assert codes == [202, 202, 202, 429, 429]
        assert len(c.get("/api/jobs", params={"status": "queued"}).json()) == 3


def test_an_open_service_will_not_listen_beyond_loopback(tmp_path):
    env = {**os.environ, "ACTFLEX_DATABASE_URL": f"sqlite:///{tmp_path / 'a.db'}",
           "ACTFLEX_HOST": "0.0.0.0", "ACTFLEX_PORT": str(free_port()),
           "ACTFLEX_WORKERS": "0", "ACTFLEX_VISER_PORT": "0"}
    done = subprocess.run([sys.executable, "-m", "app.cli", "serve"], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode != 0
    assert "without API keys" in done.stderr


def test_the_keys_command_prints_a_key_once_and_stores_its_hash(tmp_path):
    env = {**os.environ, "ACTFLEX_DATABASE_URL": f"sqlite:///{tmp_path / 'k.db'}"}

    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "app.cli", "keys", *args], cwd=ROOT,
                              env=env, capture_output=True, text=True, timeout=60)

    made = run("create", "ops", "--role", "operator")
    assert made.returncode == 0, made.stderr
    key = made.stdout.strip()
    assert key.startswith("afx_") and len(key) > 40
    raw = (tmp_path / "k.db").read_bytes()
    assert key.encode() not in raw  # only the hash is stored
    assert run("create", "ops", "--role", "admin").returncode != 0  # name taken
    listed = run("list").stdout
    assert "ops\toperator" in listed and key not in listed
    assert run("revoke", "ops").returncode == 0
    assert "revoked" in run("list").stdout
    assert run("revoke", "nobody").returncode != 0


def test_the_3d_view_refuses_websockets_without_a_key_or_from_elsewhere(keyed):
    server, made = keyed
    with server.client() as c:
        port = c.get("/api/viewer", headers={"Authorization": f"Bearer {made['admin']}"}
                     ).json()["port"]
    url = f"ws://127.0.0.1:{port}/"
    import viser

    proto = [f"viser-v{viser.__version__}"]

    async def opens(headers: dict[str, str]) -> bool:
        """Whether the view keeps the socket open and sends a scene (False: closed 1008)."""
        async with websockets.connect(url, subprotocols=proto, additional_headers=headers,
                                      max_size=None) as ws:
            try:
                while True:
                    await asyncio.wait_for(ws.recv(), timeout=5)
            except websockets.ConnectionClosed as closed:
                return closed.rcvd is None or closed.rcvd.code != 1008
            except TimeoutError:
                return True

    cookie = {"Cookie": f"actflex_key={made['operator']}"}
    assert asyncio.run(opens({})) is False
    assert asyncio.run(opens({"Cookie": "actflex_key=afx_wrong"})) is False
    assert asyncio.run(opens({**cookie, "Origin": "http://evil.example"})) is False
    assert asyncio.run(opens({**cookie, "Origin": f"http://127.0.0.1:{port}"})) is True
