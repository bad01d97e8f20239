"""Perception on a real camera's frames (issue 14): the randomised cell's realistic and harsh
frames, a distractor of the target's colour, a white-balance error, a noisy and holed depth.

The seeds here are held out: the perception was tuned on seeds 0-19 (tests/camera_faults.py
prints the figures). Only assertions read the simulator's ground truth.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest
from camera_faults import (
    Faults,
    add_distractor,
    perceive,
    remove_part,
    spoil,
    spoil_rgb,
    top_centre_base,
)

from app.errors import PartNotFound
from app.llm.images import Prepared
from app.llm.recorder import Rejection
from app.llm.symbolic.matching import match
from app.llm.symbolic.perception import locate
from app.pipeline.cell import Frame
from app.pipeline.keypoint_check import KeypointCheck
from app.pipeline.schemas import Keypoint
from app.pipeline.sensing import prepare
from app.pipeline.verify import verify
from app.sim.cell import SimCell
from app.sim.products import DB, PRODUCTS, SB
from app.sim.robot import load_template
from app.vision.constancy import marker_balance
from app.vision.depth import clean_heights, footprint, standing
from app.vision.segment import color_mask

PIXELS = Prepared(images=[], sent_size=(640, 480), original_size=(640, 480))


@pytest.fixture(scope="module")
def panda():
    return load_template("panda")


def _steps(cell: SimCell) -> list[float]:
    """Perception error (mm) of every step in removal order, each part taken away after it."""
    info, errors = cell.describe(), []
    for planned in cell.product.removal_order():
        spec = cell.product.part(planned)
        same = [q.id for q in cell.product.parts
                if q.rests_on and q.color == spec.color and q.id in cell.scene.parts]
        got, why = perceive(cell.camera.render(), info,
                            {"name": spec.name, "color": spec.color, "type": spec.type})
        assert got is not None, f"{spec.id}: {why}"
        err = {q: float(np.linalg.norm(top_centre_base(cell, q) - got)) for q in same}
        nearest = min(err, key=err.get)
        errors.append(1000 * err[nearest])
        remove_part(cell, nearest)
    return errors


@pytest.mark.parametrize("level, bound_mm", [("realistic", 10.0), ("harsh", 20.0)])
@pytest.mark.parametrize("product", [SB, DB], ids=["SB", "DB"])
def test_every_part_is_found_on_held_out_frames(panda, product, level, bound_mm) -> None:
    cell = SimCell(product, panda, {"x": 0.05, "y": -0.05, "z": 0.1},
                   realism={"level": level, "seed": 1000})
    try:
        assert cell.clutter, "the randomised cell has distractors on the table"
        errors = _steps(cell)
    finally:
        cell.close()
    assert max(errors) < bound_mm, errors


def _pixel(cell: SimCell, world: tuple[float, float, float]) -> tuple[float, float]:
    uv = cell.camera.project(world)
    assert uv is not None
    return uv


def test_a_distractor_of_the_target_colour_is_never_the_part(panda) -> None:
    cell = SimCell(SB, panda)
    try:
        # A blue carton on the table beside the product, bigger in the image than any speck.
        carton = add_distractor(cell, "blue", (0.3, -0.05), (0.12, 0.08, 0.06))
        info = cell.describe()
        sensed = prepare(cell.camera.render(), info)
        rgb, heights = sensed.frame.rgb, sensed.heights
        pos = p.getBasePositionAndOrientation(carton, physicsClientId=cell.cid)[0]
        on_carton = _pixel(cell, (pos[0], pos[1], 0.06))
        lid = {"name": "lid", "color": "blue", "type": "lid"}
        kp = locate(rgb, lid, heights=heights)
        assert math.dist(kp["point_2d"], on_carton) > 60
        # A model pointing at the carton is told so and asked again.
        check = KeypointCheck(rgb=rgb, heights=heights, color="blue", name="lid",
                              marker=sensed.marker)
        problem = check(Keypoint(point_2d=on_carton, label="lid"), PIXELS)
        assert isinstance(problem, Rejection) and "apart from the product" in problem.message
        # With the lid gone only the carton is blue: the lid is missing, not found on it.
        remove_part(cell, "lid")
        sensed = prepare(cell.camera.render(), info)
        assert match(sensed.frame.rgb, [lid], heights=sensed.heights)["missing"] == ["lid"]
        with pytest.raises(PartNotFound, match="apart from the product"):
            locate(sensed.frame.rgb, lid, heights=sensed.heights)
    finally:
        cell.close()


def test_the_marker_undoes_a_white_balance_and_exposure_error(panda) -> None:
    cell = SimCell(SB, panda)
    try:
        clean = cell.camera.render()
        info = cell.describe()
    finally:
        cell.close()
    warm = Faults(white_balance=(1.2, 1.0, 0.8), exposure=0.7, black_level=6)
    bad = Frame(rgb=spoil_rgb(clean.rgb, warm, np.random.default_rng(0)), depth=clean.depth,
                K=clean.K)
    sensed = prepare(bad, info)
    balance = marker_balance(bad.rgb, sensed.marker)
    assert balance is not None and not balance.identity
    assert np.allclose(np.divide(balance.white, balance.white[1]), (1.2, 1.0, 0.8), atol=0.03)
    # The corrected frame reads as the clean one, within a few grey levels, and the grey case
    # is grey again (under the error it was not).
    diff = np.abs(sensed.frame.rgb.astype(int) - clean.rgb.astype(int))
    assert np.median(diff) <= 2 and np.percentile(diff, 90) <= 6
    case = color_mask(clean.rgb, "gray")
    assert color_mask(bad.rgb, "gray")[case].mean() < 0.5
    assert color_mask(sensed.frame.rgb, "gray")[case].mean() > 0.95
    # A clean frame is left exactly as it was.
    assert prepare(clean, info).frame.rgb is clean.rgb


def test_depth_segmentation_survives_noise_and_missing_pixels(panda) -> None:
    cell = SimCell(DB, panda, {"x": -0.05, "y": 0.0, "z": 0.1})
    try:
        clean = cell.camera.render()
        info = cell.describe()
    finally:
        cell.close()
    truth = prepare(clean, info)
    want = footprint(standing(clean_heights(truth.heights).h))
    assert want is not None
    for missing in (math.inf, 0.0, math.nan):
        faults = Faults(depth_noise=0.004, depth_step=0.002, depth_edge_missing=0.9,
                        depth_missing=0.05, missing_value=missing)
        noisy = spoil(clean, faults, seed=3)
        heights = clean_heights(prepare(noisy, info).heights)
        assert heights.missing.mean() > 0.05 and heights.noise_m > 0.002
        assert abs(float(np.median(heights.h[~want]))) < 0.001  # the table at 0
        got = footprint(standing(heights.h))
        assert got is not None
        iou = (got & want).sum() / (got | want).sum()
        assert iou > 0.95, iou


def test_verification_is_not_fooled_by_sensor_noise(panda) -> None:
    cell = SimCell(DB, panda)
    try:
        dx, dy, _ = cell.deposit_world
        tray = cell.scene.parts["cell_1"]
        p.resetBasePositionAndOrientation(tray, (dx + 0.06, dy, 0.03), (0, 0, 0, 1),
                                          physicsClientId=cell.cid)
        noisy = Faults(read_noise=4, shot_noise=0.25, white_balance=(0.85, 1.0, 1.15),
                       exposure=0.8, jpeg=70, depth_noise=0.004, depth_step=0.002,
                       depth_edge_missing=0.9, depth_missing=0.02, missing_value=math.nan)
        work = prepare(spoil(cell.camera.render(), noisy, 1), cell.describe())
        deposit = cell.deposit_camera.render()
        before = spoil(deposit, noisy, 2)
        still = spoil(deposit, noisy, 3)  # nothing arrived: only the noise differs
        p.resetBasePositionAndOrientation(cell.scene.parts["cell_2"], (dx - 0.08, dy, 0.03),
                                          (0, 0, 0, 1), physicsClientId=cell.cid)
        arrived = spoil(cell.deposit_camera.render(), noisy, 4)
    finally:
        cell.close()
    point = (320.0, 200.0)
    same = verify(point, "green", work.frame, work.frame, before, still,
                  table_rgb=work.table_rgb)
    assert same.arrived is False and same.left_place is False, same
    came = verify(point, "green", work.frame, work.frame, before, arrived,
                  table_rgb=work.table_rgb)
    assert came.arrived, came
    assert verify(point, "blue", work.frame, work.frame, before, arrived,
                  table_rgb=work.table_rgb).arrived is False


# --- two harsh cells of the benchmark grid (seed 1) where the marker was lost or tilted -----

def test_the_marker_is_found_when_a_dark_box_touches_it(panda) -> None:
    """The harsh occluder's dark side touches the marker's border: at the detector's default
    threshold the two are one blob and no marker is seen."""
    from app.pipeline import geometry as G

    cell = SimCell(PRODUCTS["FB"], panda, {"x": -0.1, "y": -0.1, "z": 0.2},
                   realism={"level": "harsh", "seed": 885510890})
    try:
        frame, info = cell.camera.render(), cell.describe()
        corners = G.marker_corners(frame.rgb, info.marker_dictionary, info.marker_id)
        side = np.linalg.norm(corners - np.roll(corners, -1, axis=0), axis=1)
        assert 40 < side.min() and side.max() < 80, side  # the marker's own outline
        R, _ = G.frame_pose(frame, info)
        assert _tilt_from_table_deg(R, frame) < 1.5
    finally:
        cell.close()


def test_the_marker_plane_holds_with_a_box_in_its_reach(panda) -> None:
    """A box beside the marker held part of the depth pixels the plane is fitted to; the
    table then sloped 16 cm across the frame and the product was lost."""
    cell = SimCell(SB, panda, {"x": -0.1, "y": -0.1, "z": 0.2},
                   realism={"level": "harsh", "seed": 853946225})
    try:
        frame, info = cell.camera.render(), cell.describe()
        sensed = prepare(frame, info)
        assert _tilt_from_table_deg(sensed.pose[0], frame) < 1.5
        got = match(sensed.frame.rgb, [{"name": "lid", "color": "blue"},
                                       {"name": "cell", "color": "green"}],
                    heights=sensed.heights)
        assert got == {"present": ["lid", "cell"], "missing": []}
    finally:
        cell.close()


def _tilt_from_table_deg(R: np.ndarray, frame: Frame) -> float:
    """Angle between the pose's marker normal and the table's normal fitted to the whole
    frame's depth (most of the frame is table; ground truth is not needed)."""
    d = frame.depth
    vs, us = np.mgrid[0:d.shape[0]:4, 0:d.shape[1]:4]
    z = d[vs, us]
    ok = np.isfinite(z) & (z > 0)
    K = frame.K
    pts = np.column_stack([(us[ok] - K[0, 2]) / K[0, 0] * z[ok],
                           (vs[ok] - K[1, 2]) / K[1, 1] * z[ok], z[ok]])
    rng, best, normal = np.random.default_rng(1), 0, None
    for _ in range(200):
        a, b, c = pts[rng.choice(len(pts), 3, replace=False)]
        n = np.cross(b - a, c - a)
        if np.linalg.norm(n) < 1e-12:
            continue
        n = n / np.linalg.norm(n)
        count = int((np.abs((pts - a) @ n) < 0.006).sum())
        if count > best:
            best, normal = count, n
    cos = abs(float(normal @ R[:, 2]))
    return math.degrees(math.acos(min(1.0, cos)))
