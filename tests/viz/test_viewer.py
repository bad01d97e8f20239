"""The 3D view's parts without a browser: stored scene frames, kinematics, timeline, meshes."""

from __future__ import annotations

import io
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh
from support import wait_for_job

from app.config import Settings
from app.sim.cell import SimCell
from app.sim.products import SB
from app.sim.robot import BUILT_IN
from app.viz.cell import layout
from app.viz.kinematics import RobotModel
from app.viz.meshes import mesh_glb
from app.viz.timeline import Timeline
from app.viz.urls import robot_viewer_url, viewer_url
from app.viz.viewer import Viewer


@pytest.mark.parametrize("template", BUILT_IN.templates(), ids=lambda t: t.name)
def test_forward_kinematics_agrees_with_the_simulated_arm(template):
    model = RobotModel(template)
    cell = SimCell(SB, template, {})
    try:
        rng = np.random.default_rng(0)
        for _ in range(3):
            q = rng.uniform(cell.arm.lower, cell.arm.upper)
            cell.arm.set(q)
            assert np.allclose(model.tool_point(q.tolist()), cell.arm.tool_point(), atol=1e-6)
            poses = model.link_poses(q.tolist())
            pos, _ = cell.arm.link_pose(template.tool_link)
            assert np.allclose(poses[template.tool_link][0], pos, atol=1e-6)
    finally:
        cell.close()
        model.close()


def _row(seq: int, t: float, step: int | None = 0) -> SimpleNamespace:
    return SimpleNamespace(seq=seq, step_index=step, sim_time=t,
                           data={"joints": [float(seq)], "parts": {}})


def test_the_timeline_clock_never_runs_backwards():
    tl = Timeline()
    tool = lambda joints: np.array([joints[0], 0.0, 0.0])  # noqa: E731
    assert tl.extend([_row(1, 0.0, None), _row(2, 0.1), _row(3, 0.2)], tool) == 3
    # A worker died after t=0.2 and the job resumed from its last step at t=0.1.
    assert tl.extend([_row(3, 0.2), _row(4, 0.1, 1), _row(5, 0.2, 1)], tool) == 2
    assert tl.times == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
    assert tl.index_at(0.25) == 2 and tl.index_at(99) == 4 and tl.last_seq == 5
    segments = tl.path_segments()
    assert set(segments) == {0, 1} and segments[0].shape == (2, 2, 3)


def test_robot_meshes_are_simplified_but_keep_their_colours():
    template = next(t for t in BUILT_IN.templates() if t.name == "panda")
    model = RobotModel(template)
    try:
        visual = next(v for v in model.visuals if v.mesh_file and "link6" in v.mesh_file)
    finally:
        model.close()
    original = trimesh.load(visual.mesh_file, force="mesh")
    glb = trimesh.load(io.BytesIO(mesh_glb(visual.mesh_file, visual.mesh_scale)),
                       file_type="glb", force="mesh")
    assert 0 < len(glb.faces) < 0.25 * len(original.faces)
    colors = np.unique(np.asarray(glb.visual.vertex_colors)[:, :3], axis=0)
    assert len(colors) >= 2  # the link's light shell and its dark parts stay apart
    lo, hi = original.bounds, glb.bounds
    assert np.allclose(lo, hi, atol=0.01)  # same shape and size, within a centimetre


def test_viewer_urls_carry_the_job_in_the_websocket_path():
    assert viewer_url("127.0.0.1", 8080) == "http://127.0.0.1:8080/"
    assert viewer_url("127.0.0.1", 8080, "abc") == (
        "http://127.0.0.1:8080/?websocket=ws://127.0.0.1:8080/job/abc")
    assert robot_viewer_url("127.0.0.1", 8080, "panda") == (
        "http://127.0.0.1:8080/?websocket=ws://127.0.0.1:8080/robot/panda")


def test_a_robot_without_a_job_is_shown_in_the_cell_of_its_dry_run():
    from app.sim.products import DEVICE

    viewer = Viewer(None, Settings(viser_port=0))  # not started: only its cell drawings
    assert {b.name for b in viewer.robot_layout("panda").parts} == {"case", "cell", "lid"}
    small = viewer.robot_layout("uarm_swift_pro")  # a small cell of its own: the device
    assert {b.name for b in small.parts} == {part.id for part in DEVICE.parts}
    assert viewer.robot_layout("panda") is viewer.robot_layout("panda")  # built once


