"""`actflex bench onboard`: three arms of example-robot-data 6.0.0 that the project had not
onboarded (issue 33), each from the package as shipped (its URDF never edited), taken through
the service as a user would, and measured as the issue's closing section asks.

For each arm, the templates of docs/examples/robots/onboard/<arm>/ are the tries a user made,
in order (try1.yaml, try2.yaml, ...): each but the last is dry-run (`POST /api/robots?dry_run=
true`) and its failed checks and advice are quoted; the last is uploaded (201). Then every
product the robot is offered is run as a job at every corner of the envelope it proved (`POST
/api/jobs`, symbolic modules, two workers), one job outside the envelope must get a 422, and
the built-in templates' quick dry runs must still pass. The figures go to the terminal and to
`--out` (onboard.json and summary.md).
"""

from __future__ import annotations

import io
import json
import tempfile
import time
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx

from app.bench.serve import start_api
from app.sim.cad import render_exploded
from app.sim.products import PRODUCTS

ROOT = Path(__file__).resolve().parents[2]
TRIES = ROOT / "docs" / "examples" / "robots" / "onboard"
# Each arm's folder under example-robot-data/robots/, the package its template names.
ARMS = {"ur3": "ur_description", "panda_erd": "panda_description",
        "ur10_erd": "ur_description", "talos_arm": "talos_data",
        "so100": "so_arm_description", "tiago_arm": "tiago_description",
        "panda_derived": "panda_description",  # panda_erd with the tool frame derived
        "panda_hand_erd": "panda_description",  # its own hand as parallel jaws
        "ur3_adjust": "ur_description",  # ur3's first try, the dry run taking its advice
        "tiago_floor": "tiago_description",  # the TIAGo on the floor, everything derived
        "pr2_floor": "pr2_description",  # the PR2 on the floor, its left arm tucked
        "tiago_pro": "tiago_pro_description"}  # the TIAGo Pro on the floor, a first try
# The arms new to the project the bench runs by default (the UR3, and the SO-100 in a cell of
# its own); the Panda and the UR10 (modelled here before), the Talos arm and the TIAGo arm (not
# accepted) with --arms.
DEFAULT_ARMS = ["ur3", "so100"]
BUILT_IN = ("panda", "kuka_iiwa", "ur10", "xarm6", "uarm_swift_pro")


def default_share() -> Path | None:
    """The installed example-robot-data wheel's cmeel.prefix/share folder, if there is one."""
    import importlib.util

    spec = importlib.util.find_spec("cmeel")
    if spec is None or not spec.submodule_search_locations:
        return None
    share = Path(list(spec.submodule_search_locations)[0]).parent / "cmeel.prefix" / "share"
    return share if (share / "example-robot-data").is_dir() else None


def package_zip(share: Path, folder: str,
                edit: Callable[[str, bytes], bytes] | None = None) -> bytes:
    """example-robot-data/package.xml and robots/<folder>/ as a zip, the files as shipped or
    as `edit` (archive name, bytes) rewrites them."""
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
        erd = share / "example-robot-data"
        zf.write(erd / "package.xml", "example-robot-data/package.xml")
        for path in sorted((erd / "robots" / folder).rglob("*")):
            if path.is_file():
                name = path.relative_to(share).as_posix()
                data = path.read_bytes()
                zf.writestr(name, edit(name, data) if edit is not None else data)
    return out.getvalue()


def tries_of(arm: str) -> list[Path]:
    """The arm's templates, first try first."""
    return sorted((TRIES / arm).glob("try*.yaml"), key=lambda p: int(p.stem[3:]))


def _advice(report: dict) -> list[str]:
    return [a["suggestion"] for a in report.get("advice", [])]


