"""The tool-down workspace of a robot's dry run (app.sim.workspace) as geometry the 3D view
draws around the robot's base: a translucent sail in the vertical plane the workspace was
measured in (towards the product), and at each height arcs at the nearest and farthest radius,
swept a little either side of that plane. Everything is turned from the workspace's base frame
into the world by the template's base pose."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.sim.robot import RobotTemplate

# Degrees the arcs sweep either side of the measured plane: the profile was measured in that
# plane only, so the arcs stay near it rather than claim a full ring.
SWEEP_DEG = 30.0
ARC_SEGMENTS = 12


@dataclass
class Shell:
    """What to draw, in the world frame: the sail's vertices and triangles, the arcs' line
    segments (K, 2, 3), and where its label goes."""

    vertices: np.ndarray
    faces: np.ndarray
    arcs: np.ndarray
    label_at: tuple[float, float, float]


def _world(template: RobotTemplate, r: float, azimuth: float, z: float) -> np.ndarray:
    return np.asarray(template.to_world((r * math.cos(azimuth), r * math.sin(azimuth), z)),
                      float)


def shell(template: RobotTemplate, workspace: dict[str, Any]) -> Shell | None:
    """The shell of `workspace` (a dry run's derived.workspace) around `template`'s base; None
    when the cup reaches no point pointing down."""
    rows = sorted(workspace.get("profile") or [], key=lambda row: row["z"])
    if not rows:
        return None
    azimuth = math.radians(workspace["azimuth_deg"])
    # Two vertices per height (nearest, farthest radius); a quad between neighbouring heights.
    vertices = np.array([_world(template, row[edge], azimuth, row["z"])
                         for row in rows for edge in ("r_min", "r_max")])
    faces = []
    for k in range(len(rows) - 1):
        a, b, c, d = 2 * k, 2 * k + 1, 2 * k + 3, 2 * k + 2
        faces += [(a, b, c), (a, c, d)]
    sweep = np.radians(np.linspace(-SWEEP_DEG, SWEEP_DEG, ARC_SEGMENTS + 1)) + azimuth
    arcs = []
    for row in rows:
        for edge in ("r_min", "r_max"):
            points = [_world(template, row[edge], a, row["z"]) for a in sweep]
            arcs += [(points[i], points[i + 1]) for i in range(ARC_SEGMENTS)]
    top = rows[-1]
    label = _world(template, (top["r_min"] + top["r_max"]) / 2, azimuth, top["z"] + 0.05)
    return Shell(vertices, np.asarray(faces, np.uint32).reshape(-1, 3),
                 np.asarray(arcs, np.float32), tuple(float(v) for v in label))
