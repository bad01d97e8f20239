"""What keeps the drawing decoder fast, checked by behaviour rather than by the clock (the
machine is shared; the CPU figures are in docs/RESULTS.md, "Drawing decoder"): a large PNG is
read at reduced size, a drawing without text never reaches the OCR engine, and the engine is
loaded once per process and reads what the tesseract program reads."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from ocr_support import require_ocr  # noqa: F401  (a fixture, used by name)
from test_cad_style3 import GEN, _sheet

from app.llm.symbolic import goal
from app.llm.symbolic.drawing import ocr


def _two_boxes(scale: float = 1.0) -> bytes:
    """A drawing with no text at all: a blue plate above a grey box, outlined, as PNG."""
    img = np.full((768, 1024, 3), 255, np.uint8)

    def box(x: int, y: int, w: int, h: int, d: int, rgb: tuple[int, int, int]) -> None:
        front = np.array([[x, y], [x + w, y], [x + w, y + h], [x, y + h]], np.int32)
        top = np.array([[x, y], [x + w, y], [x + w + d, y - d], [x + d, y - d]], np.int32)
        side = np.array([[x + w, y], [x + w, y + h], [x + w + d, y + h - d],
                         [x + w + d, y - d]], np.int32)
        cv2.fillPoly(img, [front], rgb)
        cv2.fillPoly(img, [top], tuple(min(255, int(c * 1.2)) for c in rgb))
        cv2.fillPoly(img, [side], tuple(int(c * 0.7) for c in rgb))
        cv2.polylines(img, [top, side, front], True, (20, 20, 20), 2)

    box(300, 200, 360, 40, 80, (40, 60, 200))
    box(300, 450, 360, 160, 80, (150, 150, 150))
    if scale != 1.0:
        img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_LINEAR)
    ok, png = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    assert ok
    return png.tobytes()


def test_a_drawing_without_text_never_reaches_the_ocr_engine(monkeypatch):
    def no_ocr(gray):
        raise AssertionError("OCR ran on a drawing without text")

    monkeypatch.setattr(ocr, "recognise", no_ocr)
    plan = goal.decode_drawing(_two_boxes(), "Disassemble the product")
    assert plan["components"] == ["lid", "base"]
    assert plan["colors"] == ["blue", "silver"]


def test_a_large_png_is_read_at_reduced_size_with_the_same_plan():
    small, large = _two_boxes(), _two_boxes(scale=4000 / 1024)  # 4000 x 3000
    assert goal.load_rgb(large).shape == (3000, 4000, 3)
    # Halved as it is read: still covers the working size, at a quarter of the pixels.
    assert goal.load_rgb(large, at_least=goal.WORK_SIZE).shape == (1500, 2000, 3)
    task = "Disassemble the product"
    assert goal.decode_drawing(large, task)["components"] == \
        goal.decode_drawing(small, task)["components"]


@pytest.mark.usefixtures("require_ocr")
def test_the_in_process_engine_is_kept_and_reads_what_the_program_reads(monkeypatch):
    eng = ocr.engine()
    if eng is None:
        pytest.skip(f"{ocr.LIBRARY} cannot be loaded here; the program is used")
    columns = []
    real = ocr.recognise
    monkeypatch.setattr(ocr, "recognise", lambda gray: columns.append(gray) or real(gray))
    product = GEN.products()["phone"]
    plan = goal.decode_drawing(_sheet(product, view="trimetric", text="list"), product.task)
    assert plan["components"] == ["screen", "battery", "board", "case"]
    assert ocr.engine() is eng  # one engine per process, not one per drawing
    assert len(columns) == 1  # all text lines in one recognition

    def words(tsv: str) -> list[str]:
        return [row.split("\t")[11] for row in tsv.splitlines()
                if row.count("\t") >= 11 and row.split("\t")[11].strip()]

    by_program = words(ocr._tsv_by_program(ocr.tesseract(), columns[0]))
    assert by_program and words(eng.tsv(columns[0])) == by_program
