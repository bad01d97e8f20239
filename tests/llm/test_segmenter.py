"""The learned part finder: its training labels, its sheets, how it turns classes into parts,
and what the shipped network finds on sheets of a seed it was not trained on."""

from __future__ import annotations

import numpy as np
import pytest

from app.llm.symbolic import goal
from app.llm.symbolic.drawing import segmenter
from app.llm.symbolic.drawing.learn.check import check, sheet_figures
from app.llm.symbolic.drawing.learn.sheets import SIDE, make_sheet
from app.llm.symbolic.drawing.learn.train import BORDER, INSIDE, labels_of


def test_a_border_is_where_two_parts_touch_not_where_a_part_meets_paper():
    ids = np.zeros((20, 30), np.int32)
    ids[5:15, 2:10] = 1
    ids[5:15, 10:18] = 2  # touching part 1 along x = 9 | 10
    ids[5:15, 22:28] = 3  # alone on the paper
    labels = labels_of(ids)
    assert set(np.unique(labels[:, 9:11][5:15])) == {BORDER}
    assert (labels[5:15, 2:9] == INSIDE).all() and (labels[5:15, 11:18] == INSIDE).all()
    assert (labels[5:15, 22:28] == INSIDE).all()
    assert (labels[ids == 0] == 0).all()


def test_insides_cut_at_a_border_are_parts_and_specks_are_not():
    cls = np.zeros((100, 100), np.uint8)
    cls[10:60, 10:40] = INSIDE
    cls[10:60, 42:80] = INSIDE
    cls[10:60, 40:42] = BORDER
    cls[90:92, 90:92] = INSIDE  # 4 px: a speck
    ids = segmenter.instance_map(cls)
    assert sorted(np.unique(ids)) == [0, 1, 2]
    assert (ids[10:60, 40:42] > 0).all()  # the border is given to the parts beside it
    assert ids[30, 20] != ids[30, 60]


def test_sheets_are_reproducible_and_only_parts_have_ids():
    a_img, a_ids = make_sheet(np.random.default_rng(5))
    b_img, b_ids = make_sheet(np.random.default_rng(5))
    assert np.array_equal(a_img, b_img) and np.array_equal(a_ids, b_ids)
    assert max(a_img.shape[:2]) == SIDE and a_img.shape[:2] == a_ids.shape
    assert a_ids.max() >= 1


def test_the_figures_of_a_sheet_see_a_merge():
    ids = np.zeros((10, 10), np.int32)
    ids[:, :5], ids[:, 5:] = 1, 2
    assert sheet_figures(ids, ids) == (True, 1.0)
    same, iou = sheet_figures(ids, (ids > 0).astype(np.int32))  # two parts found as one
    assert not same and iou == pytest.approx(0.5)


def test_the_shipped_network_finds_the_parts_of_sheets_it_never_saw():
    figures = check(count=12, seed=7)  # training used seed 0
    # Each true part's overlap with the part found over it: about 0.45 for the shipped
    # network (copies merged and specks cost most); an untrained one finds nothing.
    assert figures["mean_iou"] >= 0.35, figures


def test_the_rule_based_finder_is_still_a_setting_away(monkeypatch):
    from test_cad_speed import _two_boxes

    monkeypatch.setenv("ACTFLEX_DECODER", "rules")
    plan = goal.decode_drawing(_two_boxes(), "Disassemble the product")
    assert plan["components"] == ["lid", "base"]


def test_the_model_file_is_small():
    assert segmenter.MODEL.stat().st_size < 20e6


def _blob(rgb: np.ndarray, mask: np.ndarray):
    from app.llm.symbolic.drawing.parts import describe_mask

    return describe_mask(rgb, mask)


def test_the_network_drops_solid_non_parts_and_adds_what_the_rules_missed():
    from app.llm.symbolic.drawing.combine import combine
    from app.llm.symbolic.drawing.parts import Found

    rgb = np.full((120, 200, 3), 250, np.uint8)
    rgb[10:50, 10:90] = (200, 30, 30)  # a red part both finders see
    rgb[70:110, 10:60] = (30, 90, 200)  # a blue part the rules missed
    rgb[70:90, 100:190] = (20, 20, 20)  # a black toolbar strip the rules took for a part
    rgb[10:50, 120:190] = (245, 245, 245)  # a white lid on white paper, outlined
    rgb[10, 120:190] = rgb[49, 120:190] = rgb[10:50, 120] = rgb[10:50, 189] = (20, 20, 20)
    boxes = {"red": (slice(10, 50), slice(10, 90)), "strip": (slice(70, 90), slice(100, 190)),
             "lid": (slice(10, 50), slice(120, 190))}
    masks = []
    for box in boxes.values():
        mask = np.zeros((120, 200), bool)
        mask[box] = True
        masks.append(mask)
    rules = Found([_blob(rgb, m) for m in masks], noise=1.0, ink=0.3, solid=0.9)
    ids = np.zeros((120, 200), np.int32)
    ids[10:50, 10:90], ids[70:110, 10:60] = 1, 2  # the network misses the faint lid
    found = combine(rgb, rules, ids)
    assert sorted(b.bbox for b in found.blobs) == [(10, 10, 90, 50), (10, 70, 60, 110),
                                                   (120, 10, 190, 50)]
    assert sorted(b.color for b in found.blobs) == ["blue", "red", "white"]
