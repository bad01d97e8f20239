"""Robots over HTTP: list and read templates, upload a sixth robot nobody wrote code for, and
run an SB job on it through the real server and worker."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from support import wait_for_job

ROOT = Path(__file__).resolve().parents[2]

# The KUKA iiwa moved 5 cm and turned 0.4 rad on the table; the marker offset is in its base
# frame, chosen so the marker stays where the camera sees it.
MOUNTED_IIWA = {
    "name": "iiwa_mounted", "urdf": "kuka_iiwa/model.urdf",
    "base_pose": {"xyz": [0.05, 0.05, 0.0], "rpy": [0.0, 0.0, 0.4]},
    "arm_joints": [0, 1, 2, 3, 4, 5, 6], "tool_link": 6, "tool_offset": 0.05,
    "marker_to_base": [-0.7455, -0.6077, 0.05],
    "home": [-1.971, 0.5, 0.0, -1.6, 0.0, 1.0, 0.0],
    "max_velocity": [1.71, 1.71, 1.75, 2.27, 2.44, 3.14, 3.14],
    "max_acceleration": [10.0, 10.0, 10.0, 10.0, 15.0, 15.0, 15.0],
    "speed_scale": 0.5, "primitives": ["pick_and_place", "drag"], "reach": 0.8,
    "card": "A KUKA iiwa mounted 5 cm off the origin, turned 0.4 rad, with a 5 cm vacuum cup.",
}


@pytest.fixture(scope="module")
def server(server_factory, tmp_path_factory):
    robot_dir = tmp_path_factory.mktemp("robots")
    # Quick dry runs: the full one (every corner) is tested in tests/sim/test_robots.py.
    return server_factory(ACTFLEX_WORKERS="1", ACTFLEX_ROBOT_DIR=str(robot_dir),
                          ACTFLEX_ROBOT_DRY_RUN="quick")


def upload(client, template: dict | str, urdf: bytes | None = None):
    body = template if isinstance(template, str) else json.dumps(template)
    files = {"template": ("robot.json", body.encode(), "application/json")}
    if urdf is not None:
        files["urdf"] = ("robot.urdf", urdf, "application/xml")
    return client.post("/api/robots", files=files, timeout=300)  # a dry run takes a while


def test_robots_are_listed_and_read(server):
    with server.client() as c:
        names = [r["name"] for r in c.get("/api/robots").json()]
        assert {"panda", "kuka_iiwa", "ur10", "xarm6"} <= set(names)
        ur10 = c.get("/api/robots/ur10").json()
        assert ur10["marker_to_base"] == [-0.4, -0.9, 0.02] and ur10["urdf"] == "ur10.urdf"
        assert c.get("/api/robots/nope").status_code == 404


def test_bad_uploads_get_422_with_the_reason(server):
    with server.client() as c:
        assert upload(c, "name: [unclosed").status_code == 422
        wrong_tool = upload(c, {**MOUNTED_IIWA, "name": "bad_tool", "tool_link": 12})
        assert wrong_tool.status_code == 422 and "tool_link 12" in wrong_tool.json()["detail"]
        far = upload(c, {**MOUNTED_IIWA, "name": "far",
                         "base_pose": {"xyz": [0.0, -1.5, 0.0], "rpy": [0, 0, 0]}})
        assert far.status_code == 422 and "deposit" in far.json()["detail"]
        broken = upload(c, {**MOUNTED_IIWA, "name": "broken", "urdf": "x.urdf"}, b"<robot")
        assert broken.status_code == 422 and "does not load" in broken.json()["detail"]
        assert upload(c, {**MOUNTED_IIWA, "name": "panda"}).status_code == 409
        names = [r["name"] for r in c.get("/api/robots").json()]
        assert not {"bad_tool", "far", "broken"} & set(names)


def test_an_uploaded_template_names_only_a_urdf_of_the_library(server):
    """A path outside robot_templates/urdf/ and pybullet_data gets one 422, whether a file is
    there on the server or not: an upload cannot probe the server's files."""
    outside = ["/etc/hostname", "/nonexistent/robot.urdf", "../../../../../../etc/hostname",
               "../../../../../../nonexistent.urdf", "../robot_templates/urdf/ur10.urdf",
               "kuka_iiwa/no_such_model.urdf", str(ROOT / "robot_templates" / "urdf" / "ur10.urdf")]
    with server.client() as c:
        answers = {}
        for urdf in outside:
            r = upload(c, {**MOUNTED_IIWA, "name": "probe", "urdf": urdf})
            assert r.status_code == 422, (urdf, r.text)
            answers[urdf] = r.json()["detail"].replace(repr(urdf), "URDF")
        assert len(set(answers.values())) == 1, answers
        assert "robot library" in answers[outside[0]]
        assert "probe" not in [x["name"] for x in c.get("/api/robots").json()]


def test_an_uploaded_urdf_may_not_refer_to_server_files(server):
    urdf = (b'<robot name="r"><link name="base"><visual><geometry>'
            b'<mesh filename="/etc/hostname"/></geometry></visual></link></robot>')
    with server.client() as c:
        r = upload(c, {**MOUNTED_IIWA, "name": "mesh_probe"}, urdf)
        assert r.status_code == 422 and "relative path" in r.json()["detail"], r.text