def onboard(client: httpx.Client, arm: str, share: Path) -> dict[str, Any]:
    """Every try of one arm through the API: what each dry run said, and the upload."""
    package = package_zip(share, ARMS[arm])
    tries = []
    files = tries_of(arm)
    for k, path in enumerate(files, start=1):
        last = k == len(files)
        started = time.monotonic()
        answer = client.post("/api/robots", params={} if last else {"dry_run": "true"},
                             timeout=900, files={
                                 "template": (path.name, path.read_bytes(), "text/yaml"),
                                 "package": (f"{arm}.zip", package, "application/zip")})
        body = answer.json()
        report = body.get("validation") or {}
        tries.append({"try": k, "template": path.relative_to(ROOT).as_posix(),
                      "status": answer.status_code, "ok": report.get("ok"),
                      "seconds": round(time.monotonic() - started, 1),
                      "failed": [c["name"] for c in report.get("checks", []) if not c["ok"]],
                      "notes": [c["suggestion"] for c in report.get("checks", [])
                                if c["ok"] and c.get("suggestion")],
                      "advice": _advice(report) if report else [body.get("detail")],
                      "derived": {k2: (report.get("derived") or {}).get(k2)
                                  for k2 in ("home_suggested", "envelope", "products")},
                      "cell": {k2: ((report.get("derived") or {}).get("resolved") or {})
                               .get(k2) for k2 in ("product_origin", "deposit")},
                      "workspace": {k2: ((report.get("derived") or {}).get("workspace") or {})
                                    .get(k2) for k2 in ("height_band", "radius_band")}})
    accepted = next((t["try"] for t in tries if t["status"] == 201), None)
    return {"arm": arm, "package": ARMS[arm], "tries": tries, "accepted_on_try": accepted}


def run_jobs(client: httpx.Client, arm: str, timeout_s: float) -> dict[str, Any]:
    """Every product the stored robot proved, as a job at every corner of its envelope; and a
    job just outside it, which must be refused."""
    from app.sim.robot import Envelope

    template = client.get(f"/api/robots/{arm}").json()
    envelope = Envelope(**template["envelope"])
    jobs = []
    for product in template["products"]:
        cad = render_exploded(PRODUCTS[product])
        for corner in envelope.corners():
            answer = client.post("/api/jobs", data={
                "task": PRODUCTS[product].task, "robot": arm, "scene": product,
                "placement": json.dumps(corner)},
                files={"cad_image": (f"{product}.png", cad, "image/png")})
            jobs.append({"product": product, "placement": corner,
                         "status": answer.status_code,
                         "id": answer.json().get("id") if answer.status_code == 202 else None})
    deadline = time.monotonic() + timeout_s
    for job in jobs:
        while job["id"] and time.monotonic() < deadline:
            state = client.get(f"/api/jobs/{job['id']}").json()
            if state["status"] in ("succeeded", "failed", "cancelled"):
                job.update(outcome=state["status"], reason=state.get("reason"),
                           score=(state.get("result") or {}).get("metrics", {}).get("all"))
                break
            time.sleep(1.0)
        job.setdefault("outcome", "timeout" if job["id"] else "refused")
    outside = {**envelope.corners()[-1]}
    outside["z"] = round(envelope.z[1] + 0.05, 3)
    refused = client.post("/api/jobs", data={
        "task": "Disassemble the battery pack", "robot": arm, "scene": template["products"][0],
        "placement": json.dumps(outside)},
        files={"cad_image": ("p.png", render_exploded(PRODUCTS[template["products"][0]]),
                             "image/png")})
    return {"jobs": jobs, "succeeded": sum(j["outcome"] == "succeeded" for j in jobs),
            "outside": {"placement": outside, "status": refused.status_code,
                        "detail": refused.json().get("detail")}}


def old_templates(client: httpx.Client) -> list[dict[str, Any]]:
    """Each built-in template: listed, read, and its quick dry run."""
    listed = {r["name"] for r in client.get("/api/robots").json()}
    rows = []
    for name in BUILT_IN:
        started = time.monotonic()
        answer = client.get(f"/api/robots/{name}/validation", params={"quick": "true"},
                            timeout=600)
        report = answer.json().get("validation") or {}
        rows.append({"robot": name, "listed": name in listed, "status": answer.status_code,
                     "ok": report.get("ok"), "seconds": round(time.monotonic() - started, 1),
                     "failed": [c["name"] for c in report.get("checks", []) if not c["ok"]]})
    return rows


