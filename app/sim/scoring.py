"""Paper Eq. 2 scores; the only place that reads ground truth from the simulator for evaluation.

Per part r = lambda * exp(-alpha0 * ||x_o - x_g||) on (x, y), lambda = alpha0 = 1, where x_g is
the deposit for parts to be removed and the initial position for the base (the case).
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np
import pybullet as p

from app.sim.products import ProductSpec
from app.sim.world import Scene, in_deposit
from app.vision.colors import canonical

LAMBDA = 1.0
ALPHA0 = 1.0


class GroundTruth(Protocol):
    """What scoring reads of a cell (a SimCell): the product, its bodies in the physics
    client, where the parts started and where the deposit is."""

    product: ProductSpec
    scene: Scene
    cid: int
    initial_poses: dict[str, dict[str, list[float]]]
    deposit_world: tuple[float, float, float]


def part_distances(cell: GroundTruth) -> dict[str, float]:
    """Per part in the cell: xy distance (m) from where it should be (withheld parts, never
    delivered, are not scored)."""
    base_id = cell.product.base.id
    out: dict[str, float] = {}
    for part in cell.product.parts:
        if part.id not in cell.scene.parts:
            continue
        pos, _ = p.getBasePositionAndOrientation(cell.scene.parts[part.id],
                                                 physicsClientId=cell.cid)
        goal = cell.initial_poses[part.id]["pos"] if part.id == base_id else cell.deposit_world
        out[part.id] = float(np.linalg.norm(np.subtract(pos[:2], goal[:2])))
    return out


def _mean(values: list[float]) -> float:
    return float(sum(values) / len(values)) if values else 0.0


def score(cell: GroundTruth) -> dict[str, Any]:
    """Scores 'cells', 'cells_and_case', 'all' (means of r) plus per-part 'distances' and 'r'."""
    dist = part_distances(cell)
    r = {pid: LAMBDA * math.exp(-ALPHA0 * d) for pid, d in dist.items()}
    cells = [p_.id for p_ in cell.product.parts if p_.type == "cell" and p_.id in r]
    base = cell.product.base.id
    return {
        "cells": _mean([r[i] for i in cells]),
        "cells_and_case": _mean([r[i] for i in cells + [base]]),
        "all": _mean(list(r.values())),
        "distances": {k: round(v, 4) for k, v in dist.items()},
        "r": {k: round(v, 4) for k, v in r.items()},
    }


def top_centre(cell: GroundTruth, part_id: str) -> np.ndarray:
    """World position of the centre of a part's top face (where a grip point should be)."""
    pos, quat = p.getBasePositionAndOrientation(cell.scene.parts[part_id],
                                                physicsClientId=cell.cid)
    rot = np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)
    half = np.array(cell.product.part(part_id).size) / 2
    # The face whose normal points most upward is the top, whatever way the box has turned.
    axis = int(np.argmax(np.abs(rot[2])))
    offset = rot[:, axis] * half[axis] * np.sign(rot[2, axis])
    return np.asarray(pos) + offset


def perception_error(cell: GroundTruth, point_world: tuple[float, float, float],
                     color: str | None) -> dict[str, Any]:
    """Distance (mm) from a perceived 3D point to the nearest top-face centre of a part of the
    target's colour still on the product (ground truth, for the step's record only)."""
    want = canonical(color) if color else None
    candidates = [part.id for part in cell.product.parts
                  if (want is None or part.color == want)
                  and part.id in cell.scene.parts  # a withheld part has no body to measure
                  and not in_deposit(top_centre(cell, part.id), cell.deposit_world)]
    if not candidates:
        return {"error_mm": None, "truth_part": None}
    truths = {pid: top_centre(cell, pid) for pid in candidates}
    best = min(truths, key=lambda pid: float(np.linalg.norm(truths[pid] - point_world)))
    err = float(np.linalg.norm(truths[best] - np.asarray(point_world)))
    return {"error_mm": round(1000 * err, 1), "truth_part": best,
            "truth_world": [round(float(c), 4) for c in truths[best]]}
