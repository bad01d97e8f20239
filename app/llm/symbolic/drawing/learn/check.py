"""How well the segmenter finds the parts of generated sheets it was not trained on (another
seed): the share of sheets where it finds exactly as many parts as there are, and the mean
intersection over union of each true part with the found part that covers it most."""

from __future__ import annotations

import numpy as np

from app.llm.symbolic.drawing.learn.sheets import make_sheet
from app.llm.symbolic.drawing.segmenter import classes, instance_map


def sheet_figures(ids: np.ndarray, found: np.ndarray) -> tuple[bool, float]:
    """Whether the counts agree, and the mean best IoU over the true parts."""
    true_ids = [i for i in np.unique(ids) if i]
    found_ids = [i for i in np.unique(found) if i]
    ious = []
    for t in true_ids:
        mask = ids == t
        hits = found[mask]
        hits = hits[hits > 0]
        if not len(hits):
            ious.append(0.0)
            continue
        best = np.bincount(hits).argmax()
        other = found == best
        ious.append(float((mask & other).sum()) / float((mask | other).sum()))
    return len(true_ids) == len(found_ids), float(np.mean(ious)) if ious else 1.0


def check(count: int = 100, seed: int = 99) -> dict:
    """The figures over `count` sheets made from `seed` (training uses seed 0)."""
    exact, ious = [], []
    for i in range(count):
        img, ids = make_sheet(np.random.default_rng(seed * 1_000_003 + i))
        same, iou = sheet_figures(ids, instance_map(classes(img)))
        exact.append(same)
        ious.append(iou)
    return {"sheets": count, "count_exact": float(np.mean(exact)),
            "mean_iou": float(np.mean(ious))}
