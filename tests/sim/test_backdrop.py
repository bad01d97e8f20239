"""The table drawn once under every frame gives the same frames as drawing it each time."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from app.sim import backdrop
from app.sim.cell import SimCell
from app.sim.products import PRODUCTS
from app.sim.robot import load_template


def _frames_both_ways(camera):
    """A frame over the drawn table, and the same frame (same noise draw) drawn whole."""
    over = camera.render()
    kept, camera.backdrop = camera.backdrop, None
    camera.renders -= 1  # the sensor's noise stream: the same frame index again
    try:
        whole = camera.render()
    finally:
        camera.backdrop = kept
    return over, whole


@pytest.mark.parametrize("realism", [None, {"level": "realistic", "seed": 3}])
def test_frames_over_the_drawn_table_are_the_frames_drawn_whole(realism):
    cell = SimCell(PRODUCTS["DB"], load_template("panda"), realism=realism)
    try:
        for camera in (cell.camera, cell.deposit_camera):
            assert camera.backdrop is not None
            over, whole = _frames_both_ways(camera)
            assert np.array_equal(over.rgb, whole.rgb)
            assert np.array_equal(over.depth, whole.depth, equal_nan=True)  # dropouts are NaN
            # The table is drawn again in the cell's own client after each frame.
            rgba = p.getVisualShapeData(cell.scene.table, physicsClientId=cell.cid)[0][7]
            assert rgba[3] == (0.0 if cell.table_top is not None else 1.0)
    finally:
        cell.close()


def test_the_table_is_drawn_once_per_camera_and_look(monkeypatch):
    template = load_template("panda")
    cells = [SimCell(PRODUCTS["SB"], template) for _ in range(2)]
    drawn: list[int] = []
    for cell in cells:  # count the private clients' tables
        build = cell.camera.backdrop.build
        monkeypatch.setattr(cell.camera.backdrop, "build",
                            lambda cid, build=build: drawn.append(cid) or build(cid))
    monkeypatch.setattr(backdrop, "_DRAWN", type(backdrop._DRAWN)())
    try:
        cells[0].camera.render()
        cells[0].camera.render()
        cells[1].camera.render()  # another job's cell with the same table and camera
        cells[1].deposit_camera.render()  # another camera: drawn once more
        assert len(drawn) == 2
    finally:
        for cell in cells:
            cell.close()
