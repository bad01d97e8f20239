"""Symbolic matching (module 6): is each needed part's colour visible as a blob of useful size?"""

from __future__ import annotations

import numpy as np

from app.vision.segment import blobs, target_mask


def match(rgb: np.ndarray, components: list[dict], *, min_area: int = 150) -> dict:
    """{present, missing}: component names with / without a blob of their colour in the image."""
    present: list[str] = []
    missing: list[str] = []
    masks: dict[str | None, bool] = {}  # several parts often share a colour: segment it once
    for comp in components:
        color = comp.get("color")
        if color not in masks:
            masks[color] = bool(blobs(target_mask(rgb, color)[0], min_area))
        (present if masks[color] else missing).append(str(comp["name"]))
    return {"present": present, "missing": missing}
