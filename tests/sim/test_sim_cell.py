"""The pybullet work cell: world, camera and marker, pick-and-place, failures, state, scoring.

Ground truth is read from the simulator here on purpose: these tests check the simulator itself
(the pipeline never gets it).
"""

from __future__ import annotations

import itertools
import json

import cv2
import numpy as np
import pybullet as p
import pytest

from app.pipeline.schemas import Action
from app.sim.cell import SimCell
from app.sim.products import SB
from app.sim.robot import RobotTemplate, load_template

PLACEMENTS = [{"x": 0.0, "y": 0.0, "z": 0.0}, {"x": 0.1, "y": -0.1, "z": 0.0},
              {"x": -0.1, "y": 0.0, "z": 0.2}]


@pytest.fixture(scope="module")
def panda() -> RobotTemplate:
    return load_template("panda")


def pose(cell: SimCell, part_id: str) -> tuple[np.ndarray, np.ndarray]:
    """Ground-truth world position and rotation matrix of a part."""
    pos, quat = p.getBasePositionAndOrientation(cell.scene.parts[part_id],
                                                physicsClientId=cell.cid)
    return np.asarray(pos), np.asarray(p.getMatrixFromQuaternion(quat)).reshape(3, 3)


def top_centre(cell: SimCell, part_id: str) -> np.ndarray:
    """Ground truth: the centre of a part's top face, world frame."""
    pos, rot = pose(cell, part_id)
    return pos + rot @ np.array([0.0, 0.0, SB.part(part_id).size[2] / 2])


def pick(cell: SimCell, part_id: str) -> Action:
    """A pick-and-place of one part to the deposit from ground truth, as the pipeline would send."""
    info = cell.describe()
    start = cell.template.to_base(top_centre(cell, part_id) + np.array([0.0, 0.0, 0.05]))
    return Action(type="pick_and_place", object_id=part_id, move_from=tuple(start),
                  move_to=info.deposit, description=f"remove the {part_id}")


def project(frame, cell: SimCell, world: np.ndarray) -> np.ndarray:
    """Ground truth pixel (u, v) of a world point."""
    rot, eye = cell.camera.pose()
    q = frame.K @ (rot.T @ (world - eye))
    return q[:2] / q[2]


@pytest.mark.parametrize("placement", PLACEMENTS, ids=lambda pl: "x{x}_y{y}_z{z}".format(**pl))
def test_product_rests_at_its_placement(panda: RobotTemplate, placement: dict) -> None:
    with SimCell(SB, panda, placement) as cell:
        info = cell.describe()
        for part in SB.parts:
            pos, rot = pose(cell, part.id)
            want = np.array([placement["x"], -0.5 + placement["y"],
                             placement["z"] + part.position[2]])
            assert np.linalg.norm(pos - want) < 0.003, (part.id, pos, want)
            assert rot[2, 2] > 0.999  # flat, not tipped
            lin, _ = p.getBaseVelocity(cell.scene.parts[part.id], physicsClientId=cell.cid)
            assert np.linalg.norm(lin) < 0.01  # settled
    assert info.marker_dictionary == "DICT_4X4_50" and info.marker_id == 0
    assert info.marker_length == 0.10
    assert info.marker_to_base == tuple(panda.marker_to_base)
    # The Panda brings its own deposit (its template); its base is the world origin.
    assert np.allclose(info.deposit, panda.deposit) and np.allclose(cell.deposit_world,
                                                                    panda.deposit)
    assert info.robot_card == panda.card and "pick_and_place" in info.primitives


