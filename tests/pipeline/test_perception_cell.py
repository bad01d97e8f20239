"""Perception against the pybullet cell: pixels and depth in, the lid's top centre out.

Only the assertions read the simulator's ground truth; the pipeline functions get the frame
(RGB, depth, intrinsics) and the cell's data sheet, as in a job.
"""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from app.llm.symbolic.matching import match
from app.llm.symbolic.perception import locate
from app.pipeline.geometry import pixel_to_base
from app.pipeline.refine import refine_keypoint
from app.sim.cell import SimCell
from app.sim.products import SB
from app.sim.robot import load_template

LID = {"name": "lid", "color": "blue", "type": "lid"}


def true_top_centre(cell: SimCell, part_id: str) -> np.ndarray:
    """Ground truth: the centre of the part's top face, in the robot base frame."""
    pos, quat = p.getBasePositionAndOrientation(cell.scene.parts[part_id],
                                                physicsClientId=cell.cid)
    rot = np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)
    top = np.asarray(pos) + rot @ np.array([0.0, 0.0, SB.part(part_id).size[2] / 2])
    base = cell.template.to_base(top)
    return np.array([base[0], base[1], top[2]])  # z: height above the table (marker plane)


@pytest.fixture(scope="module")
def panda():
    return load_template("panda")


@pytest.mark.parametrize("placement", [
    None,
    {"x": 0.1, "y": -0.1, "z": 0.2},
    {"x": -0.1, "y": 0.0, "z": 0.1, "yaw": 0.4},
])
def test_lid_top_centre_within_15mm(panda, placement: dict | None) -> None:
    cell = SimCell(SB, panda, placement)
    try:
        frame, info = cell.sense(), cell.describe()
        kp = locate(frame.rgb, LID)
        u, v = refine_keypoint(frame.rgb, kp["point_2d"], "blue", bbox=kp["bbox_2d"])
        got = np.array(pixel_to_base(u, v, frame, info))
        want = true_top_centre(cell, "lid")
    finally:
        cell.close()
    assert np.hypot(*(got[:2] - want[:2])) < 0.015, (got, want)
    assert abs(got[2] - want[2]) < 0.015, (got, want)


def test_a_keypoint_on_the_lid_contour_refines_to_the_same_place(panda) -> None:
    cell = SimCell(SB, panda)
    try:
        frame, info = cell.sense(), cell.describe()
        kp = locate(frame.rgb, LID)
        u0, v0, u1, v1 = kp["bbox_2d"]
        # What a VLM often answers: a point on the outline, not the middle.
        u, v = refine_keypoint(frame.rgb, (u0 + 2, (v0 + v1) / 2), "blue")
        got = np.array(pixel_to_base(u, v, frame, info))
        want = true_top_centre(cell, "lid")
    finally:
        cell.close()
    assert np.hypot(*(got[:2] - want[:2])) < 0.015, (got, want)


def test_matching_sees_the_lid_but_not_a_part_that_is_not_there(panda) -> None:
    cell = SimCell(SB, panda)
    try:
        out = match(cell.sense().rgb, [{"name": "lid", "color": "blue"},
                                       {"name": "bolt", "color": "red"}])
    finally:
        cell.close()
    assert out == {"present": ["lid"], "missing": ["bolt"]}
