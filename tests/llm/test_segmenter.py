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
    assert figures["mean_iou"] >= 0.75, figures
    assert figures["count_exact"] >= 0.5, figures


def test_the_rule_based_finder_is_still_a_setting_away(monkeypatch):
    from test_cad_speed import _two_boxes

    monkeypatch.setenv("ACTFLEX_DECODER", "rules")
    plan = goal.decode_drawing(_two_boxes(), "Disassemble the product")
    assert plan["components"] == ["lid", "base"]


def test_the_model_file_is_small():
    assert segmenter.MODEL.stat().st_size < 20e6
