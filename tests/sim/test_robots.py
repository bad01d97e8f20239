"""Every robot template: it validates, and it takes SB apart at the paper's placements without
pushing any link into the scene. Ground truth picks (the simulator, not the pipeline)."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from app.errors import BadInput
from app.pipeline.schemas import Action
from app.sim.cell import SimCell
from app.sim.products import SB, get_product
from app.sim.robot import list_templates, load_template
from app.sim.validate import validate_template

BIG_ARMS = ["panda", "kuka_iiwa", "ur10", "xarm6"]
PLACEMENTS = [{"x": 0.0, "y": 0.0, "z": 0.0}, {"x": 0.1, "y": -0.1, "z": 0.1},
              {"x": -0.1, "y": 0.0, "z": 0.2}]
MAX_PENETRATION_MM = 5.0


def ground_truth_pick(cell: SimCell, part_id: str) -> Action:
    """Pick the part's top centre from 5 cm above and drop it at the cell's deposit."""
    pos, _ = p.getBasePositionAndOrientation(cell.scene.parts[part_id], physicsClientId=cell.cid)
    top = np.asarray(pos) + [0.0, 0.0, cell.product.part(part_id).size[2] / 2 + 0.05]
    return Action(type="pick_and_place", object_id=part_id,
                  move_from=tuple(cell.template.to_base(top)), move_to=cell.describe().deposit,
                  description=f"remove the {part_id}")


def test_every_template_passes_validation() -> None:
    names = [t.name for t in list_templates()]
    assert set(BIG_ARMS) | {"uarm_swift_pro"} <= set(names) and "_template" not in names
    for name in [*BIG_ARMS, "uarm_swift_pro"]:
        report = validate_template(load_template(name))
        assert report["home_collision_free"] and report["deposit_reachable"], name


def test_validation_names_what_is_wrong() -> None:
    iiwa = load_template("kuka_iiwa")
    with pytest.raises(BadInput, match="tool_link 9"):
        validate_template(iiwa.model_copy(update={"tool_link": 9}))
    with pytest.raises(BadInput, match="deposit"):  # standing 2 m away from the deposit
        validate_template(iiwa.model_copy(update={"base_pose": iiwa.base_pose.model_copy(
            update={"xyz": (0.0, -1.5, 0.0)})}))
    with SimCell(SB, iiwa, {}) as cell:  # a home with the cup inside the case
        inside, _ = cell.arm.ik(np.array([0.0, -0.5, 0.03]))
    with pytest.raises(BadInput, match="home"):
        validate_template(iiwa.model_copy(update={"home": inside.tolist()}))


@pytest.mark.parametrize("robot", BIG_ARMS)
def test_sb_comes_apart_at_three_placements_without_penetration(robot: str) -> None:
    template = load_template(robot)
    for placement in PLACEMENTS:
        with SimCell(SB, template, placement) as cell:
            for part_id in SB.removal_order():
                res = cell.execute(ground_truth_pick(cell, part_id))
                assert res.ok, (robot, placement, part_id, res.reason, res.message)
                assert res.max_penetration_mm < MAX_PENETRATION_MM, (robot, placement, part_id)
                names = [s["name"] for s in res.segments]
                assert names == ["approach", "descend", "lift", "transit", "release", "retreat"]
                moves = [s for s in res.segments if s["planner"] != "none"]
                assert all(len(s["trajectory"]) >= 2 for s in moves)
            assert cell.score()["all"] >= 0.9, (robot, placement, cell.score())


def test_penetration_is_measured_while_executing() -> None:
    with SimCell(SB, load_template("panda"), {}) as cell:
        q, err = cell.arm.ik(np.array([0.3, 0.3, -0.01]))  # the cup tip 1 cm into the table
        assert err < 1e-3
        cell.motion.tick(q)
        assert cell.motion.max_penetration == pytest.approx(0.01, abs=0.002)


def test_ur10_urdf_matches_its_dh_parameters() -> None:
    """With every joint at zero the flange is where the UR10's DH table puts it."""
    with SimCell(SB, load_template("ur10"), {}) as cell:
        arm = cell.arm
        arm.set(np.zeros(6))
        flange, _ = arm.link_pose()
        base = np.asarray(cell.template.base_pose.xyz)
        # DH at q = 0: x = a2 + a3 = -1.1843 (ours points the other way round: +x up the arm
        # becomes the upper arm's z), y = d4 + d6 side offsets, z = d1 - d5.
        d1, a2, a3, d4, d5, d6 = 0.1273, -0.612, -0.5723, 0.163941, 0.1157, 0.0922
        assert np.linalg.norm(flange - base) == pytest.approx(
            np.linalg.norm([a2 + a3, d4 + d6, d1 - d5]), abs=1e-3)


