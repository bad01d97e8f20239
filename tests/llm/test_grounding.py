"""A grounding model's own shapes of a point (app/llm/grounding.py): understood, not re-asked,
and every change named in the trace."""

from __future__ import annotations

import json
import random

import numpy as np
import pytest
from test_noisy_answers import OneShot, _frame

from app.bench.fake_answers import reshaped
from app.llm.base import ModelOptions
from app.llm.grounding import understood
from app.llm.recorder import ModuleCaller, Prompt
from app.llm.registry import Registry
from app.pipeline.schemas import Keypoint

BOX = [200, 100, 240, 180]


@pytest.mark.parametrize("answer, point, box", [
    ({"bbox": BOX, "label": "lid"}, [220, 140], BOX),
    ({"point": [220, 140], "name": "lid"}, [220, 140], None),
    ({"x": 220, "y": 140, "label": "lid"}, [220, 140], None),
    ({"points": [[220, 140], [10, 10]], "label": "lid"}, [220, 140], None),
    ({"center": {"x": 220, "y": 140}, "object": "lid"}, [220, 140], None),
    ({"Bounding Box": {"xmin": 200, "ymin": 100, "xmax": 240, "ymax": 180}}, [220, 140], BOX),
    ({"box": {"x": 200, "y": 100, "width": 40, "height": 80}, "label": "lid"}, [220, 140],
     BOX),
    ({"bbox_2d": [[200, 100], [240, 180]], "label": "lid"}, [220, 140], BOX),
])
def test_each_common_shape_gives_the_point_and_box(answer, point, box) -> None:
    value, repairs = understood(answer)
    assert value["point_2d"] == point and value.get("bbox_2d") == box
    assert isinstance(value["label"], str) and repairs  # every change is said
    Keypoint.model_validate(value)


def test_the_schemas_own_shape_is_left_alone_and_unreadable_ones_are_refused_later() -> None:
    good = {"point_2d": [220, 140], "bbox_2d": BOX, "label": "lid"}
    assert understood(good) == (good, [])
    odd, _ = understood({"where": "top left", "label": "lid"})
    with pytest.raises(ValueError):
        Keypoint.model_validate(odd)


def test_a_model_that_answers_y_first_says_so_in_its_options() -> None:
    value, repairs = understood({"box_2d": [100, 200, 180, 240], "label": "lid"}, order="yx")
    assert value["bbox_2d"] == BOX and value["point_2d"] == [220, 140]
    assert any("x before y" in r for r in repairs)
    assert understood({"label": "lid"}, order="yx") == ({"label": "lid"}, [])


def test_a_reshaped_answer_costs_no_re_ask_and_the_trace_names_the_change() -> None:
    answers = [reshaped({"point_2d": [500, 250], "bbox_2d": [450, 200, 550, 300],
                         "label": "lid"}, random.Random(seed)) for seed in range(12)]
    provider = OneShot([json.dumps(a) for a in answers])
    rows: list[dict] = []
    caller = ModuleCaller(registry=Registry([provider], options={
        "fake": ModelOptions(coords="norm1000").model_dump()}), sink=lambda r: rows.append(r) or 1)
    for _ in answers:
        kp = caller.call(module="perception", model_id="fake:m", schema=Keypoint,
                         prompt=Prompt("p.md", "1", "find it"), images=[_frame()])
        assert np.allclose(kp.point_2d, (320.0, 120.0))
    assert len(rows) == len(answers)  # one attempt each: nothing was asked twice
    assert all(r["ok"] and r["repairs"] for r in rows)
