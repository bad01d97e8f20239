"""`actflex bench example-arms`: the example-robot-data arms of docs/examples/robots/, each
zipped as a description package and dry-run through `POST /api/robots?dry_run=true` on a fresh
service, as a user would after `pip install example-robot-data==6.0.0`.

`--share` is the wheel's `cmeel.prefix/share` folder. The Jaco gets the cup mount its template
describes (a fixed joint turning the end effector's x axis into the cup's z).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

from app.bench.onboard_arms import package_zip
from app.bench.serve import start_api

ROOT = Path(__file__).resolve().parents[2]
ARMS = {"ur5": "ur_description", "xarm7": "xarm_description", "jaco": "kinova_description"}
JACO_URDF = "example-robot-data/robots/kinova_description/robots/kinova.urdf"
CUP_MOUNT = ('<joint name="cup_mount_joint" type="fixed"><origin rpy="0 1.5708 0" xyz="0 0 0"/>'
             '<parent link="j2s6s200_end_effector"/><child link="cup_mount"/></joint>'
             '<link name="cup_mount"/>')


def _mount_the_cup(name: str, data: bytes) -> bytes:
    """The Jaco's URDF with a cup mount added at its end effector; every other file as is."""
    return data.replace(b"</robot>", CUP_MOUNT.encode() + b"</robot>") if name == JACO_URDF \
        else data


def run_example_arms(share: Path, arms: list[str]) -> list[dict[str, Any]]:
    """Each arm's dry run: HTTP status, whether every check passed, the failed checks, seconds."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="actflex-arms-") as tmp:
        proc, url = start_api({"ACTFLEX_DATABASE_URL": f"sqlite:///{Path(tmp) / 'a.db'}",
                               "ACTFLEX_ROBOT_DIR": tmp})
        try:
            for arm in arms:
                template = (ROOT / "docs" / "examples" / "robots" / f"{arm}.yaml").read_bytes()
                started = time.monotonic()
                answer = httpx.post(f"{url}/api/robots", params={"dry_run": "true"},
                                    timeout=600, files={
                                        "template": (f"{arm}.yaml", template, "text/yaml"),
                                        "package": (f"{arm}.zip", package_zip(
                                            share, ARMS[arm], _mount_the_cup),
                                            "application/zip")})
                report = answer.json().get("validation") or {}
                rows.append({"arm": arm, "status": answer.status_code,
                             "ok": report.get("ok"), "seconds": round(
                                 time.monotonic() - started, 1),
                             "failed": [c["name"] for c in report.get("checks", [])
                                        if not c["ok"]] or answer.json().get("detail")})
        finally:
            proc.terminate()
            proc.wait(30)
    return rows