def test_a_robot_tab_draws_the_tool_down_workspace_of_its_dry_run():
    import viser

    from app.sim.products import DEVICE
    from app.sim.workspace import tool_down_workspace
    from app.viz.draw import WORKSPACE_OPACITY, draw_workspace
    from app.viz.reach_shell import shell

    uarm = next(t for t in BUILT_IN.templates() if t.name == "uarm_swift_pro")  # base turned
    with SimCell(DEVICE, uarm, {}) as cell:
        workspace = tool_down_workspace(cell)
    drawn = shell(uarm, workspace)
    rows = workspace["profile"]
    assert drawn is not None and len(drawn.vertices) == 2 * len(rows) > 4
    # Back in the base frame the sail lies at each row's radii and height, towards the product.
    base = np.array([uarm.to_base(v) for v in drawn.vertices])
    assert np.allclose(np.hypot(base[:, 0], base[:, 1]),
                       [row[edge] for row in rows for edge in ("r_min", "r_max")], atol=1e-6)
    assert np.allclose(base[:, 2], [row["z"] for row in rows for _ in (0, 1)], atol=1e-6)
    assert np.allclose(np.degrees(np.arctan2(base[:, 1], base[:, 0])),
                       workspace["azimuth_deg"], atol=1e-6)
    arc = np.array([uarm.to_base(pt) for pt in drawn.arcs.reshape(-1, 3)])
    radii = {round(row[edge], 3) for row in rows for edge in ("r_min", "r_max")}
    assert {round(float(r), 3) for r in np.hypot(arc[:, 0], arc[:, 1])} <= radii
    # The viewer asks the API's newest reports; a robot with none gets nothing drawn.
    viewer = Viewer(None, Settings(viser_port=0), workspaces={uarm.name: workspace}.get)
    assert viewer.robot_workspace(uarm.name) is workspace
    assert viewer.robot_workspace("panda") is None
    server = viser.ViserServer(host="127.0.0.1", port=0)
    try:
        assert draw_workspace(server.scene, uarm, viewer.robot_workspace(uarm.name))
        nodes = server.scene._handle_from_node_name
        assert nodes["/job/workspace/sail"].opacity == pytest.approx(WORKSPACE_OPACITY)
        assert "tool-down workspace" in nodes["/job/workspace/label"].text
        assert not draw_workspace(server.scene, uarm, viewer.robot_workspace("panda"))
    finally:
        server.stop()


@pytest.fixture(scope="module")
def server(server_factory):
    return server_factory(ACTFLEX_WORKERS="1", ACTFLEX_VISER_PORT="0")


def test_a_job_stores_its_scene_frames_and_serves_them(server, sb_drawing):
    with server.client() as c:
        assert c.get("/api/viewer").json() == {"enabled": False, "port": None,
                                               "job_path": "/job/", "robot_path": "/robot/"}
        response = c.post("/api/jobs", data={"task": "Disassemble the battery pack"},
                          files={"cad_image": ("sb.png", sb_drawing, "image/png")})
        job_id = response.json()["id"]
        job = wait_for_job(c, job_id)
        assert job["status"] == "succeeded", (job["reason"], job["error"])
        frames = c.get(f"/api/jobs/{job_id}/frames").json()
        tail = c.get(f"/api/jobs/{job_id}/frames", params={"after": len(frames) - 5}).json()
        missing = c.get("/api/jobs/nope/frames")

    assert [f["seq"] for f in frames] == list(range(1, len(frames) + 1))
    # About 10 frames per simulated second, from the cell at rest to the end of the last step.
    assert len(frames) >= 8 * job["sim_time"]
    assert frames[0]["step_index"] is None and frames[0]["sim_time"] == 0.0
    assert {f["step_index"] for f in frames[1:]} == {0, 1}
    times = [f["sim_time"] for f in frames]
    assert times == sorted(times) and times[-1] == pytest.approx(job["sim_time"], abs=0.2)
    first, last = frames[0], frames[-1]
    assert len(first["joints"]) == 7 and set(first["parts"]) == {"case", "cell", "lid"}
    # The lid starts on the product and ends in the tray at the deposit (0, 0.7).
    assert first["parts"]["lid"]["pos"][1] == pytest.approx(-0.5, abs=0.02)
    assert np.hypot(*np.subtract(last["parts"]["lid"]["pos"][:2], (0.0, 0.7))) < 0.2
    assert [f["seq"] for f in tail] == [f["seq"] for f in frames[-5:]]
    assert missing.status_code == 404



@pytest.mark.parametrize("template", BUILT_IN.templates(), ids=lambda t: t.name)
def test_the_drawn_cell_is_the_simulated_cell(template):
    drawn = layout(SB, template, {"z": 0.05})
    names = [b.name.rsplit("_", 1)[0] for b in drawn.fixtures]
    assert names.count("table") == 1 and names.count("tray") == 4 and "support" in names
    dx, dy, _ = drawn.deposit
    for wall in (b for b in drawn.fixtures if b.name.startswith("tray")):
        assert np.hypot(wall.position[0] - dx, wall.position[1] - dy) < 0.5
    assert {b.name for b in drawn.parts} == {"case", "cell", "lid"}
    lid = next(b for b in drawn.parts if b.name == "lid")
    assert lid.position[2] > 0.05 + 0.1  # on the raised product, not on the table
    assert abs(drawn.marker[0][2]) < 0.01  # the marker lies on the table
    assert ("tool_stand" in names) == (template.name == "ur10_changer")  # a changer's stand


def test_a_changer_robot_shows_the_tool_its_frames_have_on():
    import logging

    import viser

    from app.viz.draw import ToolMarks
    from app.viz.kinematics import RobotModel

    model = RobotModel(next(t for t in BUILT_IN.templates() if t.name == "ur10_changer"))
    server = viser.ViserServer(host="127.0.0.1", port=0)
    try:
        tools = ToolMarks(server.scene, model, logging.getLogger("test"))
        assert tools.cup is not None and tools.jaws is not None
        assert tools.cup.visible and not tools.jaws.visible  # frames without fingers: the cup
        tools.pose([0.05, 0.05])  # a frame with the jaws on, each finger 5 cm out
        assert tools.jaws.visible and not tools.cup.visible
        fingers = [tools.links[k].position for k in (0, 1)]
        # The two fingers 10 cm apart across the jaws (the tool frame's y), on the flange.
        assert abs(fingers[0][1] - fingers[1][1]) == pytest.approx(0.10, abs=1e-6)
        tools.pose(None)
        assert tools.cup.visible and not tools.jaws.visible
    finally:
        server.stop()
        model.close()
