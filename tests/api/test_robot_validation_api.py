"""A robot's dry-run report over HTTP (issue 20): GET /api/robots/{name}/validation, computed in
a child process (the API keeps answering meanwhile), kept for the next request; and the
explanation of every template field the monitor shows beside it."""

from __future__ import annotations

import asyncio
import errno
import threading
import time

import httpx
import pytest

from app.api.dry_runs import dry_run_elsewhere
from app.api.robot_help import FIELD_HELP
from app.errors import BadInput
from app.sim.robot import RobotTemplate, load_template

HEALTH_LIMIT_S = 1.0  # the API's answer to /api/health while a dry run is in progress


def test_every_template_field_is_explained():
    assert set(FIELD_HELP) == set(RobotTemplate.model_fields)
    for field, text in FIELD_HELP.items():
        assert len(text) > 20 and text[0].isupper() and text.endswith((".", ")")), field


def test_a_dry_run_over_its_time_is_stopped_with_a_reason():
    started = time.monotonic()
    with pytest.raises(BadInput) as caught:
        asyncio.run(dry_run_elsewhere(load_template("panda"), None, timeout_s=0.5))
    assert caught.value.reason == "dry_run_timeout"
    assert "ACTFLEX_ROBOT_DRY_RUN_TIMEOUT_S" in str(caught.value)
    assert time.monotonic() - started < 15  # stopped, not waited for


@pytest.fixture(scope="module")
def server(server_factory):
    return server_factory(ACTFLEX_WORKERS="0", ACTFLEX_VISER_PORT="0")


@pytest.fixture(scope="module")
def first(server):
    """The first (uncached) quick report of the Panda, and how long /api/health took each
    time it was asked while that dry run was in progress."""
    answer: dict = {}

    def ask() -> None:
        with server.client() as c:  # 30 s: a quick dry run takes a few
            answer["response"] = c.get("/api/robots/panda/validation", params={"quick": "true"})

    thread = threading.Thread(target=ask)
    started = time.monotonic()
    thread.start()
    health: list[float] = []
    with httpx.Client(base_url=server.url, timeout=10) as c:
        time.sleep(0.5)  # the child process is up and simulating
        while thread.is_alive():
            t0 = time.monotonic()
            assert c.get("/api/health").status_code == 200
            if thread.is_alive():  # still in progress when health answered
                health.append(time.monotonic() - t0)
            time.sleep(0.1)
    thread.join()
    return {"response": answer["response"], "health_s": health,
            "seconds": time.monotonic() - started}


def test_the_api_answers_while_a_dry_run_is_in_progress(first):
    health = first["health_s"]
    print(f"dry run {first['seconds']:.1f} s; /api/health {len(health)} times, slowest "
          f"{max(health):.3f} s")
    assert len(health) >= 5, first  # the dry run took seconds, and health was asked meanwhile
    assert max(health) < HEALTH_LIMIT_S, health


def test_the_report_of_a_built_in_robot(first, server):
    response = first["response"]
    assert response.status_code == 200, response.text
    body = response.json()
    assert body["name"] == "panda" and body["template"]["name"] == "panda"
    assert body["fields"] == FIELD_HELP
    report = body["validation"]
    assert report["ok"] is True and report["robot"] == "panda"
    names = [c["name"] for c in report["checks"]]
    assert names[0] == "urdf_loads" and "home_out_of_view" in names
    # quick: one placement per product, SB and FB
    assert [n for n in names if n.startswith("pick_")] == [
        "pick_SB_x=-0.10,y=-0.10,z=+0.00", "pick_FB_x=-0.10,y=-0.10,z=+0.00"]
    for view in ("camera", "overview"):
        assert report["views"][view].startswith("data:image/png;base64,")
    for shown in (str(server.tmp_dir), "/tmp/", "pybullet_data", "site-packages"):
        assert shown not in response.text


def test_a_second_request_is_answered_from_the_cache(first, server):
    with server.client() as c:
        started = time.monotonic()
        again = c.get("/api/robots/panda/validation", params={"quick": "true"})
        seconds = time.monotonic() - started
    assert again.status_code == 200
    assert again.json()["validation"] == first["response"].json()["validation"]
    assert seconds < 1.0, seconds


def test_an_unknown_robot_is_a_404(server):
    with server.client() as c:
        missing = c.get("/api/robots/no_such_robot/validation")
    assert missing.status_code == 404
    assert "panda" in missing.json()["detail"]  # it lists the robots there are


def test_a_dry_run_process_that_dies_is_a_422_not_a_500(monkeypatch):
    import app.api.dry_runs as robots

    monkeypatch.setattr(robots, "DRY_RUN_CODE", "import os; os._exit(3)")  # dies, says nothing
    with pytest.raises(BadInput) as caught:
        asyncio.run(dry_run_elsewhere(load_template("panda"), None, timeout_s=30))
    assert caught.value.reason == "dry_run_crashed" and "exit code 3" in str(caught.value)


def test_the_dry_run_child_has_no_environment_and_no_network(monkeypatch):
    import app.api.dry_runs as robots

    monkeypatch.setenv("PLANTED_SECRET", "sk-planted")
    probe = ("import os, json, socket\n"
             "s = socket.socket(); s.settimeout(1)\n"
             "reach = s.connect_ex(('127.0.0.1', 9))\n"
             "print(json.dumps(['report', {'env': dict(os.environ), 'cwd': os.listdir('.'), "
             "'reach': reach}]))")
    monkeypatch.setattr(robots, "DRY_RUN_CODE", probe)
    seen = asyncio.run(dry_run_elsewhere(load_template("panda"), None, timeout_s=30))
    assert "PLANTED_SECRET" not in seen["env"] and "ACTFLEX_DATABASE_URL" not in seen["env"]
    assert seen["cwd"] == []  # an empty working directory
    if robots.no_network_prefix():  # the machine can make a network namespace
        # not even this machine's own loopback (with a network: ECONNREFUSED, port 9 is shut)
        assert seen["reach"] == errno.ENETUNREACH
