"""Symbolic perception on synthetic camera images: segmentation, locate, HSV gradient refine."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from app.errors import PartNotFound
from app.llm.symbolic.matching import match
from app.llm.symbolic.perception import locate
from app.pipeline.refine import refine_keypoint
from app.pipeline.schemas import Keypoint, Matching
from app.vision.segment import blobs, color_mask

H, W = 480, 640
CASE = (160, 130, 480, 350)  # u0, v0, u1, v1 (exclusive)
LID = (180, 150, 460, 330)
CELL = (40, 380, 150, 450)  # a loose green cell next to the product
BOLT = (560, 60, 572, 72)
LID_CENTRE = ((LID[0] + LID[2] - 1) / 2, (LID[1] + LID[3] - 1) / 2)


def _paint(img: np.ndarray, box: tuple[int, int, int, int], rgb: tuple[int, int, int],
           shade: tuple[float, float]) -> None:
    """Fill a box with a colour under a left-to-right brightness gradient (lighting)."""
    u0, v0, u1, v1 = box
    g = np.linspace(shade[0], shade[1], u1 - u0)[None, :, None]
    img[v0:v1, u0:u1] = np.asarray(rgb, float)[None, None, :] * g


def scene(seed: int = 0) -> np.ndarray:
    """A beige table with a gray case under a blue lid, a green cell and a red bolt, plus noise."""
    rng = np.random.default_rng(seed)
    img = np.zeros((H, W, 3), float)
    _paint(img, (0, 0, W, H), (215, 200, 170), (0.85, 1.05))
    _paint(img, CASE, (110, 110, 115), (0.9, 1.1))
    _paint(img, LID, (40, 80, 200), (0.7, 1.0))
    _paint(img, CELL, (40, 170, 60), (0.8, 1.0))
    _paint(img, BOLT, (200, 40, 40), (1.0, 1.0))
    img[200:204, 300:304] = 255  # a specular highlight on the lid
    img += rng.normal(0, 4, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def inside(box: tuple[int, int, int, int], p: tuple[float, float], margin: float = 0) -> bool:
    return box[0] + margin <= p[0] < box[2] - margin and box[1] + margin <= p[1] < box[3] - margin


def test_color_mask_finds_the_lid_despite_shading_noise_and_a_highlight() -> None:
    m = color_mask(scene(), "blue")
    u0, v0, u1, v1 = LID
    assert m[v0:v1, u0:u1].mean() > 0.99
    assert m.sum() - m[v0:v1, u0:u1].sum() < 20
    (b,) = blobs(m, 150)
    assert b.bbox == LID and b.rectangularity > 0.97 and b.solidity > 0.97


def test_color_mask_accepts_synonyms_and_rgb_order() -> None:
    img = scene()
    assert (color_mask(img, "Grey") == color_mask(img, "gray")).all()
    # RGB order matters: the red bolt must not show up as blue (it would in BGR order).
    assert not color_mask(img, "blue")[BOLT[1]:BOLT[3], BOLT[0]:BOLT[2]].any()
    assert color_mask(img, "red")[BOLT[1]:BOLT[3], BOLT[0]:BOLT[2]].mean() > 0.9


def test_locate_lid_gives_its_centre_and_box() -> None:
    kp = Keypoint(**locate(scene(), {"name": "lid", "color": "blue", "type": "lid"}))
    assert kp.label == "lid"
    assert np.hypot(kp.point_2d[0] - LID_CENTRE[0], kp.point_2d[1] - LID_CENTRE[1]) < 3
    assert kp.bbox_2d == tuple(float(c) for c in LID)


def _perspective_lid() -> tuple[np.ndarray, np.ndarray]:
    """A lid seen obliquely: a trapezoid top face and a darker front face; and its true centre."""
    rng = np.random.default_rng(3)
    img = np.zeros((H, W, 3), float)
    _paint(img, (0, 0, W, H), (215, 200, 170), (0.9, 1.0))
    top = np.array([(200, 150), (430, 158), (480, 330), (170, 318)], np.int32)
    front = np.array([(170, 318), (480, 330), (480, 352), (170, 338)], np.int32)
    cv2.fillConvexPoly(img, front, (26, 52, 130))
    cv2.fillConvexPoly(img, top, (40, 80, 200))
    img = np.clip(img + rng.normal(0, 3, img.shape), 0, 255).astype(np.uint8)
    a, b, c, d = (np.append(q, 1.0) for q in top.astype(float))
    x = np.cross(np.cross(a, c), np.cross(b, d))
    return img, x[:2] / x[2]


def test_locate_and_refine_use_the_perspective_centre_of_the_top_face() -> None:
    img, centre = _perspective_lid()
    kp = locate(img, {"name": "lid", "color": "blue", "type": "lid"})
    assert np.hypot(*(np.array(kp["point_2d"]) - centre)) < 1.5
    m = color_mask(img, "blue")
    vs, us = np.nonzero(m)
    assert np.hypot(us.mean() - centre[0], vs.mean() - centre[1]) > 5  # what a centroid gives
    for start in [(185.0, 250.0), (320.0, 345.0), kp["point_2d"]]:  # left edge, front face
        got = refine_keypoint(img, start, "blue", bbox=kp["bbox_2d"])
        assert np.hypot(*(np.array(got) - centre)) < 1.5, start


def test_locate_case_around_the_lid_lands_on_the_visible_rim() -> None:
    img = scene()
    kp = locate(img, {"name": "case", "color": "gray", "type": "case"})
    u, v = kp["point_2d"]
    # The centroid of the ring is under the lid; the grip point must be on gray pixels.
    assert color_mask(img, "gray")[int(round(v)), int(round(u))]
    assert inside(CASE, (u, v)) and not inside(LID, (u, v))


def test_locate_prefers_the_rectangular_part_over_clutter() -> None:
    img = scene()
    # A ragged green cable larger in pixels than nothing else, but not a rectangle.
    vv, uu = np.mgrid[0:H, 0:W]
    cable = (np.abs(vv - (40 + 25 * np.sin(uu / 15.0))) < 4) & (uu > 150) & (uu < 520)
    img[cable] = (40, 170, 60)
    kp = locate(img, {"name": "cell", "color": "green", "type": "cell"})
    assert inside(CELL, kp["point_2d"], margin=10)


def test_locate_ignores_a_same_colour_region_cut_by_the_image_edge() -> None:
    """The robot's silver links reach into the top of the view; the silver battery is whole."""
    img = scene()
    _paint(img, (260, 0, 360, 100), (180, 180, 185), (0.95, 1.0))  # larger, and rectangular
    battery = (40, 380, 120, 430)
    _paint(img, battery, (180, 180, 185), (0.95, 1.0))
    kp = locate(img, {"name": "battery", "color": "silver", "type": "cell"})
    assert inside(battery, kp["point_2d"], margin=5)


