"""Dry-run checks of what the work camera sees: the marker inside its image and the arm at home
out of the way of the product and the marker; and the renders of the cell for the report."""

from __future__ import annotations

import base64
import math

import cv2
import numpy as np
import pybullet as p

from app.sim.cell import SimCell
from app.sim.cell_suggestions import MAX_HIDDEN, hidden_at
from app.sim.marker import BORDER_LENGTH
from app.sim.validate_report import Check

IMAGE_MARGIN_PX = 10  # the marker's white border must lie this far inside the image
# The world spot the standard templates put their marker at (inside the camera image).
MARKER_SPOT = (-0.4, -0.8)
OVERVIEW = {"eye": (1.5, -1.6, 1.3), "target": (0.0, -0.1, 0.3), "size": (480, 360)}


def _marker_corners(cell: SimCell) -> list[tuple[float, float, float]]:
    """The world corners of the marker's white border."""
    x, y = cell._marker_xy()
    yaw, h = cell.template.base_pose.rpy[2], BORDER_LENGTH / 2
    c, s = math.cos(yaw), math.sin(yaw)
    return [(x + c * u - s * v, y + s * u + c * v, 0.0)
            for u, v in ((-h, -h), (h, -h), (h, h), (-h, h))]


def check_marker(cell: SimCell) -> Check:
    """The marker (where marker_to_base puts it) lies inside the work camera's image."""
    spec = cell.camera.spec
    pixels = [cell.camera.project(pt) for pt in _marker_corners(cell)]
    m = IMAGE_MARGIN_PX
    inside = all(uv is not None and m <= uv[0] <= spec.width - m and m <= uv[1] <= spec.height - m
                 for uv in pixels)
    where = [round(v, 3) for v in cell._marker_xy()]
    data = {"marker_world_xy": where,
            "corners_px": [None if uv is None else [round(float(v)) for v in uv] for uv in pixels]}
    if inside:
        return Check("marker_in_image", True, f"the marker at {where} (world) is inside the "
                     "camera image", data=data)
    spot = cell.template.to_base((*MARKER_SPOT, 0.0))
    z = cell.template.marker_to_base[2]
    return Check("marker_in_image", False, f"the marker at {where} (world) falls outside the "
                 f"camera image (corners at pixels {data['corners_px']}, image "
                 f"{spec.width}x{spec.height})",
                 f"marker_to_base: [{spot[0]:.3f}, {spot[1]:.3f}, {z}] puts it at "
                 f"{list(MARKER_SPOT)} in the world, where the other robots' lies", data)


def check_view(cell: SimCell, suggested: dict | None = None) -> Check:
    """At home the arm hides neither the product nor the marker from the work camera; a
    failure suggests the suggested home (app.sim.cell_suggestions.suggest_home) when it is clear."""
    hidden = hidden_at(cell, cell.arm.home)
    data = {"hidden": hidden}
    if max(hidden.values()) > MAX_HIDDEN:
        worst = ", ".join(f"{v:.0%} of the {k}" for k, v in hidden.items() if v > MAX_HIDDEN)
        better = (f"home: {suggested['home']} ({suggested['detail']})"
                  if suggested and suggested.get("ok") else None)
        return Check("home_out_of_view", False, f"at home the arm hides {worst} from the "
                     "work camera", better or "turn the first joint of home away from the "
                     "camera (the camera looks from the front, -y, towards the product) or fold "
                     "the arm behind the product", data)
    return Check("home_out_of_view", True, "at home the arm hides "
                 f"{hidden['product']:.0%} of the product and {hidden['marker']:.0%} of the "
                 "marker", data=data)


def _png_uri(rgb: np.ndarray) -> str:
    ok, png = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR))
    assert ok
    return "data:image/png;base64," + base64.b64encode(png.tobytes()).decode()


def views(cell: SimCell) -> dict[str, str]:
    """The arm at home as the work camera sees it, and from a corner of the cell."""
    camera = _png_uri(cell.camera.render().rgb)
    w, h = OVERVIEW["size"]
    view = p.computeViewMatrix(OVERVIEW["eye"], OVERVIEW["target"], (0, 0, 1),
                               physicsClientId=cell.cid)
    proj = p.computeProjectionMatrixFOV(50.0, w / h, 0.05, 10.0, physicsClientId=cell.cid)
    _, _, rgba, _, _ = p.getCameraImage(w, h, view, proj, renderer=p.ER_TINY_RENDERER,
                                        flags=p.ER_NO_SEGMENTATION_MASK,
                                        physicsClientId=cell.cid)
    overview = np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3]
    return {"camera": camera, "overview": _png_uri(overview)}