def run_onboard_bench(share: Path, arms: list[str], out: Path, *, jobs: bool = True,
                      timeout_s: float = 3600.0) -> dict[str, Any]:
    """The whole measurement (see the module's doc); written to `out`."""
    result: dict[str, Any] = {"arms": [], "old_templates": []}
    with tempfile.TemporaryDirectory(prefix="actflex-onboard-") as tmp:
        proc, url = start_api({"ACTFLEX_DATABASE_URL": f"sqlite:///{Path(tmp) / 'o.db'}",
                               "ACTFLEX_ROBOT_DIR": tmp, "ACTFLEX_ROBOT_DRY_RUN_TIMEOUT_S": "900"},
                              workers=2)
        try:
            with httpx.Client(base_url=url, timeout=60) as client:
                for arm in arms:
                    row = onboard(client, arm, share)
                    if jobs and row["accepted_on_try"]:
                        row.update(run_jobs(client, arm, timeout_s))
                    result["arms"].append(row)
                result["old_templates"] = old_templates(client)
        finally:
            proc.terminate()
            proc.wait(30)
    out.mkdir(parents=True, exist_ok=True)
    (out / "onboard.json").write_text(json.dumps(result, indent=1) + "\n")
    (out / "summary.md").write_text("\n".join(summarise(result)) + "\n")
    return result


def summarise(result: dict[str, Any]) -> list[str]:
    """The figures as markdown: tries, advice quoted, jobs, old templates."""
    lines = ["| arm | package | tries to acceptance | jobs at the envelope's corners "
             "| outside the envelope |", "|---|---|---|---|---|"]
    for row in result["arms"]:
        jobs = (f"{row['succeeded']} of {len(row['jobs'])} succeeded "
                f"({', '.join(sorted({j['product'] for j in row['jobs']}))})"
                if "jobs" in row else "not run")
        outside = row.get("outside", {}).get("status", "-")
        lines.append(f"| {row['arm']} | {row['package']} | {row['accepted_on_try'] or 'no'} "
                     f"| {jobs} | {outside} |")
    for row in result["arms"]:
        lines += ["", f"**{row['arm']}**", ""]
        for t in row["tries"]:
            verdict = ("accepted" if t["status"] == 201 else
                       "failed: " + ", ".join(t["failed"] or ["-"]))
            lines.append(f"- try {t['try']} (`{t['template']}`): {t['status']}, {verdict} "
                         f"({t['seconds']} s)")
            for advice in t["advice"]:
                lines.append(f"  - advice: \"{advice}\"")
            for note in t["notes"]:
                lines.append(f"  - note: \"{note}\"")
            cell = t.get("cell") or {}
            if cell.get("product_origin"):
                lines.append(f"  - its cell: product_origin {cell['product_origin']} (world "
                             f"frame), deposit {cell['deposit']} (base frame)")
        failed = [j for j in row.get("jobs", []) if j["outcome"] != "succeeded"]
        for j in failed:
            lines.append(f"- job {j['product']} at {j['placement']}: {j['outcome']} "
                         f"({j.get('reason')})")
        if "outside" in row:
            lines.append(f"- outside the envelope, {row['outside']['placement']}: "
                         f"{row['outside']['status']}: \"{row['outside']['detail']}\"")
    lines += ["", "| built-in template | listed | quick dry run |", "|---|---|---|"]
    for row in result["old_templates"]:
        lines.append(f"| {row['robot']} | {row['listed']} | "
                     f"{'passes' if row['ok'] else 'fails: ' + ', '.join(row['failed'])} "
                     f"({row['seconds']} s) |")
    return lines

