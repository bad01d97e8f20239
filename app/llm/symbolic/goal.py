"""Symbolic goal module (2): decode an exploded-view drawing into a disassembly plan, from pixels.

The decoder never sees the product spec. It first finds where the drawing is (drawing/sheet.py:
a photographed page rectified, a CAD screenshot cut to its viewport), models the paper from the
border (a robust quadratic fit per channel: white, tinted, graded or dark), keeps the pixels
that differ from it, and splits them into colour families: a hue band for chromatic pixels and
one family for grey/black/white. The shaded faces of one box share a hue (shading scales RGB,
which keeps hue and saturation), so they fall into one family; within a family, regions closer
than a few pixels (the faces, split only by a thin outline) are joined, while parts separated
by the explosion gap stay apart. Every closed outline is a face, so line art has parts too.
Outlines, guide lines and text are thin and vanish under a morphological opening. Touching
parts of neighbouring colours are cut apart by tint (drawing/tints.py); identical parts drawn
touching join into one region, which drawing/copies.py and instances.py split again by face
structure, period.py by its repeat and rows.py by the step of the copies that came apart.
Balloons, tables, text, shadows and frames around parts are not parts. A trained segmenter
checks and completes these parts (drawing/segmenter.py, drawing/combine.py; ACTFLEX_DECODER
chooses the rules, the network or both).

Each part is then named (drawing/vocab.py and vocabulary.yaml): its colour from its brightest
large face; its role from its shape and place; the base is the part the others rest on or come
out of. The task's product noun picks the family vocabulary that names roles. The drawing's
words (drawing/text.py and listing.py: a parts list or legend, balloons, labels, a model tree,
a parts box, read with Tesseract when it is installed) override it, and a complete parts list
is the plan; a drawing without words takes the product's usual build (drawing/stacks.py).
Steps follow the explode axis, the farthest from the base first. Only what cannot be read
(too small, blank, noise, no part shapes and no complete list) is a DecodeFailed that says why.

The steps live in app/llm/symbolic/drawing/ (docs/ARCHITECTURE.md lists the modules); this
module puts the plan together.
"""

from __future__ import annotations

import hashlib
import json
from collections import OrderedDict
from io import BytesIO
from typing import Any

import cv2
from PIL import Image, UnidentifiedImageError

from app.errors import BadInput, DecodeFailed
from app.llm.symbolic.drawing import ocr, segmenter
from app.llm.symbolic.drawing.combine import combine
from app.llm.symbolic.drawing.listing import complete_list
from app.llm.symbolic.drawing.naming import choose_base, name_parts, role_of
from app.llm.symbolic.drawing.page import (
    MIN_SIDE,
    PHOTO_SIZE,
    WORK_SIZE,
    estimate_background,
    hopeless,
    load_rgb,
    unreadable,
    working_size,
)
from app.llm.symbolic.drawing.parts import Blob, Found
from app.llm.symbolic.drawing.regions import colour_families, find_parts, vetted
from app.llm.symbolic.drawing.rows import continue_rows
from app.llm.symbolic.drawing.sheet import find_sheet, without_view_widgets
from app.llm.symbolic.drawing.text import read_parts_text
from app.llm.symbolic.drawing.vocab import Family

__all__ = ["MIN_SIDE", "WORK_SIZE", "Blob", "Found", "choose_base", "colour_families",
           "decode_drawing", "estimate_background", "find_parts", "load_rgb", "name_parts",
           "role_of", "unreadable"]


def _within(inner: tuple[int, int, int, int], outer: tuple[int, int, int, int],
            share: float) -> bool:
    """Whether at least `share` of a box's area lies inside another box."""
    w = min(inner[2], outer[2]) - max(inner[0], outer[0])
    h = min(inner[3], outer[3]) - max(inner[1], outer[1])
    area = max(1, (inner[2] - inner[0]) * (inner[3] - inner[1]))
    return w > 0 and h > 0 and w * h >= share * area


def _safety_notes(family: Family, base_name: str | None) -> list[str]:
    """Short safety reminders that fit the product kind."""
    notes = ["Keep people clear of the robot's workspace while it moves."]
    if base_name:
        notes.insert(0, f"Leave the {base_name} in place; only the parts resting on it are lifted.")
    else:
        notes.insert(0, "Nothing holds the last parts down: lift them one at a time.")
    if family.name == "battery":
        notes.insert(0, "Treat every cell as charged: do not short, drop or puncture it.")
    return notes