def test_locate_missing_colour_raises_with_what_it_saw() -> None:
    with pytest.raises(PartNotFound) as err:
        locate(scene(), {"name": "cover", "color": "purple"})
    assert "purple" in str(err.value) and "pixels" in str(err.value)
    assert err.value.reason == "part_not_found"


def test_locate_without_colour_falls_back_to_saturated_foreground() -> None:
    kp = locate(scene(), {"name": "lid"})
    assert inside(LID, kp["point_2d"], margin=20)


@pytest.mark.parametrize("start", [
    (LID[0], LID_CENTRE[1] + 40),  # on the left contour
    (LID[2] - 1, LID[1]),  # the top-right corner
    (LID[0] - 6, LID[3] + 4),  # just off the bottom-left corner, on the case
    (LID_CENTRE[0] + 30, LID[1] - 12),  # above the top edge
])
def test_refine_moves_a_contour_point_into_the_centre(start: tuple[float, float]) -> None:
    u, v = refine_keypoint(scene(), start, "blue")
    assert inside(LID, (u, v), margin=40)
    assert np.hypot(u - LID_CENTRE[0], v - LID_CENTRE[1]) < 6


def test_refine_jumps_from_far_off_to_the_nearest_part_of_that_colour() -> None:
    u, v = refine_keypoint(scene(), (620.0, 460.0), "blue")
    assert np.hypot(u - LID_CENTRE[0], v - LID_CENTRE[1]) < 6


def test_refine_uses_a_box_that_cuts_the_part_as_a_hint_not_a_fence() -> None:
    box = (LID[0], LID[1], LID[0] + 60, LID[1] + 60)  # a model's box over one corner only
    u, v = refine_keypoint(scene(), (LID[0], LID[1]), "blue", bbox=box)
    assert np.hypot(u - LID_CENTRE[0], v - LID_CENTRE[1]) < 6  # the centre of the whole lid


def test_refine_off_the_colour_takes_the_region_inside_the_box() -> None:
    img = scene()
    img[355:375, 170:230] = (40, 170, 60)  # a green strip nearer the point than the cell
    box = (CELL[0] - 5, CELL[1] - 5, CELL[2] + 5, CELL[3] + 5)
    # A point on the table off every green: the box says the cell, not the nearer strip.
    u, v = refine_keypoint(img, (160.0, 365.0), "green", bbox=box)
    assert inside(CELL, (u, v), margin=0)
    u, v = refine_keypoint(img, (160.0, 365.0), "green")  # without the box: the nearest
    assert 170 <= u < 230 and 355 <= v < 375


def test_refine_picks_the_part_it_started_on_among_two() -> None:
    img = scene()
    img[380:450, 200:310] = (40, 170, 60)  # a second cell
    u, v = refine_keypoint(img, (CELL[2] - 1, CELL[1] + 5), "green")
    assert inside(CELL, (u, v), margin=15)


def test_match_reports_visible_and_missing_parts() -> None:
    out = Matching(**match(scene(), [{"name": "lid", "color": "blue"},
                                     {"name": "cell", "color": "green"},
                                     {"name": "board", "color": "purple"},
                                     {"name": "case", "color": "grey"}]))
    assert out.present == ["lid", "cell", "case"] and out.missing == ["board"]


def test_refine_without_colour_uses_saturation_and_keeps_point_when_nothing_matches() -> None:
    u, v = refine_keypoint(scene(), (LID[0], LID_CENTRE[1]), "")
    assert np.hypot(u - LID_CENTRE[0], v - LID_CENTRE[1]) < 6
    assert refine_keypoint(scene(), (10.0, 20.0), "purple") == (10.0, 20.0)


def test_with_heights_the_part_on_top_wins_over_a_larger_one_below():
    rgb = np.full((120, 200, 3), (225, 215, 195), np.uint8)
    rgb[20:90, 10:90] = (40, 170, 60)  # a bigger green cell, low
    rgb[30:85, 130:190] = (40, 170, 60)  # a smaller green cell, stacked higher
    heights = np.zeros((120, 200), np.float32)
    heights[20:90, 10:90] = 0.06
    heights[30:85, 130:190] = 0.11
    target = {"name": "cell", "color": "green", "type": "cell"}
    assert locate(rgb, target)["point_2d"][0] < 90  # by fit alone: the bigger one
    assert locate(rgb, target, heights=heights)["point_2d"][0] > 130  # on top
