"""Reading a drawing's words: labels with counts and colours, CAD model trees."""

import pytest
from ocr_support import require_ocr  # noqa: F401  (a fixture, used by name)

from app.llm.symbolic.drawing.labels import parse_label
from app.llm.symbolic.drawing.listing import Entry, follow_list, tokens
from app.llm.symbolic.drawing.text import _singular
from app.llm.symbolic.drawing.tree import model_tree
from app.llm.symbolic.drawing.vocab import part_words


class _Row:
    def __init__(self, y: int, text: str):
        self.box, self.text = (20, y, 120, y + 12), text


def _label(text: str):
    e = parse_label(tokens(text), part_words(), _singular)
    return e and (e.name, e.qty, e.colour)


def test_a_label_gives_name_count_and_colour():
    assert _label("GEAR - ORANGE x2") == ("gear", 2, "orange")
    assert _label("2x Cell (green)") == ("cell", 2, "green")
    assert _label("Lid (blue)") == ("lid", 1, "blue")
    assert _label("CELL (4 off)") == ("cell", 4, None)
    assert _label("chassis") == ("chassis", 1, None)
    assert _label("3 Lid") is None  # an item number: a legend's entry, not a label


def test_a_model_tree_counts_its_instances():
    rows = [_Row(40, "Assembly"), _Row(60, "v router.asm"), _Row(80, "O Antenna (1)"),
            _Row(104, "| Antenna (2)"), _Row(128, "Antenna<3>"), _Row(152, "[] Cover"),
            _Row(176, "base-1")]
    found, taken = model_tree(rows, lambda w: _singular(w) or w)
    assert [(e.item, e.name, e.qty) for e in found] == [("1", "antenna", 3), ("2", "cover", 1),
                                                         ("3", "base", 1)]
    assert len(taken) == 5


def test_a_column_of_labels_is_no_tree():
    rows = [_Row(80, "Cell (4)"), _Row(110, "Screw (2)"), _Row(140, "Lid")]
    assert model_tree(rows, lambda w: _singular(w) or w) == ([], [])


def test_a_parts_box_count_copies_the_part_of_its_colour():
    boxed = [Entry("1", "", 1, "pink"), Entry("2", "", 4, "black")]
    plan = follow_list([("body", "pink"), ("wheel", "black"), ("thumb", "white")], boxed)
    assert sorted(plan) == [("body", "pink")] + [("wheel", "black")] * 4


def test_an_icon_glued_before_a_part_word_is_dropped():
    assert _singular("ocel") == "cell" and _singular("ocase") == "case"


def test_a_model_tree_and_a_properties_panel_beside_the_viewport_stay_apart():
    import numpy as np

    from app.llm.symbolic.drawing.ocr import TextLine
    from app.llm.symbolic.drawing.text import _classify, _rows

    lines = []
    for k, (part, field) in enumerate([("Cover_01", "Mass: 0.25 kg"), ("Cell_01", "Volume"),
                                       ("Cell_02", "Density: 2.7"), ("Case_01", "Fixed: No")]):
        y = 100 + 24 * k
        lines += [TextLine((20, y, 100, y + 12), part), TextLine((900, y, 1000, y + 12), field)]
    view = (200, 40, 860, 380)  # the program's 3D viewport between the two panels
    joined = _rows(lines)  # without the wall, each tree row takes the panel's row beside it
    assert len(joined) == 4
    assert len(_rows(lines, None, (0, 40, 1100, 380))) == 4  # a viewport found too wide
    rows = _classify(_rows(lines, np.zeros((400, 1100), bool), view))
    assert len(rows) == 8
    fields = [t for t in rows if t.box[0] == 900]
    assert all(t.kind == "other" for t in fields if ":" in t.text)  # 'Fixed: No' is no part


def test_a_model_tree_too_small_at_the_working_size_is_read_at_full_size():
    import cv2
    import numpy as np
    from PIL import Image, ImageDraw, ImageFont

    from app.llm.symbolic.drawing.text import read_parts_text

    big = Image.new("RGB", (1920, 1152), (246, 246, 248))
    draw = ImageDraw.Draw(big)
    font = ImageFont.truetype("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", 15)
    rows = ["Cover<1>", "Gear<1>", "Gear<2>", "Gear<3>", "Shaft<1>", "Shaft<2>", "Housing<1>"]
    for k, row in enumerate(rows):
        draw.rectangle((36, 160 + 26 * k, 48, 172 + 26 * k), outline=(110, 110, 120))
        draw.text((60, 157 + 26 * k), row, fill=(30, 30, 30), font=font)
    full = np.array(big)
    small = cv2.resize(full, (1280, 768), interpolation=cv2.INTER_AREA)  # letters 7 px tall
    read = read_parts_text(small, [], None, lambda: full)
    assert [(e.name, e.qty) for e in read.entries] == [("cover", 1), ("gear", 3), ("shaft", 2),
                                                       ("housing", 1)]


@pytest.mark.usefixtures("require_ocr")
def test_a_parts_box_drawn_as_a_column_is_read_and_its_thumbnails_are_not_parts():
    import cv2
    import numpy as np
    from PIL import Image, ImageDraw, ImageFont

    from app.llm.symbolic.drawing.glyphs import ink_dark, read_text, text_lines
    from app.llm.symbolic.drawing.partsbox import parts_box

    page = Image.new("RGB", (1100, 760), (236, 244, 252))
    draw = ImageDraw.Draw(page)
    font = ImageFont.truetype("/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf", 28)
    draw.rounded_rectangle((780, 120, 1060, 720), 14, fill=(255, 255, 255), outline=(40, 40, 40))
    thumbs = [((235, 125, 35), 1), ((35, 35, 35), 4), ((190, 190, 195), 2), ((50, 90, 210), 1)]
    for k, (rgb, n) in enumerate(thumbs):
        y = 160 + 140 * k
        draw.text((800, y + 20), f"{n}x", fill=(30, 30, 30), font=font)
        draw.rectangle((900, y, 1030, y + 80), fill=rgb, outline=(20, 20, 20), width=2)
    rgb = np.array(page)
    gray = ink_dark(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
    nothing = np.zeros(gray.shape, bool)
    boxes, keep = text_lines(gray, nothing)
    lines = [ln for ln in read_text(gray, nothing, boxes, keep) if ln.text.strip()]
    box, found = parts_box(rgb, gray, lines, [])
    assert box is not None and box[0] <= 800 and box[2] >= 1000  # the thumbnails within it
    assert [(e.qty, e.colour) for e in found] == [(1, "orange"), (4, "black"), (2, "silver"),
                                                  (1, "blue")]
