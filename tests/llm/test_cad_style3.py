"""The third drawing set (held out; tests/cad_style3) and what the decoder must do on drawings it
was not tuned on: touching copies, the base decision, text in the drawing, unreadable pictures.

The 4000 px decode time is a benchmark, not a test (docs/RESULTS.md, "Drawing decoder")."""

from __future__ import annotations

import importlib.util
import io
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from ocr_support import require_ocr  # noqa: F401  (a fixture, used by name)
from PIL import Image

from app.errors import DecodeFailed
from app.jobs.cad_eval import evaluate_dir
from app.llm.symbolic.drawing import ocr
from app.llm.symbolic.drawing.vocab import family_for
from app.llm.symbolic.goal import decode_drawing

STYLE2 = Path(__file__).resolve().parents[1] / "cad_style2"
STYLE3 = Path(__file__).resolve().parents[1] / "cad_style3"


def _generator():
    spec = importlib.util.spec_from_file_location("style3", STYLE3 / "generate.py")
    gen = importlib.util.module_from_spec(spec)
    sys.modules["style3"] = gen  # dataclasses look their module up while being built
    spec.loader.exec_module(gen)
    return gen


GEN = _generator()


def _png(img: Image.Image | np.ndarray) -> bytes:
    if isinstance(img, np.ndarray):
        img = Image.fromarray(img)
    out = io.BytesIO()
    img.save(out, "PNG")
    return out.getvalue()


def _sheet(product, view="iso_left", text="none", size=(1200, 900), paper="white", seed=5):
    """One drawing of a product in the third set's style, as PNG bytes."""
    import random

    sheet = GEN.Sheet("t", "t", view, size, paper, text)
    img, _ = GEN.render(sheet, product, random.Random(seed))
    return _png(img)


@pytest.mark.usefixtures("require_ocr")
def test_the_third_set_scores_at_least_0_9_with_no_drawing_below_0_7():
    rows = evaluate_dir(STYLE3)
    assert len(rows) >= 12
    scores = {r["image"]: r["score"] for r in rows}
    mean = sum(scores.values()) / len(scores)
    assert mean >= 0.9, scores
    assert min(scores.values()) >= 0.7, {k: v for k, v in scores.items() if v < 0.7}


def test_the_committed_third_set_is_what_its_generator_makes():
    products = GEN.products()
    stems = set()
    for sheet in GEN.SHEETS:
        stored = json.loads((STYLE3 / f"{sheet.stem}.json").read_text())
        assert stored == GEN.truth(sheet, products[sheet.product])
        suffix = ".jpg" if sheet.jpeg else ".png"
        assert (STYLE3 / f"{sheet.stem}{suffix}").exists()
        stems.add(sheet.stem)
    assert 12 <= len(stems) <= 18
    sizes = [max(s.size) for s in GEN.SHEETS]
    assert min(sizes) <= 800 and max(sizes) == 4000


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8])
def test_touching_copies_are_counted(n):
    cells = GEN._row("cell", "green", (0.06, 0.16, 0.09), n, 0.06, 1)
    width = 0.06 * n + 0.04
    product = GEN.Product("Pack", "Disassemble the battery pack", [
        GEN.Part("case", "gray", (width, 0.22, 0.06), (0, 0, 0), 0), *cells,
        GEN.Part("lid", "blue", (width, 0.22, 0.015), (0, 0, 0.15), 2)])
    plan = decode_drawing(_sheet(product, size=(1400, 1000)), product.task)
    assert plan["components"] == ["lid", *["cell"] * n, "case"]
    assert plan["colors"] == ["blue", *["green"] * n, "gray"]
    assert plan["disassembly_steps"] == ["Remove the blue lid", *["Remove the green cell"] * n]


@pytest.mark.parametrize("view", ["trimetric", "high", "planometric"])
def test_a_grid_of_touching_copies_is_counted_in_other_views(view):
    cells = GEN._grid("cell", "orange", (0.08, 0.12, 0.08), 3, 2, 0.05, 1)
    product = GEN.Product("Tray", "Disassemble the battery tray", [
        GEN.Part("case", "silver", (0.30, 0.28, 0.05), (0, 0, 0), 0), *cells])
    plan = decode_drawing(_sheet(product, view=view), product.task)
    assert plan["components"] == ["cell"] * 6 + ["case"], plan


def test_legs_at_the_bottom_are_not_a_base():
    product = GEN.products()["stool"]
    plan = decode_drawing(_sheet(product, size=(1000, 1200)), product.task)
    assert plan["components"] == ["seat", "leg", "leg", "leg", "leg"]
    # Every part comes off: nothing is left standing as a base.
    assert len(plan["disassembly_steps"]) == 5
    assert "Leave the" not in " ".join(plan["safety_notes"])


def test_a_wide_part_under_the_legs_is_the_base():
    # The second set's stool stands on a pallet: that one is a base.
    plan = decode_drawing((STYLE2 / "stool_cabinet.png").read_bytes(), "Disassemble the stool")
    assert plan["components"][-1] == "base" and plan["colors"][-1] == "brown"
    assert len(plan["disassembly_steps"]) == len(plan["components"]) - 1