# Plans this process decoded, newest last: the drawing's sha256, the task and the text reader
# in use (the OCR setting and function) -> the plan's JSON. Decoding reads nothing else, and
# one drawing is often run many times (a bench grid, a product taken apart again, a plan
# check): its 0.1-0.2 s are spent once per process.
_DECODED: OrderedDict[tuple[Any, ...], str] = OrderedDict()
DECODED_KEPT = 32


def decode_drawing(image_png: bytes, task: str) -> dict:
    """The plan (module 2 schema) read from a drawing; DecodeFailed says why one cannot be."""
    key = (hashlib.sha256(image_png).hexdigest(), task, ocr.setting(), ocr.recognise,
           segmenter.setting())
    if key in _DECODED:
        _DECODED.move_to_end(key)
        return json.loads(_DECODED[key])  # a copy of its own: callers may change it
    plan = _decode(image_png, task)
    _DECODED[key] = json.dumps(plan)
    if len(_DECODED) > DECODED_KEPT:
        _DECODED.popitem(last=False)
    return plan


def _find_parts(figure, how: str) -> Found:
    """The figure's parts by the network, the rules, or both checked against each other; then
    runs of copies left joined beside copies that came apart cut at their row's step."""
    if how == "learned":
        found = segmenter.find_parts(figure)
    else:
        found = find_parts(figure)
    if how == "both":
        found = combine(cv2.medianBlur(figure, 3), found, segmenter.part_ids(figure),
                        lambda blobs: vetted(blobs, figure))
    found.blobs = continue_rows(figure, found.blobs)
    return found


def _decode(image_png: bytes, task: str) -> dict:
    """decode_drawing's work, uncached."""
    try:
        with Image.open(BytesIO(image_png)) as probe:
            w, h = probe.size
    except (UnidentifiedImageError, OSError) as exc:
        raise BadInput(f"not a readable image: {exc}") from exc
    if min(h, w) < MIN_SIDE:
        raise DecodeFailed(f"the image is {w}x{h} px; a drawing needs at least {MIN_SIDE} px "
                           "on each side")
    sheet = find_sheet(working_size(load_rgb(image_png, at_least=WORK_SIZE)),
                       lambda: load_rgb(image_png, at_least=PHOTO_SIZE))
    figure = sheet.figure_rgb()
    found = _find_parts(figure, segmenter.setting())
    if sheet.how == "screenshot":
        found.blobs = without_view_widgets(found.blobs, figure.shape[:2])
    reason = unreadable(figure, found)
    if reason and hopeless(found):
        raise DecodeFailed(f"cannot read the drawing: {reason}")
    blobs = found.blobs
    text = read_parts_text(sheet.page, [sheet.on_page(b.full_mask(figure.shape[:2]))
                                        for b in blobs],
                           sheet.figure if sheet.how == "screenshot" else None,
                           None if sheet.how == "photo" else lambda: load_rgb(image_png))
    if text.parts_box:  # thumbnails in a parts box (and the box itself) are not the figure
        keep = [i for i, b in enumerate(blobs) if not any(
            _within(sheet.page_box(b.bbox), box, 0.8) for box in text.parts_box)]
        renumber = {old: new for new, old in enumerate(keep)}
        text.names = {renumber[i]: n for i, n in text.names.items() if i in renumber}
        blobs = [blobs[i] for i in keep]
    # A figure whose parts run together (line art drawn overlapping) is still a drawing when
    # its complete parts list says what it holds.
    if reason and not complete_list(text.entries):
        raise DecodeFailed(f"cannot read the drawing: {reason}")
    named, has_base, family = name_parts(blobs, task, text)
    steps = named[:-1] if has_base else named
    task_text = task.strip().rstrip(".")
    # The answer follows the goal module's schema; the recorder validates it like any model's.
    return {
        "title": f"Disassembly plan: {task_text}" if task_text else "Disassembly plan",
        "components": [n for n, _ in named],
        "colors": [c for _, c in named],
        "pre_disassembly_checklist": [text.note] if text.note else [],
        "disassembly_steps": [f"Remove the {c} {n}" for n, c in steps],
        "safety_notes": _safety_notes(family, named[-1][0] if has_base else None),
    }
