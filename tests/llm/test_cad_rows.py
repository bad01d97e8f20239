"""A row of copies carried on (drawing/rows.py): copies the face rules left joined are cut at the
step of the copies that came apart, and nothing else of their colour is. Parts of a drawing
without words named after the product's usual build (drawing/stacks.py)."""

from __future__ import annotations

import numpy as np

from app.llm.symbolic.drawing.listing import Entry
from app.llm.symbolic.drawing.naming import name_parts
from app.llm.symbolic.drawing.parts import describe_mask
from app.llm.symbolic.drawing.rows import continue_rows
from app.llm.symbolic.drawing.stacks import stack_words
from app.llm.symbolic.drawing.text import PartsText

PINK = (220, 110, 160)


def _cell(figure: np.ndarray, x: int, y: int) -> np.ndarray:
    """A cell 40 px wide and 90 px tall painted at (x, y); its mask."""
    mask = np.zeros(figure.shape[:2], bool)
    mask[y:y + 90, x:x + 40] = True
    figure[mask] = PINK
    return mask


def _blobs(figure: np.ndarray, masks: list[np.ndarray]) -> list:
    return [describe_mask(figure, m) for m in masks]


def test_a_run_of_joined_copies_next_to_split_ones_is_cut_at_the_rows_step():
    figure = np.full((400, 600, 3), 250, np.uint8)
    # Two cells apart (a step of 44 px, 10 px lower each) and three drawn as one region.
    apart = [_cell(figure, 60 + 44 * k, 100 + 10 * k) for k in range(2)]
    joined = np.zeros_like(apart[0])
    for k in range(2, 5):
        joined |= _cell(figure, 60 + 44 * k, 100 + 10 * k)
    blobs = continue_rows(figure, _blobs(figure, [*apart, joined]))
    assert len(blobs) == 5
    lefts = sorted(b.bbox[0] for b in blobs)
    assert all(abs(left - (60 + 44 * k)) <= 3 for k, left in enumerate(lefts)), lefts


def test_a_part_of_the_rows_colour_off_its_line_or_of_another_width_stays_whole():
    figure = np.full((500, 700, 3), 250, np.uint8)
    apart = [_cell(figure, 60 + 44 * k, 60) for k in range(3)]
    # A base as long as three cells but twice as tall, under the row; and a run of three
    # cells on a line of its own, far below the row's.
    base = np.zeros_like(apart[0])
    base[200:380, 60:190] = True
    figure[base] = PINK
    below = np.zeros_like(base)
    for k in range(3):
        below |= _cell(figure, 400 + 44 * k, 400 - 90 + 0 * k)
    blobs = continue_rows(figure, _blobs(figure, [*apart, base, below]))
    assert len(blobs) == 5


def test_parts_of_a_drawing_without_words_take_different_words_in_the_products_order():
    # A toolbox's handle, lid and tray all guessed "tray" by shape: the usual build tells them
    # apart; a group of copies takes the word that comes in copies.
    assert stack_words(["tray", "tray", "tray"], [1, 1, 1], ("handle", "lid", "tray")) == [
        "handle", "lid", "tray"]
    assert stack_words(["lid", "cell"], [1, 4], ("lid", "board", "plate", "cell+")) == [
        "lid", "cell"]
    assert stack_words(["lid", "plate", "plate"], [1, 1, 6],
                       ("lid", "board", "plate", "cell+")) == ["lid", "plate", "cell"]
    # More parts than the build knows: the shape guesses stand.
    assert stack_words(["a", "b", "c", "d"], [1] * 4, ("grille", "fan", "motor")) is None


def _fan(figure: np.ndarray) -> list[np.ndarray]:
    """A fan's grille, fan, motor and housing as flat bands, top to bottom; their masks."""
    masks = []
    for y, h, rgb in ((60, 20, (40, 190, 200)), (160, 30, (130, 60, 180)),
                      (270, 60, (235, 130, 30)), (420, 160, (120, 75, 40))):
        mask = np.zeros(figure.shape[:2], bool)
        mask[y:y + h, 100:400] = True
        figure[mask] = rgb
        masks.append(mask)
    return masks


def test_a_fan_drawn_without_words_is_named_after_its_usual_build():
    figure = np.full((700, 500, 3), 250, np.uint8)
    named, has_base, _ = name_parts(_blobs(figure, _fan(figure)), "Disassemble the fan unit")
    assert has_base and [n for n, _ in named] == ["grille", "fan", "motor", "housing"]
    # A parts box's counts ("1x") name no part: the usual build still names them.
    box = PartsText(entries=[Entry(str(k), "", 1, c) for k, c in
                             enumerate(["cyan", "purple", "orange", "brown"], 1)])
    named, _, _ = name_parts(_blobs(figure, _fan(figure)), "Disassemble the fan unit", box)
    assert [n for n, _ in named] == ["grille", "fan", "motor", "housing"]