def test_the_task_word_picks_the_family_vocabulary():
    assert family_for("Disassemble the laptop").word("cover") == "keyboard"
    assert family_for("Take the stool apart").word("slender") == "leg"
    assert family_for("Disassemble the power bank").word("box") == "cell"
    assert family_for("Disassemble it", "NOTEBOOK COMPUTER").name == "laptop"  # drawing's title
    assert family_for("Disassemble it").name == "default"


@pytest.mark.usefixtures("require_ocr")
def test_a_parts_list_names_what_the_shape_cannot():
    # A phone's top plate is a "lid" by shape; its parts list calls it a screen. Without
    # words, a phone's usual build (stacks.py) names it a screen too.
    product = GEN.products()["phone"]
    plan = decode_drawing(_sheet(product, view="trimetric", text="list"), product.task)
    assert plan["components"] == ["screen", "battery", "board", "case"]
    without_text = decode_drawing(_sheet(product, view="trimetric"), product.task)
    assert without_text["components"] == ["screen", "battery", "board", "case"]


def test_without_ocr_the_decoder_still_works_and_says_so(monkeypatch):
    monkeypatch.setenv("ACTFLEX_OCR", "0")
    ocr.tesseract.cache_clear()
    try:
        product = GEN.products()["pack4"]
        plan = decode_drawing(_sheet(product, text="list", size=(1400, 1000)), product.task)
    finally:
        monkeypatch.delenv("ACTFLEX_OCR")
        ocr.tesseract.cache_clear()
    assert plan["components"] == ["lid", "cell", "cell", "cell", "cell", "case"]
    assert any("tesseract" in note for note in plan["pre_disassembly_checklist"])


def _decode_failure(data: bytes) -> str:
    with pytest.raises(DecodeFailed) as info:
        decode_drawing(data, "Disassemble the product")
    assert info.value.reason == "decode_failed"
    return str(info.value)


def test_a_one_pixel_image_is_decode_failed_not_an_index_error():
    assert "1x1" in _decode_failure(_png(np.zeros((1, 1, 3), np.uint8)))


def test_a_blank_page_is_decode_failed():
    assert "blank" in _decode_failure(_png(np.full((900, 1200, 3), (246, 240, 222), np.uint8)))


def test_noise_everywhere_is_decode_failed():
    rng = np.random.default_rng(7)
    # Photo-like: texture and lighting everywhere, no plain paper at the border.
    noise = rng.normal(0, 1, (90, 120, 3))
    texture = np.array(Image.fromarray(((noise - noise.min()) / np.ptp(noise) * 255)
                                       .astype(np.uint8)).resize((1200, 900)), float)
    yy, xx = np.mgrid[0:900, 0:1200]
    light = (120 + 60 * np.sin(xx / 90.0) * np.cos(yy / 70.0))[..., None]
    photo = np.clip(0.6 * texture + light - 40, 0, 255).astype(np.uint8)
    assert "noise" in _decode_failure(_png(photo))


def test_line_art_without_fills_is_a_drawing_of_outlined_parts():
    img = Image.new("RGB", (1200, 900), "white")
    from PIL import ImageDraw

    draw = ImageDraw.Draw(img)
    for k in range(3):  # three outlined boxes, no fills
        x, y = 400, 120 + 250 * k
        draw.polygon([(x, y + 60), (x + 200, y), (x + 400, y + 60), (x + 200, y + 120)],
                     outline=(0, 0, 0), width=3)
        draw.line([(x, y + 60), (x, y + 140), (x + 200, y + 200), (x + 400, y + 140),
                   (x + 400, y + 60)], fill=(0, 0, 0), width=3)
        draw.line([(x + 200, y + 120), (x + 200, y + 200)], fill=(0, 0, 0), width=3)
    plan = decode_drawing(_png(img), "Disassemble the product")
    assert len(plan["components"]) == 3  # three closed outlines, each a white part
    assert set(plan["colors"]) == {"white"}


@pytest.fixture(scope="module")
def server(server_factory):
    return server_factory(ACTFLEX_WORKERS="0")


def test_the_api_refuses_a_tiny_image_with_422_not_500(server):
    tiny = _png(np.zeros((1, 1, 3), np.uint8))
    small = _png(np.full((48, 48, 3), 255, np.uint8))  # passes intake, too small to decode
    with server.client() as c:
        job = c.post("/api/jobs", data={"task": "Disassemble the battery pack"},
                     files={"cad_image": ("x.png", tiny, "image/png")})
        decode = c.post("/api/cad/decode", data={"task": "x"},
                        files={"image": ("x.png", tiny, "image/png")})
        decode_small = c.post("/api/cad/decode", data={"task": "x"},
                              files={"image": ("x.png", small, "image/png")})
    assert job.status_code == 422 and "too small" in job.json()["detail"], job.text
    assert decode.status_code == 422 and "too small" in decode.json()["detail"], decode.text
    assert decode_small.status_code == 422, decode_small.text
    assert decode_small.json()["reason"] == "decode_failed"
