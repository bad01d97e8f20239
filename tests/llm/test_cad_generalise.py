"""General mechanisms of the drawing decoder (issue 28), each on a small synthetic page: parts
told apart by tint and by repeat, parts half hidden, small grey letters, grid paper, wide table
rows, a lid's handle, a router's words. Each test fails on the decoder before them."""

from __future__ import annotations

import cv2
import numpy as np

from app.llm.symbolic.drawing import ocr
from app.llm.symbolic.drawing.annotations import ruled_tables
from app.llm.symbolic.drawing.copies import filled_region
from app.llm.symbolic.drawing.glyphs import text_lines
from app.llm.symbolic.drawing.period import split_by_repeat
from app.llm.symbolic.drawing.regions import find_parts
from app.llm.symbolic.drawing.text import _rows
from app.llm.symbolic.drawing.vocab import family_for
from app.llm.symbolic.goal import decode_drawing

INK = (25, 25, 25)


def _box(img: np.ndarray, x: int, y: int, w: int, h: int, d: int,
         rgb: tuple[int, int, int]) -> None:
    """An outlined box in cabinet view: a front, a lighter top and a darker side."""
    front = np.array([[x, y], [x + w, y], [x + w, y + h], [x, y + h]], np.int32)
    top = np.array([[x, y], [x + w, y], [x + w + d, y - d], [x + d, y - d]], np.int32)
    side = np.array([[x + w, y], [x + w, y + h], [x + w + d, y + h - d], [x + w + d, y - d]],
                    np.int32)
    cv2.fillPoly(img, [front], tuple(int(c * 0.85) for c in rgb))
    cv2.fillPoly(img, [top], rgb)
    cv2.fillPoly(img, [side], tuple(int(c * 0.6) for c in rgb))
    cv2.polylines(img, [top, side, front], True, INK, 2)


def _page() -> np.ndarray:
    return np.full((768, 1024, 3), 250, np.uint8)


def _png(img: np.ndarray) -> bytes:
    ok, data = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    assert ok
    return data.tobytes()


def test_an_orange_part_standing_on_a_brown_one_comes_apart_by_tint():
    img = _page()
    _box(img, 300, 420, 420, 160, 80, (120, 75, 40))  # a brown housing
    _box(img, 430, 290, 120, 90, 40, (235, 130, 30))  # an orange motor standing on it
    colours = sorted(b.color for b in find_parts(img).blobs)
    assert colours == ["brown", "orange"]