def test_answers_show_no_server_paths(server):
    """Validation reports and messages name the URDF as the uploader knows it."""
    with server.client() as c:
        broken = upload(c, {**MOUNTED_IIWA, "name": "broken_again"}, b"<robot")
        assert broken.status_code == 422 and "broken_again.urdf" in broken.json()["detail"]
        for shown in (str(ROOT), str(server.tmp_dir), "/tmp/"):
            assert shown not in broken.text
        copy = upload(c, {**MOUNTED_IIWA, "name": "iiwa_report"})
        assert copy.status_code == 201, copy.text
        assert copy.json()["stored"] is True and copy.json()["validation"]["ok"] is True
        assert copy.json()["template"]["urdf"] == "kuka_iiwa/model.urdf"
        for shown in (str(ROOT), "/tmp/", "pybullet_data"):
            assert shown not in copy.text


def test_an_uploaded_urdf_is_stored_with_its_template(server):
    ur10 = yaml.safe_load((ROOT / "robot_templates" / "ur10.yaml").read_text())
    urdf = (ROOT / "robot_templates" / "urdf" / "ur10.urdf").read_bytes()
    with server.client() as c:
        r = upload(c, {**ur10, "name": "ur10_copy", "urdf": "anything.urdf"}, urdf)
        assert r.status_code == 201, r.text
        assert r.json()["stored"] is True and r.json()["validation"]["ok"] is True
        assert c.get("/api/robots/ur10_copy").json()["urdf"] == "ur10_copy.urdf"


def test_a_sixth_robot_uploaded_through_the_api_runs_an_sb_job(server):
    with server.client() as c:
        r = upload(c, MOUNTED_IIWA)
        assert r.status_code == 201, r.text
        assert "iiwa_mounted" in [x["name"] for x in c.get("/api/robots").json()]
        cad = c.get("/api/scenes/SB/cad").content
        job = c.post("/api/jobs", data={"task": "Disassemble the battery pack",
                                        "robot": "iiwa_mounted", "scene": "SB"},
                     files={"cad_image": ("sb.png", cad, "image/png")})
        assert job.status_code == 202, job.text
        done = wait_for_job(c, job.json()["id"])
        assert done["status"] == "succeeded", (done["reason"], done["error"])
        assert done["result"]["metrics"]["all"] >= 0.9
        assert all(s["outcome"]["max_penetration_mm"] < 5.0 for s in done["steps"])


def run_in_process(tmp_path: Path, robot: str, scene: str, placement: dict,
                   policy: str = "fail") -> tuple[str, dict, list]:
    """Queue, claim and run one job in this process (symbolic modules); status, result, steps."""
    import threading

    from app.config import Settings
    from app.jobs.runner import run_job
    from app.llm.registry import build_registry
    from app.sim.cad import render_exploded
    from app.sim.products import get_product
    from app.store import queries as q
    from app.store.db import open_database

    settings = Settings(database_url=f"sqlite:///{tmp_path}/{robot}_{policy}.db",
                        step_failure_policy=policy, workers=0)
    db = open_database(settings.database_url)
    modules = ("goal", "entity", "matching", "perception", "action")
    product = get_product(scene)
    job = q.create_job(db, cad_bytes=render_exploded(product), media_type="image/png",
                       task=product.task, robot=robot, scene=scene, placement=placement,
                       models={m: "symbolic" for m in modules})
    claimed = q.claim_job(db, "test", 60, 2)
    status = run_job(db, settings, build_registry(settings), claimed, "test", threading.Event())
    return status, q.get_job(db, job.id).result or {}, q.job_steps(db, job.id)


# Each robot once through the whole loop (the Panda has tests/jobs/test_jobs_e2e.py); the other
# placements of the list run at the cell level in tests/sim/test_robots.py.
@pytest.mark.parametrize("robot, scene, placement", [
    ("kuka_iiwa", "SB", {"x": -0.1, "y": 0.0, "z": 0.2}),
    ("ur10", "SB", {"x": 0.1, "y": -0.1, "z": 0.1}),
    ("xarm6", "SB", {"x": 0.0, "y": 0.0, "z": 0.0}),
    ("uarm_swift_pro", "DEVICE", {"x": 0.05, "y": -0.03, "z": 0.0}),
])
def test_each_robot_runs_a_whole_job(tmp_path, robot, scene, placement):
    status, result, steps = run_in_process(tmp_path, robot, scene, placement)
    assert status == "succeeded", [(s.status, s.reason, s.error) for s in steps]
    assert result["metrics"]["all"] >= 0.9
    assert all(s.outcome["max_penetration_mm"] < 5.0 for s in steps)


