"""Both part finders on one drawing: the colour-region rules (regions.py) and the trained
segmenter (segmenter.py) are evidence against each other.

The network knows what is a part and what is not (a parts box's thumbnails, toolbar icons,
text), the rules split touching copies by their repeated faces and see paper-white faces
inside outlines more surely. So a rule part of solid ink lying mostly on what the network
calls paper is dropped, and a filled network part the rules left out is added when the rules'
own checks (balloons, text, tables, shadows, frames) do not take it for an annotation.
Letting the network split the rules' parts was tried and dropped: its borders inside thin
dark parts cut legs in two.
"""

from __future__ import annotations

import cv2
import numpy as np

from app.llm.symbolic.drawing.page import ink
from app.llm.symbolic.drawing.parts import Blob, Found, describe_mask
from app.llm.symbolic.drawing.regions import is_rod

ON_PARTS = 0.3  # share of a rule part on the network's parts for it to be a part
LEFT_OUT = 0.3  # share of a network part the rules cover, under which it is added
FILLED = 0.5  # share of an added part's pixels that must be filled (not paper, not strokes)
THIN_ROD = 0.03  # of the picture's short side: a black rod this thin is a shaft, not chrome


def _filled(rgb: np.ndarray) -> np.ndarray:
    """Pixels that differ from the paper and are not thin strokes (an opening removes those)."""
    inked = ink(rgb)[0].astype(np.uint8)
    return cv2.morphologyEx(inked, cv2.MORPH_OPEN, np.ones((5, 5), np.uint8)) > 0


def _thin_black_rod(blob: Blob, side: int) -> bool:
    """Whether a part is a black rod at most THIN_ROD of the picture's short side across."""
    x0, y0, x1, y1 = blob.bbox
    return blob.color == "black" and min(x1 - x0, y1 - y0) <= THIN_ROD * side and \
        is_rod(blob.mask)


def combine(rgb: np.ndarray, rules: Found, ids: np.ndarray, vet=lambda blobs: blobs) -> Found:
    """The rules' parts checked against and completed by the network's (ids at full size);
    `vet` keeps those of the added parts that are parts by the rules' own checks."""
    shape = ids.shape
    parts = ids > 0
    blobs: list[Blob] = []
    covered = np.zeros(shape, bool)
    filled = _filled(rgb)
    for blob in rules.blobs:
        mask = blob.full_mask(shape)
        area = max(1, int(mask.sum()))
        # Solid ink the network calls paper is a picture that is not a part (a thumbnail, a
        # toolbar icon); paper-white inside outlines is left to the rules (line-art faces,
        # a white lid on white paper), which the network sees less surely.
        # A thin black rod is solid ink too, and the network misses thin black parts
        # (shafts, antennas): such a rod stays. A wider black bar is chrome (a toolbar).
        if (mask & parts).sum() < ON_PARTS * area and (mask & filled).sum() >= FILLED * area \
                and not _thin_black_rod(blob, min(shape)):
            continue
        blobs.append(blob)
        covered |= mask
    added = []
    for i in range(1, int(ids.max()) + 1):
        mine = ids == i
        area = int(mine.sum())
        # A part the rules left out must be filled: a table, a text block or a frame the
        # network took for a part is mostly paper between thin strokes.
        if area and (mine & covered).sum() < LEFT_OUT * area and \
                (mine & filled).sum() >= FILLED * area:
            piece = describe_mask(rgb, mine)
            if piece is not None:
                added.append(piece)
    return Found(blobs + vet(added), rules.noise, rules.ink, rules.solid)