def _row_of_copies(count: int, slots: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """One grey region: `count` boxes side by side with dark seams, or one box with `slots`."""
    val = np.full((120, 80 * count + 20), 0, np.uint8)
    cv2.rectangle(val, (10, 10), (10 + 80 * count, 110), 200, -1)
    for k in range(count + 1):
        cv2.line(val, (10 + 80 * k, 10), (10 + 80 * k, 110), 20, 3)
    cv2.rectangle(val, (10, 10), (10 + 80 * count, 110), 20, 3)
    for k in range(slots):  # vent slots on one face: a detail, not copies
        cv2.rectangle(val, (30 + 12 * k, 40), (34 + 12 * k, 80), 20, -1)
    return val, val > 100


def test_touching_copies_are_cut_where_the_row_repeats():
    val, region = _row_of_copies(4)
    pieces = split_by_repeat(val, region, filled_region(region), 200.0)
    assert pieces is not None and len(pieces) == 4
    sizes = [int(p.sum()) for p in pieces]
    assert max(sizes) < 1.3 * min(sizes)


def test_one_part_with_slots_on_its_face_is_not_cut():
    val, region = _row_of_copies(1, slots=5)
    assert split_by_repeat(val, region, filled_region(region), 200.0) is None


def test_a_part_half_hidden_behind_a_nearer_one_is_still_a_part():
    img = _page()
    _box(img, 200, 300, 280, 260, 0, (40, 80, 200))  # a nearer blue plate hides
    cv2.rectangle(img, (300, 200), (600, 230), (40, 170, 60), -1)  # all but an L of a green one
    cv2.rectangle(img, (570, 230), (600, 500), (40, 170, 60), -1)
    assert sorted(b.color for b in find_parts(img).blobs) == ["blue", "green"]


def test_small_letters_blurred_to_mid_grey_are_text():
    gray = np.full((300, 600), 238, np.uint8)
    cv2.putText(gray, "Housing", (40, 150), cv2.FONT_HERSHEY_SIMPLEX, 0.8, 85, 1, cv2.LINE_AA)
    gray = cv2.GaussianBlur(gray, (0, 0), 1.1)
    assert gray[125:160, 30:160].min() > 110  # no pixel as dark as ink used to have to be
    lines, _ = text_lines(gray, np.zeros(gray.shape, bool))
    assert [ln.box[0] // 10 for ln in lines] == [3]  # one line, the whole word


def test_grid_paper_is_not_a_parts_list():
    img = _page()
    for k in range(0, 1024, 40):
        cv2.line(img, (k, 0), (k, 767), (150, 150, 150), 1)
        cv2.line(img, (0, k), (1023, k), (150, 150, 150), 1)
    assert ruled_tables(img) == []


def test_a_wide_table_row_keeps_its_far_quantity():
    def line(x0: int, y0: int, text: str) -> ocr.TextLine:
        return ocr.TextLine((x0, y0, x0 + 12 * len(text), y0 + 13), text)

    # The second row's quantity lies over 14 letter heights from its name; the column of
    # quantities that the first row starts says it is that row's cell.
    cells = [line(30, 946, "1"), line(120, 946, "SEAT"), line(354, 946, "1"),
             line(30, 980, "2"), line(120, 980, "LEG"), line(354, 980, "4")]
    assert [t.text for t in _rows(cells)] == ["1 SEAT 1", "2 LEG 4"]


def test_a_lid_with_a_handle_on_it_is_the_cover_and_the_handle_is_slender():
    img = _page()
    _box(img, 440, 130, 120, 14, 24, (230, 210, 40))  # a handle lying on the lid
    _box(img, 300, 250, 420, 18, 80, (200, 40, 40))  # the lid
    _box(img, 320, 380, 380, 80, 70, (40, 80, 200))  # a tray
    _box(img, 300, 560, 420, 150, 80, (120, 75, 40))  # the case
    plan = decode_drawing(_png(img), "Disassemble the toolbox")
    assert plan["components"] == ["handle", "lid", "tray", "case"]


def test_a_router_is_named_in_a_routers_words():
    assert family_for("Disassemble the router").name == "router"
    assert family_for("Disassemble the remote control").name != "router"


def _parts_list(gray: np.ndarray, rows: int, x0: int = 600) -> None:
    """A four-column parts list (item, name, qty, colour), 30 px a row."""
    for k in range(rows):
        y = 60 + 30 * k
        for dx, word in zip((0, 40, 170, 220), (str(k + 1), f"PART{k}", "1", "RED"),
                            strict=True):
            cv2.putText(gray, word, (x0 + dx, y), cv2.FONT_HERSHEY_SIMPLEX, 0.5, 20, 1,
                        cv2.LINE_AA)


def test_a_dashed_guide_line_beside_a_parts_list_is_not_text():
    gray = np.full((400, 900), 245, np.uint8)
    _parts_list(gray, 5)
    for y in range(30, 380, 20):  # a guide line's dashes, 11 px long, 9 px apart
        cv2.line(gray, (560, y), (560, y + 10), 30, 2)
    lines, _ = text_lines(gray, np.zeros(gray.shape, bool))
    assert lines and min(ln.box[0] for ln in lines) >= 590  # no dash read as a '|'


def test_a_long_parts_list_of_many_columns_is_still_read():
    gray = np.full((520, 900), 245, np.uint8)
    _parts_list(gray, 14)  # 56 boxes of text in 14 rows: no page of prose
    lines, _ = text_lines(gray, np.zeros(gray.shape, bool))
    assert len(lines) == 56


def test_small_black_shafts_beside_a_housing_are_parts():
    img = _page()
    _box(img, 120, 300, 260, 160, 60, (40, 80, 200))  # the housing
    for x in (520, 580, 640):  # three shafts, 10 x 52 px: under a part's usual area
        cv2.rectangle(img, (x, 320), (x + 9, 371), (30, 30, 30), -1)
    found = [b for b in find_parts(img).blobs if b.color == "black"]
    assert len(found) == 3
    # Both finders together keep them too: the network misses thin black parts.
    plan = decode_drawing(_png(img), "Disassemble the gearbox")
    assert plan["colors"].count("black") == 3


def test_a_sideways_explode_comes_out_of_the_box_not_the_larger_plate():
    from app.llm.symbolic.drawing.naming import explode_order
    from app.llm.symbolic.drawing.parts import Blob

    def part(x: int, y: int, w: int, h: int, colour: str, thickness: float) -> Blob:
        return Blob((x, y, x + w, y + h), w * h, y + h / 2, colour, thickness,
                    np.ones((h, w), bool))

    box = part(40, 100, 160, 120, "blue", 0.4)
    gears = [part(260 + 90 * k, 150 + 40 * k, 60, 50, "orange", 0.2) for k in range(3)]
    plate = part(560, 250, 240, 140, "green", 0.03)  # drawn larger than the box
    base, order = explode_order([box, *gears, plate], np.array([0.9, 0.44]))
    assert base is box and order[0] is plate


def test_a_lid_standing_across_a_sideways_explode_is_its_cover():
    from app.llm.symbolic.drawing.naming import name_parts
    from app.llm.symbolic.drawing.parts import Blob

    def part(x: int, y: int, w: int, h: int, colour: str, thickness: float) -> Blob:
        return Blob((x, y, x + w, y + h), w * h * 4 // 5, y + h / 2, colour, thickness,
                    np.ones((h, w), bool))

    # The case, the cells (one region) and the lid pulled out to the right, the lid standing
    # on edge: its side face is wide on the page, so only its extent along the explode says
    # it is thin. No part is much larger than the others.
    case = part(165, 76, 212, 457, "black", 1.4)
    cells = part(569, 172, 298, 441, "blue", 1.0)
    lid = part(1060, 255, 137, 437, "white", 0.12)
    named, has_base, _ = name_parts([case, cells, lid], "Disassemble the battery pack")
    assert has_base and named == [("lid", "white"), ("cell", "blue"), ("case", "black")]


def test_a_lid_with_long_vent_slots_across_it_is_not_cut():
    # A router's lid from a service-manual sheet (the working-size crop the decoder saw):
    # eight slots spread over the lid repeat at a step a sixth of it; the lid's outline does
    # not repeat with them, so it stays one part.
    from pathlib import Path

    saved = np.load(Path(__file__).parent / "data" / "vent_lid.npz")
    val, region = saved["val"], saved["region"]
    assert split_by_repeat(val, region, filled_region(region), float(saved["top"])) is None