def test_a_failed_motion_fails_the_job_or_goes_on_as_the_policy_says(tmp_path):
    """The uArm asked to take SB apart 12 cm beyond its workspace."""
    beyond = {"x": 0.12}
    status, _, steps = run_in_process(tmp_path, "uarm_swift_pro", "SB", beyond, "fail")
    assert status == "failed" and steps[0].status == "failed"
    assert steps[0].reason in ("unreachable", "no_path") and steps[0].outcome["message"]
    assert steps[1].status == "not_run"  # an ended job keeps no pending step (bde2db2)
    status, _, steps = run_in_process(tmp_path, "uarm_swift_pro", "SB", beyond, "continue")
    assert status == "succeeded"
    assert [s.status for s in steps] == ["failed", "failed"]
    assert all(s.reason in ("unreachable", "no_path") for s in steps)


def test_a_job_outside_the_envelope_its_robot_proved_is_refused(server):
    """An upload is stored with the envelope and products its dry run picked at; a job
    outside them gets a 422 that says so, one inside is queued."""
    narrow = {**MOUNTED_IIWA, "name": "iiwa_narrow", "products": ["SB"],
              "envelope": {"x": [-0.05, 0.05], "y": [-0.05, 0.0], "z": [0.0, 0.03]}}
    with server.client() as c:
        r = upload(c, narrow)
        assert r.status_code == 201, r.text
        assert r.json()["template"]["envelope"]["z"] == [0.0, 0.03]
        listed = {x["name"]: x for x in c.get("/api/robots").json()}
        assert listed["iiwa_narrow"]["products"] == ["SB"]
        assert listed["panda"]["envelope"] is None  # a built-in template is held to none
        cad = c.get("/api/scenes/SB/cad").content

        def submit(scene: str, placement: dict, **insist: str) -> object:
            return c.post("/api/jobs", data={"task": "Disassemble the battery pack",
                                             "robot": "iiwa_narrow", "scene": scene,
                                             "placement": json.dumps(placement), **insist},
                          files={"cad_image": ("sb.png", cad, "image/png")})

        high = submit("SB", {"x": 0.0, "y": 0.0, "z": 0.1})
        assert high.status_code == 422, high.text
        detail = high.json()["detail"]
        assert "outside the envelope robot 'iiwa_narrow' proved" in detail
        assert "z = 0.1 is outside 0..0.03" in detail and "world frame" in detail
        other = submit("FB", {"x": 0.0, "y": 0.0, "z": 0.0})
        assert other.status_code == 422 and "not on FB" in other.json()["detail"]
        inside = submit("SB", {"x": 0.05, "y": -0.05, "z": 0.03})
        assert inside.status_code == 202, inside.text
        c.post(f"/api/jobs/{inside.json()['id']}/cancel")
        # A request that insists is queued, and the job carries a warning saying what and
        # where; a product the robot never proved stays refused, insisting or not.
        insisted = submit("SB", {"x": 0.0, "y": 0.0, "z": 0.1}, outside_envelope="accept")
        assert insisted.status_code == 202, insisted.text
        job_id = insisted.json()["id"]
        c.post(f"/api/jobs/{job_id}/cancel")
        [warning] = c.get(f"/api/jobs/{job_id}").json()["warnings"]
        assert "outside the envelope robot 'iiwa_narrow' proved" in warning
        assert "z = 0.1 is outside 0..0.03" in warning and "z 0..0.03, yaw 0..0" in warning
        assert "outside_envelope=accept" in warning and "world frame" in warning
        assert c.get(f"/api/jobs/{inside.json()['id']}").json()["warnings"] is None
        assert submit("FB", {}, outside_envelope="accept").status_code == 422
        assert submit("SB", {"z": 0.1}, outside_envelope="maybe").status_code == 422


def test_an_upload_that_lets_the_dry_run_adjust_is_stored_as_it_passed(server):
    """The UR10 standing 0.75 m from the product: its first dry run advises a checked move of
    the base and a deposit it reaches; with `adjust` the dry run takes that advice, passes,
    and the template stored is the one that passed, with what changed in the report."""
    ur10 = yaml.safe_load((ROOT / "robot_templates" / "ur10.yaml").read_text())
    urdf = (ROOT / "robot_templates" / "urdf" / "ur10.urdf").read_bytes()
    far = {**ur10, "name": "ur10_far", "urdf": "ur10_far.urdf",
           "base_pose": {"xyz": [0.0, 0.75, 0.0], "rpy": [0.0, 0.0, 0.0]}}
    with server.client() as c:
        refused = upload(c, far, urdf)
        assert refused.status_code == 422 and "move the base" in refused.json()["detail"]
        r = upload(c, {**far, "adjust": ["base_pose", "deposit"]}, urdf)
        assert r.status_code == 201, r.text
        report = r.json()["validation"]
        [adjusted] = [c for c in report["checks"] if c["name"] == "adjusted"]
        assert adjusted["ok"] and "move the base" in adjusted["detail"]
        fields = report["derived"]["adjusted"]["fields"]
        assert fields["deposit"] == "suggested" and fields["base_pose"]["xyz"][1] < 0.75
        stored = c.get("/api/robots/ur10_far").json()
        assert stored["base_pose"]["xyz"] == fields["base_pose"]["xyz"]
        assert stored["deposit"] == "suggested"
