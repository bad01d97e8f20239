"""Drawings as people send them: a phone photo of a printed page, a screenshot of a CAD program,
line art, a dark blueprint, a floor shadow. Each is made here from a built-in drawing whose
plan is known, so the test says what the picture must not change."""

from __future__ import annotations

import io

import cv2
import numpy as np
import pytest
from PIL import Image

from app.errors import DecodeFailed
from app.llm.symbolic.drawing.page import load_rgb
from app.llm.symbolic.drawing.sheet import find_sheet
from app.llm.symbolic.goal import decode_drawing
from app.sim.cad import write_drawing
from app.sim.products import PRODUCTS

TASK = "Disassemble the battery pack"


def _png(rgb: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="PNG")
    return buf.getvalue()


@pytest.fixture(scope="module")
def drawing(tmp_path_factory) -> tuple[np.ndarray, dict]:
    """The SB drawing as pixels, and the plan its flat picture decodes to."""
    png, _ = write_drawing(PRODUCTS["SB"], tmp_path_factory.mktemp("sb"), stem="SB")
    data = png.read_bytes()
    return load_rgb(data), decode_drawing(data, TASK)


def _photographed(rgb: np.ndarray) -> np.ndarray:
    """The page warped onto a wooden desk at an angle, lit unevenly, blurred, as a phone sees it."""
    h, w = rgb.shape[:2]
    big_h, big_w = int(h * 1.35), int(w * 1.35)
    rng = np.random.default_rng(5)
    desk = np.empty((big_h, big_w, 3), np.float32)
    desk[:] = (112, 78, 52)
    desk += rng.normal(0, 6, (big_h, big_w, 1))
    quad = np.float32([[big_w * 0.1, big_h * 0.12], [big_w * 0.88, big_h * 0.08],
                       [big_w * 0.92, big_h * 0.9], [big_w * 0.07, big_h * 0.86]])
    warp = cv2.getPerspectiveTransform(np.float32([[0, 0], [w, 0], [w, h], [0, h]]), quad)
    page = cv2.warpPerspective(rgb, warp, (big_w, big_h)).astype(np.float32)
    on_page = cv2.warpPerspective(np.full((h, w), 255, np.uint8), warp, (big_w, big_h)) > 0
    photo = np.where(on_page[..., None], page, desk)
    yy, xx = np.mgrid[0:big_h, 0:big_w]
    light = 1.0 - 0.3 * (((xx - 0.3 * big_w) / big_w) ** 2 + ((yy - 0.2 * big_h) / big_h) ** 2)
    photo = cv2.GaussianBlur(photo * light[..., None], (3, 3), 0)
    return np.clip(photo, 0, 255).astype(np.uint8)


def test_a_photographed_page_decodes_like_the_flat_drawing(drawing):
    rgb, flat = drawing
    photo = _photographed(rgb)
    assert find_sheet(photo).how == "photo"
    plan = decode_drawing(_png(photo), TASK)
    assert (plan["components"], plan["colors"]) == (flat["components"], flat["colors"])


def _screenshot(rgb: np.ndarray) -> np.ndarray:
    """The drawing as a CAD program's viewport: a toolbar, a model tree, a status bar, a view
    cube in the viewport's corner and a graded viewport background."""
    h, w = rgb.shape[:2]
    view = rgb.astype(np.float32)
    paper = np.abs(view - view[3, 3]).max(axis=2) < 10
    grade = np.linspace(205, 160, h)[:, None, None] * np.array([0.93, 0.96, 1.0])
    view = np.where(paper[..., None], np.broadcast_to(grade, view.shape), view)
    cube = (slice(20, 90), slice(w - 100, w - 30))
    view[cube] = (222, 224, 230)
    view[cube[0].start:cube[0].stop, cube[1].start:cube[1].start + 3] = (60, 60, 70)
    shot = np.full((h + 110, w + 260, 3), 238, np.uint8)
    shot[:64] = 226
    shot[64:, :260] = 246
    shot[-46:] = 212
    for i in range(10):  # toolbar icons
        cv2.rectangle(shot, (12 + 44 * i, 16), (44 + 44 * i, 48), (70, 110, 170), -1)
    for i, name in enumerate(("Lid", "Cell", "Cell", "Case")):
        cv2.putText(shot, name, (20, 100 + 30 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.6,
                    (30, 30, 30), 1)
    shot[64:64 + h, 260:260 + w] = np.clip(view, 0, 255).astype(np.uint8)
    return shot


def test_a_cad_screenshot_is_cut_to_its_viewport_and_its_view_cube_is_not_a_part(drawing):
    rgb, flat = drawing
    shot = _screenshot(rgb)
    sheet = find_sheet(shot)
    x0, y0, x1, y1 = sheet.figure
    assert sheet.how == "screenshot" and x0 >= 258 and y0 >= 62 and y1 <= shot.shape[0] - 44
    plan = decode_drawing(_png(shot), TASK)
    assert len(plan["components"]) == len(flat["components"])
    assert sorted(plan["colors"]) == sorted(flat["colors"])


def test_a_soft_floor_shadow_under_a_part_is_not_a_part(drawing):
    rgb, flat = drawing
    shadowed = rgb.astype(np.float32)
    h, w = rgb.shape[:2]
    blot = np.zeros((h, w), np.float32)
    # On the floor beside the case: a shadow that touches a part of its own grey joins it
    # (a limit of colour regions, see docs/RESULTS.md).
    cv2.ellipse(blot, (int(0.12 * w), int(0.8 * h)), (int(0.08 * w), int(0.04 * h)), 0, 0, 360,
                1.0, -1)
    blot = cv2.GaussianBlur(blot, (0, 0), 9)
    paper = np.abs(shadowed - shadowed[3, 3]).max(axis=2) < 10
    shadowed[paper] *= (1.0 - 0.35 * blot[paper])[:, None]
    plan = decode_drawing(_png(np.clip(shadowed, 0, 255).astype(np.uint8)), TASK)
    assert (plan["components"], plan["colors"]) == (flat["components"], flat["colors"])


def test_a_dark_blueprint_is_a_drawing(drawing):
    rgb, flat = drawing
    paper = np.abs(rgb.astype(np.int16) - rgb[3, 3]).max(axis=2) < 10
    blue = rgb.copy()
    blue[paper] = (18, 52, 110)
    plan = decode_drawing(_png(blue), TASK)
    assert len(plan["components"]) == len(flat["components"])


def test_noise_and_a_blank_page_are_still_refused():
    rng = np.random.default_rng(3)
    noise = rng.integers(0, 256, (600, 800, 3), dtype=np.uint8)
    for picture, words in ((noise, "noise"), (np.full((600, 800, 3), 236, np.uint8), "blank")):
        with pytest.raises(DecodeFailed, match=words):
            decode_drawing(_png(picture), TASK)


@pytest.mark.parametrize("turns", [1, 3])
def test_a_sideways_explode_comes_off_along_its_axis_base_last(drawing, turns):
    rgb, flat = drawing
    sideways = np.ascontiguousarray(np.rot90(rgb, turns))  # the stack now runs across the page
    plan = decode_drawing(_png(sideways), TASK)
    assert plan["components"] == flat["components"]  # lid first, the case last, either way
