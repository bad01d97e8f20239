"""Both part finders on one drawing: the colour-region rules (regions.py) and the trained
segmenter (segmenter.py) are evidence against each other.

The network knows what is a part and what is not (text, tables, parts boxes, toolbars,
shadows), the rules split touching copies by their repeated faces. So a rule part lying
mostly on what the network calls paper is dropped, a network part the rules left out is
added, and a rule part that the network sees as two or more sizeable parts is split the
network's way.
"""

from __future__ import annotations

import cv2
import numpy as np

from app.llm.symbolic.drawing.parts import Blob, Found, describe

ON_PARTS = 0.3  # share of a rule part on the network's parts for it to be a part
LEFT_OUT = 0.3  # share of a network part the rules cover, under which it is added
SPLIT_SHARE = 0.2  # share of a rule part each network part in it needs to split it


def _piece(rgb: np.ndarray, mask: np.ndarray) -> Blob | None:
    """A Blob described from the drawing's pixels under a full-size mask."""
    if not mask.any():
        return None
    x, y, w, h = cv2.boundingRect(mask.astype(np.uint8))
    return describe(rgb[y:y + h, x:x + w], mask[y:y + h, x:x + w], (x, y))


def combine(rgb: np.ndarray, rules: Found, ids: np.ndarray) -> Found:
    """The rules' parts checked against and completed by the network's (ids at full size)."""
    shape = ids.shape
    parts = ids > 0
    blobs: list[Blob] = []
    covered = np.zeros(shape, bool)
    for blob in rules.blobs:
        mask = blob.full_mask(shape)
        area = max(1, int(mask.sum()))
        if (mask & parts).sum() < ON_PARTS * area:
            continue
        inside = ids[mask]
        counts = np.bincount(inside[inside > 0])
        big = [i for i in np.nonzero(counts)[0] if counts[i] >= SPLIT_SHARE * area]
        if len(big) >= 2:
            pieces = [_piece(rgb, mask & (ids == i)) for i in big]
            blobs.extend(p for p in pieces if p is not None)
        else:
            blobs.append(blob)
        covered |= mask
    for i in range(1, int(ids.max()) + 1):
        mine = ids == i
        area = int(mine.sum())
        if area and (mine & covered).sum() < LEFT_OUT * area:
            piece = _piece(rgb, mine)
            if piece is not None:
                blobs.append(piece)
    return Found(blobs, rules.noise, rules.ink, rules.solid)
