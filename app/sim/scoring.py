"""Paper Eq. 2 scores; the only place that reads ground truth from the simulator for evaluation.

Per part r = lambda * exp(-alpha0 * ||x_o - x_g||) on (x, y), lambda = alpha0 = 1, where x_g is
the deposit for parts to be removed and the initial position for the base (the case).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pybullet as p

from app.sim.world import DEPOSIT_WORLD

if TYPE_CHECKING:
    from app.sim.cell import SimCell

LAMBDA = 1.0
ALPHA0 = 1.0


def part_distances(cell: SimCell) -> dict[str, float]:
    """Per part: xy distance (m) from where it should be."""
    base_id = cell.product.base.id
    out: dict[str, float] = {}
    for part in cell.product.parts:
        pos, _ = p.getBasePositionAndOrientation(cell.scene.parts[part.id],
                                                 physicsClientId=cell.cid)
        goal = cell.initial_poses[part.id]["pos"] if part.id == base_id else DEPOSIT_WORLD
        out[part.id] = float(np.linalg.norm(np.subtract(pos[:2], goal[:2])))
    return out


def _mean(values: list[float]) -> float:
    return float(sum(values) / len(values)) if values else 0.0


def score(cell: SimCell) -> dict[str, Any]:
    """Scores 'cells', 'cells_and_case', 'all' (means of r) plus per-part 'distances' and 'r'."""
    dist = part_distances(cell)
    r = {pid: LAMBDA * math.exp(-ALPHA0 * d) for pid, d in dist.items()}
    cells = [p_.id for p_ in cell.product.parts if p_.type == "cell"]
    base = cell.product.base.id
    return {
        "cells": _mean([r[i] for i in cells]),
        "cells_and_case": _mean([r[i] for i in cells + [base]]),
        "all": _mean(list(r.values())),
        "distances": {k: round(v, 4) for k, v in dist.items()},
        "r": {k: round(v, 4) for k, v in r.items()},
    }
