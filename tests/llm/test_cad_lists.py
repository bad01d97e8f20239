"""A drawing's parts list as evidence: its lines read into entries, and the figure reconciled with
them (names, counts and colours from the list where the figure is ambiguous)."""

from __future__ import annotations

import pytest

from app.llm.symbolic.drawing.listing import Entry, entries, follow_list, tokens
from app.llm.symbolic.drawing.vocab import family_for, part_words

KNOWN = part_words()


def _read(line: str) -> list[tuple[str, str, int, str | None]]:
    return [(e.item, e.name, e.qty, e.colour) for e in entries(tokens(line), KNOWN)]


@pytest.mark.parametrize(("line", "read"), [
    ("2  CELL  4  GREEN", [("2", "cell", 4, "green")]),
    ("1 Lid  2 Cell (8 off)", [("1", "lid", 1, None), ("2", "cell", 8, None)]),
    ("A Lid  B Cell (4 off)", [("a", "lid", 1, None), ("b", "cell", 4, None)]),
    ("5 Mounting bracket 2 grey", [("5", "bracket", 2, "gray")]),  # any word, its last noun
    ("3 battery cells x4 red", [("3", "cell", 4, "red")]),
    ("ITEM  PART  QTY  COLOUR", []),  # the head row names nothing
    ("DWG A-4905 SCALE 1:1 D SHEET 1/1", []),  # a title block's letters are not items
    ("2. Pull out the cells (2).", []),  # an instruction step names a part; it lists none
    ("8 Disassembly", []),  # a heading
])
def test_list_lines_are_read_into_entries(line, read):
    assert _read(line) == read


def test_a_complete_list_is_the_plan_in_the_figures_order():
    figure = [("lid", "blue"), ("cell", "green"), ("case", "gray"), ("block", "white")]
    listed = [Entry("1", "lid", 1), Entry("2", "cell", 4), Entry("3", "case", 1)]
    plan = follow_list(figure, listed, base_last=False)
    # Four cells drawn as one region; the white "block" (a face, a shadow) no entry holds.
    assert plan == [("lid", "blue"), *[("cell", "green")] * 4, ("case", "gray")]


def test_an_incomplete_list_only_adds_to_the_figure():
    figure = [("lid", "blue"), ("cell", "green"), ("block", "red"), ("case", "gray")]
    listed = [Entry("1", "lid", 1), Entry("2", "cell", 2), Entry("4", "case", 1)]  # no 3
    plan = follow_list(figure, listed, base_last=True)
    assert plan == [("lid", "blue"), ("cell", "green"), ("cell", "green"), ("block", "red"),
                    ("case", "gray")]


def test_a_listed_colour_wins_but_a_thumbnails_yields_to_the_figure():
    figure = [("lid", "white"), ("case", "gray")]
    read = [Entry("1", "lid", 1, "yellow"), Entry("2", "case", 1, "silver", drawn=True)]
    assert follow_list(figure, read) == [("lid", "yellow"), ("case", "gray")]


@pytest.mark.parametrize(("task", "family"), [
    ("Disassemble the toy car", "vehicle"),  # the product's own noun comes last
    ("Disassemble the keypad device", "keypad"),  # unless it is a word for anything
    ("Take the laptop battery apart", "battery"),
    ("Disassemble the cooling fan", "fan"),
])
def test_the_task_names_the_product_family_by_its_last_noun(task, family):
    assert family_for(task).name == family


@pytest.mark.parametrize(("row", "read"), [
    ("Gear:2", ("gear", 2)), ("Cover (2)", ("cover", 2)), ("(-) Cover<1>", ("cover", 1)),
    ("Origin", None), ("Front Plane", None), ("Sketch1", None), ("Fan assembly", None),
])
def test_a_model_trees_part_rows_are_read_and_the_programs_own_rows_are_not(row, read):
    from app.llm.symbolic.drawing.tree import _parse

    assert _parse(row, lambda word: "") == read


def test_a_lists_count_outweighs_a_shapes_guess():
    # Four yellow cylinders the shape called plates, a cyan box it called a cell: the one
    # entry of four is the four copies, whatever their shapes suggested.
    figure = [("cell", "cyan"), *[("plate", "yellow")] * 4, ("plate", "black"),
              ("case", "purple")]
    listed = [Entry("1", "cover", 1), Entry("2", "board", 1), Entry("3", "cell", 4),
              Entry("4", "case", 1)]
    plan = follow_list(figure, listed, base_last=True, guessed=frozenset(range(7)))
    assert plan.count(("cell", "yellow")) == 4 and ("cell", "cyan") not in plan
    # Names the drawing's words gave (a leader) are not overruled by a count.
    told = follow_list(figure, listed, base_last=True, guessed=frozenset())
    assert ("cell", "cyan") in told


def test_rows_of_one_name_numbered_one_two_three_are_instances_not_counts():
    listed = [Entry("1", "lid", 1), Entry("2", "cell", 1), Entry("3", "cell", 2),
              Entry("4", "cell", 3), Entry("5", "case", 1)]
    plan = follow_list([("lid", "blue"), ("cell", "red"), ("case", "gray")], listed)
    assert [n for n, _ in plan] == ["lid", "cell", "cell", "cell", "case"]
