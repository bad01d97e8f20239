"""The wheel stands alone: built from the checkout, installed (not editable) into a new venv
and started from an empty folder, it serves the monitor and the five robots."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import time
import tomllib
import zipfile
from pathlib import Path

import httpx
import pytest
from conftest import free_ports

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = {"panda", "kuka_iiwa", "ur10", "xarm6", "uarm_swift_pro"}


def _checkout_copy(dest: Path) -> Path:
    """The tracked files as they are in the working tree (no build leftovers)."""
    files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others",
                            "--exclude-standard"], cwd=ROOT, capture_output=True,
                           check=True).stdout.decode().split("\0")
    for name in filter(None, files):
        if (ROOT / name).is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, dest / name)
    return dest


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    source = _checkout_copy(tmp_path_factory.mktemp("source"))
    dist = tmp_path_factory.mktemp("dist")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps",
                    "--no-build-isolation", "-w", str(dist), str(source)], check=True)
    (built,) = dist.glob("actflex-*.whl")
    return built


def test_the_wheel_carries_the_monitor_and_the_robots(wheel: Path):
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "app/_data/static/index.html" in names
    assert {f"app/_data/robot_templates/{r}.yaml" for r in ROBOTS} <= names
    assert "app/pipeline/prompts/goal.md" in names
    assert "app/llm/symbolic/drawing/segmenter.onnx" in names  # the decoder's network
    assert not any(n.startswith(("tests/", "static/", "robot_templates/")) for n in names)


def test_an_installed_wheel_serves_from_an_empty_folder(wheel: Path, tmp_path: Path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    # The dependencies come from this venv (no download); the project itself only from the
    # wheel: a plain path in a .pth file adds a folder without running its editable finder.
    site = next((venv / "lib").glob("python*/site-packages"))
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    python = venv / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", "--no-deps", str(wheel)],
                   check=True, env={**os.environ, "PYTHONPATH": ""})
    empty = tmp_path / "elsewhere"
    empty.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith("ACTFLEX_")}
    port, viser_port = free_ports(2)
    env.update(PYTHONPATH="", ACTFLEX_DATABASE_URL=f"sqlite:///{tmp_path / 'store.db'}",
               ACTFLEX_VISER_PORT=str(viser_port))
    where = subprocess.run([str(python), "-c", "import app; print(app.__file__)"], cwd=empty,
                           env=env, capture_output=True, text=True, check=True).stdout
    assert where.startswith(str(site)), where
    version = subprocess.run([str(venv / "bin" / "actflex"), "--version"], cwd=empty, env=env,
                             capture_output=True, text=True, check=True).stdout.split()[-1]
    assert version == tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    server = subprocess.Popen([str(venv / "bin" / "actflex"), "serve", "--port", str(port),
                               "--workers", "1"], cwd=empty, env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        url = f"http://127.0.0.1:{port}"
        _wait_for(f"{url}/api/health", server)
        page = httpx.get(f"{url}/", timeout=10)
        assert page.status_code == 200 and "ACT-FLEX" in page.text
        robots = httpx.get(f"{url}/api/robots", timeout=30).json()
        assert ROBOTS <= {r["name"] for r in robots}
    finally:
        server.terminate()
        server.wait(timeout=30)


def _wait_for(url: str, server: subprocess.Popen, timeout: float = 60) -> None:
    """Until `url` answers 200; fails with the server's log if it exits first."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if server.poll() is not None:
            pytest.fail(f"actflex serve exited: {server.stderr.read().decode()[-2000:]}")
        try:
            if httpx.get(url, timeout=2).status_code == 200:
                return
        except httpx.TransportError:
            pass
        time.sleep(0.2)
    pytest.fail(f"{url} did not answer in {timeout:.0f} s")
