"""The job's believed parts (a rehearsal's `believed` boxes, app/pipeline/belief.py) as world
boxes for the 3D view, drawn translucent beside the real parts.

A rehearsal records each box in the robot base frame: a footprint rectangle (and, when the
part is turned, the rectangle along its own axes, which is drawn) and the height of its top
above the table. The newest `step.rehearsal` event of the job is what the view shows.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from app.sim.robot import RobotTemplate
from app.sim.world import table_corners
from app.store import queries as q
from app.store.db import Database
from app.vision.colors import COLOR_RGB, canonical
from app.viz.cell import Box, matrix_wxyz

REHEARSAL = "step.rehearsal"
OPACITY = 0.35
TABLE_TOP_Z = table_corners()[0][2]  # the world frame's table top, as the simulator builds it
MIN_HEIGHT_M = 0.002  # a box whose top reads at the table still shows as a thin slab
UNKNOWN_RGB = (200, 200, 200)
PAGE = 500  # events read per query


def world_boxes(believed: list[dict[str, Any]], template: RobotTemplate) -> list[Box]:
    """The believed boxes in the world frame, named by their part words, in their colours."""
    base = template.base_pose.rotation()  # bases stand upright: a turn about z
    out = []
    for record in believed:
        (x_lo, y_lo), (x_hi, y_hi) = record["footprint"]
        centre, size, yaw = ((x_lo + x_hi) / 2, (y_lo + y_hi) / 2), (x_hi - x_lo, y_hi - y_lo), 0.0
        if record.get("turned"):  # the footprint along the part's own axes (a turned part)
            turned = record["turned"]
            centre, yaw = turned["centre"], float(turned["yaw"])
            size = (2 * turned["half"][0], 2 * turned["half"][1])
        height = max(float(record["top_m"]), MIN_HEIGHT_M)
        x, y, _ = template.to_world((centre[0], centre[1], 0.0))
        colour = canonical(record.get("color") or "")
        out.append(Box(record.get("part") or f"the {colour} part",
                       (abs(size[0]), abs(size[1]), height),
                       (float(x), float(y), TABLE_TOP_Z + height / 2),
                       matrix_wxyz(base @ _about_z(yaw)), COLOR_RGB.get(colour, UNKNOWN_RGB)))
    return out


def _about_z(yaw: float) -> np.ndarray:
    """The rotation matrix of a turn by `yaw` about z."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def newest_believed(db: Database, job_id: str, after: int) -> tuple[int, list[dict] | None]:
    """The job's events after seq `after`: the last seq read and the believed boxes of the
    newest rehearsal among them (None: no rehearsal there)."""
    believed = None
    while True:
        events = q.events_after(db, job_id, after, PAGE)
        for event in events:
            if event.type == REHEARSAL:
                believed = (event.data or {}).get("rehearsal", {}).get("believed", [])
        if events:
            after = events[-1].seq
        if len(events) < PAGE:
            return after, believed
