"""The container files: no container runtime runs here, so their properties are read from the
files, and both health checks are run as commands against a real server and a real worker."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
DOCKERFILE = (ROOT / "Dockerfile").read_text()
COMPOSE = yaml.safe_load((ROOT / "compose.yaml").read_text())


def _instructions() -> list[tuple[str, str]]:
    """(INSTRUCTION, arguments) per Dockerfile instruction, continuation lines joined."""
    joined = re.sub(r"\\\n", " ", DOCKERFILE)
    return [(line.split(None, 1)[0].upper(), line.split(None, 1)[1] if " " in line else "")
            for line in joined.splitlines() if line.strip() and not line.startswith("#")]


def _stages() -> list[list[tuple[str, str]]]:
    stages: list[list[tuple[str, str]]] = []
    for op, args in _instructions():
        if op == "FROM":
            stages.append([])
        stages[-1].append((op, args))
    return stages


def test_the_image_is_built_in_stages_and_runs_unprivileged_with_ocr():
    build, run = _stages()
    assert build[0][1].endswith("AS build")
    ops = [op for op, _ in build]
    deps = next(i for i, (op, a) in enumerate(build) if op == "RUN" and "deps.txt" in a)
    code = next(i for i, (op, a) in enumerate(build) if op == "COPY" and a.startswith("app "))
    assert deps < code and ops[deps - 1] == "COPY"  # only the dependency files before it
    assert "pyproject.toml requirements.lock" in build[deps - 1][1]
    assert any(op == "COPY" and a.startswith("--from=build") for op, a in run)
    assert not any("pip install" in a for _, a in run)  # no build tools in the run stage
    assert any(op == "RUN" and "tesseract-ocr" in a and "apt-get install" in a for op, a in run)
    user = [a for op, a in run if op == "USER"]
    assert user and user[-1] not in ("root", "0")
    assert any(op == "HEALTHCHECK" for op, _ in run)


def test_compose_restarts_and_checks_both_services_and_has_no_default_password():
    services = COMPOSE["services"]
    for name in ("api", "worker"):
        assert services[name]["restart"] in ("unless-stopped", "always", "on-failure")
        assert services[name]["healthcheck"]["test"][0] == "CMD"
    text = (ROOT / "compose.yaml").read_text()
    assert "ACTFLEX_DB_PASSWORD:-" not in text and "${ACTFLEX_DB_PASSWORD:?" in text


def _run(command: list[str], env: dict[str, str]) -> int:
    assert command[0] == "CMD"
    return subprocess.run([sys.executable if c == "python" else c for c in command[1:]],
                          cwd=ROOT, env=env, timeout=60, capture_output=True).returncode


def test_the_api_health_check_passes_on_a_serving_api(server_factory):
    server = server_factory(ACTFLEX_WORKERS="0")
    check = json.loads(re.search(r"HEALTHCHECK .*?CMD (\[.*\])", DOCKERFILE.replace("\\\n", " "))
                       .group(1))
    port = server.url.rsplit(":", 1)[1]
    command = ["CMD", *[c.replace("127.0.0.1:8000", f"127.0.0.1:{port}") for c in check]]
    assert command == ["CMD", *[c.replace("127.0.0.1:8000", f"127.0.0.1:{port}") for c in
                                COMPOSE["services"]["api"]["healthcheck"]["test"][1:]]]
    assert _run(command, dict(os.environ)) == 0
    server.stop()
    assert _run(command, dict(os.environ)) != 0


def test_the_worker_health_check_follows_its_heartbeat(tmp_path):
    env = {**os.environ, "ACTFLEX_DATABASE_URL": f"sqlite:///{tmp_path / 'store.db'}",
           "ACTFLEX_HEARTBEAT_SECONDS": "0.5"}
    check = COMPOSE["services"]["worker"]["healthcheck"]["test"]
    subprocess.run([sys.executable, "-m", "app.cli", "db", "upgrade"], cwd=ROOT, env=env,
                   check=True, capture_output=True, timeout=60)
    assert _run(check, env) != 0  # no worker yet
    worker = subprocess.Popen([sys.executable, "-m", "app.cli", "worker"], cwd=ROOT, env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 30
        while _run(check, env) != 0:
            assert time.monotonic() < deadline, "the worker never looked healthy"
            time.sleep(0.5)
    finally:
        worker.terminate()
        worker.wait(20)
