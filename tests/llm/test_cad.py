"""Exploded-view drawings: rendering, decoding them back from pixels, and the paper's rubric."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from ocr_support import require_ocr  # noqa: F401  (a fixture, used by name)
from PIL import Image

from app.errors import BadInput, DecodeFailed
from app.llm.symbolic.goal import decode_drawing
from app.pipeline.schemas import Plan
from app.sim.cad import cad_ground_truth, render_exploded, write_drawing
from app.sim.cad_eval import rubric_score
from app.sim.products import SB, PartSpec, ProductSpec

TASK = "Disassemble the battery pack"
SB_STEPS = ["Remove the blue lid", "Remove the green cell"]


def double_battery() -> ProductSpec:
    """Two cells side by side on a case, one lid over both (like the paper's DB)."""
    case_h, cell_h, lid_h = 0.06, 0.05, 0.015
    cell = dict(name="cell", type="cell", color="green", size=(0.13, 0.16, cell_h))
    return ProductSpec(name="DB2", title="Double-battery pack", parts=[
        PartSpec(id="case", name="case", type="case", color="gray", size=(0.30, 0.20, case_h),
                 position=(0, 0, case_h / 2)),
        PartSpec(id="cell_1", **cell, position=(-0.07, 0, case_h + cell_h / 2), rests_on=["case"]),
        PartSpec(id="cell_2", **cell, position=(0.07, 0, case_h + cell_h / 2), rests_on=["case"]),
        PartSpec(id="lid", name="lid", type="lid", color="blue", size=(0.28, 0.18, lid_h),
                 position=(0, 0, case_h + cell_h + lid_h / 2), rests_on=["cell_1", "cell_2"]),
    ])


def png(array: np.ndarray) -> bytes:
    out = io.BytesIO()
    Image.fromarray(array).save(out, "PNG")
    return out.getvalue()


def test_render_is_a_png_of_the_requested_size():
    data = render_exploded(SB, width=800, height=600)
    img = Image.open(io.BytesIO(data))
    assert img.format == "PNG" and img.size == (800, 600)
    pixels = np.asarray(img.convert("RGB"))
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 10  # something was drawn


def test_unknown_view_is_rejected():
    with pytest.raises(ValueError):
        render_exploded(SB, view="sideways")


def test_ground_truth_lists_parts_top_first_with_the_base_last():
    truth = cad_ground_truth(SB)
    assert truth["components"] == ["lid", "cell", "case"]
    assert truth["colors"] == ["blue", "green", "gray"]
    assert truth["order"] == SB.removal_order() == ["lid", "cell"]
    assert truth["base"] == "case"


def test_write_drawing_writes_png_and_truth(tmp_path):
    png_path, json_path = write_drawing(SB, tmp_path, view="front")
    assert png_path.name == "SB.png" and json_path.name == "SB.json"
    assert Image.open(png_path).size == (1024, 768)
    assert json.loads(json_path.read_text())["components"] == ["lid", "cell", "case"]


@pytest.mark.parametrize("kw", [
    {},
    {"background": "#e8f0ff"},
    {"background": "gradient"},
    {"view": "front"},
    {"view": "perspective", "background": "gradient:#fff8e0,#c0c8d8"},
    {"labels": False, "width": 1280, "height": 720},
], ids=["isometric", "tinted", "gradient", "front", "perspective", "no-labels-16x9"])
def test_decoder_reads_the_sb_drawing(kw):
    plan = Plan.model_validate(decode_drawing(render_exploded(SB, **kw), TASK))
    assert plan.components == ["lid", "cell", "case"]
    assert plan.colors == ["blue", "green", "gray"]
    assert plan.disassembly_steps == SB_STEPS
    assert plan.title == f"Disassembly plan: {TASK}"


def test_decoder_survives_jpeg_compression():
    out = io.BytesIO()
    Image.open(io.BytesIO(render_exploded(SB))).convert("RGB").save(out, "JPEG", quality=40)
    assert decode_drawing(out.getvalue(), TASK)["disassembly_steps"] == SB_STEPS


@pytest.mark.parametrize("view", ["isometric", "front"])
def test_side_by_side_cells_become_two_steps(view):
    plan = decode_drawing(render_exploded(double_battery(), view=view), TASK)
    assert plan["components"] == ["lid", "cell", "cell", "case"]
    assert plan["colors"] == ["blue", "green", "green", "gray"]
    assert plan["disassembly_steps"] == ["Remove the blue lid", "Remove the green cell",
                                         "Remove the green cell"]


def test_names_follow_the_task():
    # Without labels in the drawing, the task's product word picks the vocabulary.
    plan = decode_drawing(render_exploded(SB, labels=False), "take the toy apart")
    assert plan["components"] == ["lid", "block", "base"]
    assert plan["disassembly_steps"] == ["Remove the blue lid", "Remove the green block"]


@pytest.mark.usefixtures("require_ocr")
def test_labels_in_the_drawing_outrank_the_task():
    # The drawing says "cell" and "case" next to its parts; that beats the toy vocabulary.
    plan = decode_drawing(render_exploded(SB), "take the toy apart")
    assert plan["components"] == ["lid", "cell", "case"]


@pytest.mark.parametrize("colour", [(255, 255, 255), (232, 240, 255)])
def test_blank_image_raises_decode_failed(colour):
    with pytest.raises(DecodeFailed):
        decode_drawing(png(np.full((768, 1024, 3), colour, np.uint8)), TASK)


def test_a_lone_part_leaves_nothing_to_remove():
    img = np.full((768, 1024, 3), 255, np.uint8)
    img[300:500, 300:700] = (40, 170, 60)
    with pytest.raises(DecodeFailed):
        decode_drawing(png(img), TASK)


def test_not_an_image_is_bad_input():
    with pytest.raises(BadInput):
        decode_drawing(b"definitely not a png", TASK)


def test_rubric_scores():
    truth = cad_ground_truth(SB)
    assert rubric_score(["lid", "cell", "case"], ["blue", "green", "gray"], truth) == 1.0
    # Names are normalised: colour words, numbers, case and plurals do not matter.
    assert rubric_score(["Blue Lid", "cell 1", "Case"], ["blue", "green", "grey"], truth) == 1.0
    # Wrong colour on the cell: 2 + 1 + 2 of 6.
    assert rubric_score(["lid", "cell", "case"], ["blue", "red", "gray"], truth) == 5 / 6
    # Missing case (-0.25) and a hallucinated screw (-0.5): (2 + 2 - 0.25 - 0.5) / 6.
    assert rubric_score(["lid", "cell", "screw"], ["blue", "green", "silver"], truth) == \
        pytest.approx(3.25 / 6)
    # Nothing right: three missing, one hallucinated.
    assert rubric_score(["robot"], ["orange"], truth) == pytest.approx((-0.5 - 0.75) / 6)


def test_rubric_scores_the_decoder_on_its_own_drawings():
    product = double_battery()
    plan = decode_drawing(render_exploded(product), TASK)
    assert rubric_score(plan["components"], plan["colors"], cad_ground_truth(product)) == 1.0
