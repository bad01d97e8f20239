"""Every robot template: it validates, and it takes SB apart at the paper's placements without
pushing any link into the scene. Ground truth picks (the simulator, not the pipeline)."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from app.pipeline.schemas import Action
from app.sim.cell import SimCell
from app.sim.products import SB, get_product
from app.sim.robot import BUILT_IN, load_template
from app.sim.validate import CORNERS, dry_run, failure_summary
from app.sim.world import add_box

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


def checks(report: dict) -> dict[str, dict]:
    return {c["name"]: c for c in report["checks"]}


def test_every_template_passes_the_dry_run() -> None:
    names = [t.name for t in BUILT_IN.templates()]
    assert set(BIG_ARMS) | {"uarm_swift_pro"} <= set(names) and "_template" not in names
    for name in [*BIG_ARMS, "uarm_swift_pro"]:
        report = dry_run(load_template(name), placements=[CORNERS[0], CORNERS[-1]]
                         if name != "uarm_swift_pro" else None)
        assert report["ok"], (name, failure_summary(report))
        found = checks(report)
        assert {"urdf_loads", "reach", "home_clear", "marker_in_image", "home_out_of_view",
                "deposit_reachable"} <= set(found)
        assert any(n.startswith("pick_") for n in found), name
        assert report["views"]["camera"].startswith("data:image/png;base64,")


def test_the_dry_run_picks_both_products_at_every_corner() -> None:
    report = dry_run(load_template("ur10"))
    picks = [c for c in report["checks"] if c["name"].startswith("pick_")]
    assert len(picks) == 16 and all(c["ok"] for c in picks), failure_summary(report)
    assert {c["data"]["product"] for c in picks} == {"SB", "FB"}
    assert all(c["data"]["removed"] for c in picks)


def test_validation_names_what_is_wrong() -> None:
    iiwa = load_template("kuka_iiwa")
    few = [CORNERS[0]]
    bad = checks(dry_run(iiwa.model_copy(update={"tool_link": 9}), placements=few))
    assert not bad["urdf_loads"]["ok"] and "tool_link 9" in bad["urdf_loads"]["detail"]
    assert "movable joints are 0 " in bad["urdf_loads"]["suggestion"]
    far = iiwa.model_copy(update={"base_pose": iiwa.base_pose.model_copy(
        update={"xyz": (0.0, -1.5, 0.0)})})  # standing 2 m away from the deposit
    far_report = dry_run(far, placements=few)
    assert not far_report["ok"] and "deposit_reachable: " in failure_summary(far_report)
    with SimCell(SB, iiwa, {}) as cell:  # a home with the cup inside the case
        inside, _ = cell.arm.ik(np.array([0.0, -0.5, 0.03]))
    home = checks(dry_run(iiwa.model_copy(update={"home": inside.tolist()}), placements=few))
    assert not home["home_clear"]["ok"]
    assert "link 'lbr_iiwa_link_7'" in home["home_clear"]["detail"] or \
        "vacuum cup" in home["home_clear"]["detail"], home["home_clear"]["detail"]
    assert "part 'case'" in home["home_clear"]["detail"], home["home_clear"]["detail"]


def test_validation_says_how_to_fix_marker_reach_and_view() -> None:
    ur10 = load_template("ur10")
    found = checks(dry_run(ur10.model_copy(update={"marker_to_base": (-0.4, -1.6, 0.02),
                                                    "reach": 3.0}), placements=[CORNERS[0]]))
    marker, reach = found["marker_in_image"], found["reach"]
    assert not marker["ok"] and "outside the camera image" in marker["detail"]
    assert marker["suggestion"] == "marker_to_base: [-0.400, -0.900, 0.02] puts it at " \
        "[-0.4, -0.8] in the world, where the other robots' lies"
    assert not reach["ok"] and reach["suggestion"].startswith("set reach: 1.")
    with SimCell(SB, ur10, {}) as cell:  # the flange hovering between camera and product
        in_view, err = cell.arm.ik(np.array([0.0, -0.75, 0.45]))
        assert err < 0.01
    view = checks(dry_run(ur10.model_copy(update={"home": in_view.tolist()}),
                          placements=[CORNERS[0]]))["home_out_of_view"]
    assert not view["ok"] and "from the work camera" in view["detail"], view
    assert view["data"]["hidden"]["product"] > 0.02


def test_self_collision_covers_every_pair_that_is_not_adjacent() -> None:
    """The forearm against the base and upper arm too, not only the wrist (the old pairs)."""
    with SimCell(SB, load_template("ur10"), {}) as cell:
        names = cell.checker.links
        pairs = {(names[a], names[b]) for a, b, _ in cell.checker.self_pairs}
        assert ("base_link", "forearm_link") in pairs and ("shoulder_link", "wrist_2_link") in pairs
        assert len(pairs) == 15 and not cell.checker.touching_at_home
        rng = np.random.default_rng(3)  # somewhere in joint space the forearm hits the base
        seen = set()
        with cell.arm.probing():
            for q in rng.uniform(cell.arm.lower, cell.arm.upper, (400, 6)):
                cell.arm.set(q)
                contact = cell.checker._self_contact()
                if contact is not None:
                    seen.add((contact.first, contact.second))
        assert any("forearm_link" in a + b and ("base_link" in a + b or "shoulder" in a + b)
                   for a, b in seen), seen


def test_a_collision_during_a_job_names_the_segment_links_and_obstacle() -> None:
    with SimCell(SB, load_template("panda"), {}) as cell:
        lid = cell.product.part("lid")
        pos, _ = p.getBasePositionAndOrientation(cell.scene.parts["lid"], physicsClientId=cell.cid)
        over = np.asarray(pos) + [0.0, 0.0, lid.size[2] / 2 + 0.05 + 0.12]
        box = add_box(cell.cid, (0.15, 0.15, 0.02), tuple(over + [0.0, 0.0, 0.1]), (90, 90, 90))
        cell.scene.clutter.append(box)  # a shelf right above the approach pose
        cell.checker.labels[box] = "clutter item 0"
        res = cell.execute(ground_truth_pick(cell, "lid"))
        assert not res.ok and res.reason == "no_path", (res.reason, res.message)
        assert res.message.startswith("approach: the goal configuration is in collision")
        assert "at the goal [" in res.message and "clutter item 0" in res.message
        assert "link '" in res.message or "vacuum cup" in res.message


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
    assert checks(dry_run(template, (device,)))["deposit_reachable"]["ok"]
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


def test_ik_answers_are_turned_into_offset_joint_ranges() -> None:
    """pybullet answers in (-pi, pi]; a joint ranging 0.82..5.46 rad (the Jaco's) gets the
    same angle a whole turn on, instead of being clipped to its limit."""
    with SimCell(SB, load_template("panda"), {}) as cell:
        arm = cell.arm
        arm.lower, arm.upper = arm.lower.copy(), arm.upper.copy()
        arm.lower[1], arm.upper[1] = 0.82, 5.46
        q = np.zeros(7)
        q[1], q[3] = -1.0, -1.0  # joint 3 ranges around zero: left as it is
        turned = arm._into_limits(q)
        assert turned[1] == pytest.approx(2 * np.pi - 1.0) and turned[3] == -1.0
