"""Symbolic matching (module 6): is each needed part's colour visible as a blob of useful size?"""

from __future__ import annotations

import numpy as np

from app.vision.scene import view


def match(rgb: np.ndarray, components: list[dict], *, min_area: int = 150,
          heights: np.ndarray | None = None) -> dict:
    """{present, missing}: component names with / without a blob of their colour in the image
    (with `heights`, a blob standing on the product: a thing of that colour elsewhere on the
    table is not the part)."""
    scene = view(rgb, heights)
    present: list[str] = []
    missing: list[str] = []
    seen: dict[str | None, bool] = {}  # several parts often share a colour: segment it once
    for comp in components:
        color = comp.get("color")
        if color not in seen:
            seen[color] = bool(scene.candidates(color, min_area))
        (present if seen[color] else missing).append(str(comp["name"]))
    return {"present": present, "missing": missing}
