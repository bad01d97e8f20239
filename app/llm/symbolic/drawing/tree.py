"""A CAD program's model tree as a parts list: a column of rows, one part each ("Antenna (1)",
"Antenna<2>", "cell-3", "Cover"), often behind a checkbox glyph that OCR reads as O, 0, | or
[]. There the number after a name is the instance's index, not a quantity: n rows of one name
are n copies. A tree lists every part of the model, so it is a complete list (items 1..N);
where a row in the column cannot be read it is not, and its items say so ('?1', '?2', ...).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

from app.llm.symbolic.drawing.listing import COLOUR_WORDS, NOT_NAMES, Entry

_WORD = re.compile(r"[A-Za-z]{3,}")
_FILE = re.compile(r"\.\s*(?:asm|iam|ipt|step|stp|f3d|sldasm|prt|dwg|igs|iges)\b", re.I)
_AS_DIGIT = str.maketrans("lIi|oO", "111100")
_QTY = re.compile(r"\d\s*(?:off|pcs|pc|stk)\b|[x×]\s*\d|\d\s*[x×]", re.I)
_MAX_QTY = 24
# Rows a CAD program's tree holds besides parts (its origin and planes, sketches, features,
# mates and joints, folders, settings, a sub-assembly's own row).
_SCAFFOLD = {"origin", "plane", "planes", "sketch", "sketches", "bodies", "components",
             "joints", "joint", "mates", "mate", "construction", "history", "settings",
             "views", "features", "feature", "annotations", "sensors", "lights", "cameras",
             "material", "materials", "subassembly", "sub", "assembly", "assy", "document",
             "named", "axis", "axes", "pattern", "extrude", "fillet", "chamfer", "revolve"}


@dataclass
class _Row:
    """One row of text that may be a tree item: its box, part word and instance index."""

    box: tuple[int, int, int, int]
    name: str  # '' where no word could be read
    index: int | None


def _parse(text: str, fix: Callable[[str], str]) -> tuple[str, int | None] | None:
    """A tree row's part word and instance index ('Cell<2>' -> ('cell', 2)); None for text
    that is no tree row (a file name, a sentence, a list row led by its item number)."""
    if _FILE.search(text) or re.match(r"^\s*[1-9]\d?\s+[A-Za-z]", text):
        return None
    if any(w.lower() in _SCAFFOLD for w in _WORD.findall(text)):
        return None  # a program's own rows: origin planes, sketches, joints, a sub-assembly
    words = [w for w in _WORD.findall(text) if w.lower() not in NOT_NAMES
             and w.lower() not in COLOUR_WORDS]
    if len(words) > 2:
        return None
    if not words:
        return "", None
    last = words[-1]
    rest = text[text.rindex(last) + len(last):]
    if _QTY.search(rest):  # '(4 off)', 'x4': a label's quantity, not an instance's index
        return None
    digits = re.findall(r"\d+", re.sub(r"[A-Za-z]{2,}", " ", rest).translate(_AS_DIGIT))
    word = fix(last.lower()) or last.lower()
    return word, (int(digits[-1]) if digits else None)


def _runs(rows: list[_Row]) -> list[list[_Row]]:
    """Rows stacked in one column (left edges within a few letters, gaps of a row or two)."""
    runs: list[list[_Row]] = []
    for row in sorted(rows, key=lambda r: r.box[1]):
        h = row.box[3] - row.box[1]
        for run in runs:
            last = run[-1]
            if abs(row.box[0] - last.box[0]) <= 3 * h and \
                    0 < row.box[1] - last.box[1] <= 5.5 * h:
                run.append(row)
                break
        else:
            runs.append([row])
    return runs


def _is_tree(run: list[_Row]) -> bool:
    """Whether a column of rows counts its instances: two or more rows carry an index and
    nearly all indices are the row's place among rows of its name (a label's '(4)' is not)."""
    seen: dict[str, int] = {}
    good = bad = 0
    for row in run:
        seen[row.name] = seen.get(row.name, 0) + 1
        if row.index is not None and row.name:
            if 0 <= row.index <= seen[row.name] + 1:
                good += 1
            else:
                bad += 1
    return good >= 2 and bad <= 0.25 * (good + bad) and len(run) >= 2


def _entries(run: list[_Row]) -> list[Entry]:
    """One entry per part word, in the tree's order, its count of rows as quantity (or its
    highest index, where a row was lost and the index says one more)."""
    names = list(dict.fromkeys(r.name for r in run if r.name))
    complete = all(r.name for r in run)
    out = []
    for k, name in enumerate(names, start=1):
        mine = [r for r in run if r.name == name]
        top = max((r.index or 0 for r in mine), default=0)
        qty = top if len(mine) < top <= len(mine) + 1 else len(mine)
        out.append(Entry(str(k) if complete else f"?{k}", name, min(qty, _MAX_QTY)))
    return out


def model_tree(texts: list, fix: Callable[[str], str]) -> tuple[list[Entry], list]:
    """The entries of a model tree among the drawing's rows of text (objects with .box and
    .text), and the rows it took; ([], []) where there is none."""
    rows, by_row = [], {}
    for t in texts:
        parsed = _parse(t.text, fix)
        if parsed is not None:
            row = _Row(t.box, *parsed)
            rows.append(row)
            by_row[id(row)] = t
    best: list[_Row] = []
    for run in _runs(rows):
        start = next((i for i, r in enumerate(run) if r.name and r.index is not None), None)
        if start is None:
            continue
        run = run[start:]
        if _is_tree(run) and len(run) > len(best):
            best = run
    if not best:
        return [], []
    return _entries(best), [by_row[id(r)] for r in best]