@pytest.mark.parametrize("placement", PLACEMENTS, ids=lambda pl: "x{x}_y{y}_z{z}".format(**pl))
def test_marker_pose_and_depth_give_the_lid_within_1cm(panda: RobotTemplate,
                                                       placement: dict) -> None:
    with SimCell(SB, panda, placement) as cell:
        frame, info = cell.sense(), cell.describe()
        want = top_centre(cell, "lid")
        corners3d = [pose(cell, pid)[0] + pose(cell, pid)[1] @ (np.multiply(s, half) )
                     for pid in ("case", "lid")
                     for half in [np.array(SB.part(pid).size) / 2]
                     for s in itertools.product((-1, 1), repeat=3)]
        uv_lid = project(frame, cell, want)
        uv_all = np.array([project(frame, cell, c) for c in corners3d])
    assert frame.rgb.shape == (480, 640, 3) and frame.rgb.dtype == np.uint8
    assert frame.depth.shape == (480, 640) and frame.depth.dtype == np.float32
    # The whole product is in view.
    assert (uv_all > 20).all() and (uv_all[:, 0] < 620).all() and (uv_all[:, 1] < 460).all()

    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector = cv2.aruco.ArucoDetector(
        cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), params)
    corners, ids, _ = detector.detectMarkers(cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2GRAY))
    assert ids is not None and 0 in ids.ravel()
    h = info.marker_length / 2
    obj = np.array([(-h, h, 0), (h, h, 0), (h, -h, 0), (-h, -h, 0)], np.float64)
    img = corners[list(ids.ravel()).index(0)].reshape(4, 2).astype(np.float64)
    ok, rvec, tvec = cv2.solvePnP(obj, img, frame.K, frame.dist, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    assert ok
    r_cm, _ = cv2.Rodrigues(rvec)

    u, v = (int(round(c)) for c in uv_lid)
    p_cam = float(frame.depth[v, u]) * (np.linalg.inv(frame.K) @ np.array([u, v, 1.0]))
    p_marker = r_cm.T @ (p_cam - tvec.ravel())
    p_base = p_marker + np.array([*info.marker_to_base[:2], 0.0])
    assert np.linalg.norm(p_base - cell.template.to_base(want)) < 0.01, (p_base, want)
    # The marker frame is the world's: x = +x, y = +y, z up (camera rotation from the scene).
    r_wc, _ = cell.camera.pose()
    assert np.allclose(r_wc @ r_cm, np.eye(3), atol=0.03)


def test_pick_and_place_lid_then_cell_reaches_the_deposit(panda: RobotTemplate) -> None:
    with SimCell(SB, panda, {"x": 0.1, "y": -0.1, "z": 0.1, "yaw": 0.3}) as cell:
        case_before = pose(cell, "case")[0]
        cell.drain_scene_frames()
        results = [cell.execute(pick(cell, pid)) for pid in ("lid", "cell")]
        score = cell.score()
        frames = cell.drain_scene_frames()
        case_after = pose(cell, "case")[0]
        arm_home = np.allclose(cell.arm.q(), panda.home, atol=1e-6)
    for res in results:
        assert res.ok, res
        names = [s["name"] for s in res.segments]
        assert names == ["approach", "descend", "lift", "transit", "release", "retreat"]
        for seg in res.segments:
            assert set(seg) == {"name", "planner", "planning_time_s", "path_length_rad",
                                "waypoints", "trajectory", "duration_s", "started_at",
                                "ended_at"}
            # wall clock: planning (when a planner ran) fits between the segment's ends
            assert seg["started_at"] + seg["planning_time_s"] <= seg["ended_at"] + 1e-3
        segments = res.segments  # one after the other
        assert all(b["started_at"] >= a["ended_at"] - 1e-3
                   for a, b in zip(segments, segments[1:], strict=False))
        planners = {s["planner"] for s in res.segments}
        assert "cartesian" in planners and planners & {"direct", "RRTConnect"}
        assert res.sim_time == pytest.approx(sum(s["duration_s"] for s in res.segments), abs=0.02)
    assert score["all"] >= 0.9, score
    assert score["distances"]["lid"] < 0.1 and score["distances"]["cell"] < 0.1
    assert np.linalg.norm((case_after - case_before)[:2]) < 0.005
    assert arm_home
    sim_time = sum(r.sim_time for r in results)
    assert abs(len(frames) - 10 * sim_time) <= 2
    assert set(frames[0]) == {"t", "joints", "parts"} and set(frames[0]["parts"]) == {
        "case", "cell", "lid"}


def test_suction_needs_contact(panda: RobotTemplate) -> None:
    with SimCell(SB, panda) as cell:
        # Over bare table, 5 cm up: the cup touches the table, never a part.
        action = Action(type="pick_and_place", object_id="lid", move_from=(0.35, -0.35, 0.05),
                        move_to=cell.describe().deposit, description="pick nothing")
        before = {part.id: pose(cell, part.id)[0] for part in SB.parts}
        res = cell.execute(action)
        after = {part.id: pose(cell, part.id)[0] for part in SB.parts}
        arm_home = np.allclose(cell.arm.q(), panda.home, atol=1e-6)
    assert not res.ok and res.reason == "grip_failed"
    assert all(np.linalg.norm(after[k] - before[k]) < 1e-3 for k in before)
    assert arm_home


def test_far_target_is_unreachable(panda: RobotTemplate) -> None:
    with SimCell(SB, panda) as cell:
        action = Action(type="pick_and_place", object_id="lid", move_from=(3.0, 0.0, 0.1),
                        move_to=cell.describe().deposit, description="too far")
        res = cell.execute(action)
    assert not res.ok and res.reason == "unreachable"
    assert res.sim_time == 0.0  # refused before moving


def test_release_point_inside_the_table_has_no_path(panda: RobotTemplate) -> None:
    with SimCell(SB, panda) as cell:
        action = pick(cell, "lid").model_copy(update={"move_to": (0.0, 0.6, -0.03)})
        res = cell.execute(action)
    assert not res.ok and res.reason == "no_path"


def test_snapshot_restores_parts_after_a_move(panda: RobotTemplate) -> None:
    with SimCell(SB, panda) as cell:
        state = json.loads(json.dumps(cell.snapshot()))  # JSON-able, as stored
        assert cell.execute(pick(cell, "lid")).ok
        moved = pose(cell, "lid")[0]
    with SimCell(SB, panda) as fresh:  # e.g. a new worker resuming the job
        fresh.restore(state)
        back = pose(fresh, "lid")[0]
        fresh.restore({**state, "parts": {**state["parts"], "lid": {
            "pos": moved.tolist(), "quat": [0, 0, 0, 1]}}})
        again = pose(fresh, "lid")[0]
        score = fresh.score()
    assert np.allclose(back, state["parts"]["lid"]["pos"], atol=1e-6)
    assert np.allclose(again, moved, atol=1e-6)
    assert score["distances"]["lid"] < 0.1 and score["distances"]["case"] < 1e-3


def test_score_follows_equation_2(panda: RobotTemplate) -> None:
    with SimCell(SB, panda) as cell:
        score = cell.score()
        dx, dy, _ = cell.deposit_world
    # Nothing removed yet: the case is home (r = 1), lid and cell stand at (0, -0.5), 1.1 m
    # from the Panda's deposit (distances in the table plane).
    d = score["distances"]
    assert d["case"] < 1e-3
    assert d["lid"] == pytest.approx(np.hypot(dx, dy + 0.5), abs=0.01)
    assert score["cells"] == pytest.approx(np.exp(-d["cell"]), abs=1e-3)
    assert score["cells_and_case"] == pytest.approx((np.exp(-d["cell"]) + 1.0) / 2, abs=1e-3)
    assert score["all"] == pytest.approx(
        (1.0 + np.exp(-d["cell"]) + np.exp(-d["lid"])) / 3, abs=1e-3)


def test_a_camera_renders_again_only_when_its_scene_moved(panda: RobotTemplate) -> None:
    """The verification frame of one step is the perception frame of the next, if unchanged."""
    with SimCell(SB, panda, {}) as cell:
        first = cell.sense()
        assert cell.sense() is first and cell.sense("deposit") is not first
        with pytest.raises(ValueError):
            first.rgb[0, 0] = 0  # shared frames are read-only
        cell.arm.drive(cell.arm.home + 0.3)  # the arm swings into a new pose
        moved = cell.sense()
        assert moved is not first
        assert np.abs(moved.rgb.astype(int) - first.rgb.astype(int)).max() > 0


def test_parts_asleep_wake_when_what_they_rest_on_is_withheld(panda: RobotTemplate) -> None:
    """Resting parts sleep (cheaper physics); removing their support still drops them."""
    with SimCell(SB, panda, {}) as cell:
        cell.motion.idle(3.0)  # longer than Bullet's 2 s before a resting body sleeps
        lid = next(s for s in SB.parts if s.type == "lid")
        z0 = pose(cell, lid.id)[0][2]
        below = [pid for pid in lid.rests_on if pid != SB.base.id]
        cell.withhold(below)
        assert pose(cell, lid.id)[0][2] < z0 - 0.005
