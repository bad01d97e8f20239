"""Who may command the robot: API keys and roles, the monitor's session cookie, Host and
Origin checks, the loopback-only open mode, admission control, and the 3D view's websocket."""

from __future__ import annotations

import asyncio
import os
import subprocess
import sys

import httpx
import pytest
import websockets
from conftest import ROOT, free_port

from app.store import keys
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