UARM_PLACEMENTS = [{"x": 0.0, "y": 0.0, "z": 0.0}, {"x": 0.05, "y": -0.03, "z": 0.0},
                   {"x": -0.05, "y": 0.0, "z": 0.03}]


def test_uarm_takes_the_device_apart_in_its_small_cell() -> None:
    """The desktop arm's own deposit and product origin come from its template, not code."""
    template = load_template("uarm_swift_pro")
    device = get_product("DEVICE")
    assert validate_template(template, device)["deposit_reachable"]
    for placement in UARM_PLACEMENTS:
        with SimCell(device, template, placement) as cell:
            assert np.allclose(cell.describe().deposit, template.deposit)
            for part_id in device.removal_order():
                res = cell.execute(ground_truth_pick(cell, part_id))
                assert res.ok, (placement, part_id, res.reason, res.message)
                assert res.max_penetration_mm < MAX_PENETRATION_MM, (placement, part_id)
            with cell.arm.probing():  # the linkage kept the cup pointing down all the way
                for frame in cell.drain_scene_frames():
                    cell.arm.set(np.asarray(frame["joints"]))
                    assert cell.arm.link_pose()[1][2, 2] == pytest.approx(-1.0, abs=1e-3)
            assert cell.score()["all"] >= 0.9, (placement, cell.score())


def test_a_part_too_heavy_for_the_suction_is_reported_dropped() -> None:
    heavy = SB.model_copy(update={"parts": [
        pt.model_copy(update={"mass": 60.0}) if pt.id == "lid" else pt for pt in SB.parts]})
    with SimCell(heavy, load_template("kuka_iiwa"), {}) as cell:
        res = cell.execute(ground_truth_pick(cell, "lid"))
        assert not res.ok and res.reason == "dropped", (res.reason, res.message)
        assert np.allclose(cell.arm.q(), cell.arm.home, atol=1e-3)  # recovered, back home


def _segmentation(cell: SimCell) -> np.ndarray:
    """Body id per pixel of the work camera (-1: nothing)."""
    cam = cell.camera
    seg = p.getCameraImage(cam.spec.width, cam.spec.height, cam.view, cam.proj,
                           renderer=p.ER_TINY_RENDERER, physicsClientId=cell.cid)[4]
    return np.asarray(seg).reshape(cam.spec.height, cam.spec.width) & ((1 << 24) - 1)


@pytest.mark.parametrize("robot", BIG_ARMS)
def test_the_arm_at_home_hides_no_part_from_the_camera(robot: str) -> None:
    """Perception looks while the arm is at home: no link may stand in front of the product
    (the iiwa's old home hung its hand over a raised product: keypoints 4-10 cm off)."""
    for product, placement in (("SBDS", {"x": 0.0, "y": 0.0, "z": 0.2}),
                               ("FB", {"x": 0.1, "y": 0.0, "z": 0.2})):
        with SimCell(get_product(product), load_template(robot), placement) as cell:
            parts = list(cell.scene.parts.values())
            seen = _segmentation(cell)
            p.resetBasePositionAndOrientation(cell.arm.body, (5, 5, -5), (0, 0, 0, 1),
                                              physicsClientId=cell.cid)
            cell.cup.follow()
            unobstructed = _segmentation(cell)
            product_px = np.isin(unobstructed, parts)
            hidden = product_px & ~np.isin(seen, parts)
            assert product_px.sum() > 5000 and hidden.sum() == 0, (robot, product, hidden.sum())


def test_a_wide_lid_on_the_cup_gets_a_release_pose_of_its_own() -> None:
    """The release pose solved before the pick collides once FB's wide lid hangs on the iiwa's
    cup; the transit then solves it again with the lid held."""
    with SimCell(get_product("FB"), load_template("kuka_iiwa"),
                 {"x": -0.1, "y": -0.1, "z": 0.0}) as cell:
        res = cell.execute(ground_truth_pick(cell, "lid"))
        assert res.ok, (res.reason, res.message)
        assert cell.score()["distances"]["lid"] < 0.05


@pytest.mark.parametrize("robot", BIG_ARMS)
def test_the_cup_points_straight_down_over_the_deposit(robot: str) -> None:
    """A part let go from a tilted cup lands centimetres off (the Panda's and the xArm's did at
    the cell's default deposit): every arm's deposit is within its straight-down reach."""
    with SimCell(SB, load_template(robot), {}) as cell:
        q = cell.motion.release_config(np.asarray(cell.deposit_world, float))
        with cell.arm.probing():
            cell.arm.set(q)
            _, rot = cell.arm.link_pose()
        assert rot[:, 2] @ np.array([0.0, 0.0, -1.0]) > np.cos(np.radians(1.0)), robot
