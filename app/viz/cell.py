"""What the 3D view draws of the work cell besides the robot: fixtures, parts, marker, camera.

The layout is read from a `SimCell` built for the job's robot, product, placement and realism
options, so the picture is the simulator's own geometry (template deposits, tray sizes,
supports, a randomised cell's clutter, tints and camera pose) and never a second copy of its
rules: the same seed rebuilds the same cell, so nothing extra is stored. The cell is closed
again at once; only numbers are kept. (The table's texture is not drawn, only its tint.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import cv2
import numpy as np
import pybullet as p
import trimesh

from app.sim.cell import SimCell
from app.sim.marker import BORDER_LENGTH, marker_files
from app.sim.products import ProductSpec
from app.sim.robot import RobotTemplate
from app.viz.kinematics import wxyz

Vec3 = tuple[float, float, float]
Wxyz = tuple[float, float, float, float]
MARKER_SIDE = BORDER_LENGTH


@dataclass(frozen=True)
class Box:
    """A box to draw: name, full extents, centre, orientation, colour."""

    name: str
    size: Vec3
    position: Vec3
    wxyz: Wxyz
    rgb: tuple[int, int, int]


@dataclass
class Layout:
    """The static cell of one job and where its parts start."""

    fixtures: list[Box] = field(default_factory=list)  # table, tray, support, clutter, stand
    parts: list[Box] = field(default_factory=list)  # at rest, before the first frame
    marker: tuple[Vec3, Wxyz] = ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
    camera: tuple[Vec3, Wxyz] = ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0, 0.0))
    camera_fov: float = math.radians(45.0)  # vertical, radians
    camera_aspect: float = 640 / 480
    deposit: Vec3 = (0.0, 0.7, 0.5)


def _boxes(cid: int, body: int, name: str) -> list[Box]:
    """The box visuals of a static body, in the world."""
    base_pos, base_quat = p.getBasePositionAndOrientation(body, physicsClientId=cid)
    out = []
    for k, shape in enumerate(p.getVisualShapeData(body, physicsClientId=cid)):
        if shape[2] != p.GEOM_BOX:
            continue
        pos, quat = p.multiplyTransforms(base_pos, base_quat, shape[5], shape[6])
        rgb = tuple(int(round(255 * c)) for c in shape[7][:3])
        out.append(Box(f"{name}_{k}", tuple(shape[3]), tuple(pos), wxyz(quat), rgb))
    return out


def layout(product: ProductSpec, template: RobotTemplate,
           placement: dict[str, float] | None, *, realism: dict | None = None) -> Layout:
    """Build the job's cell once in a private pybullet client and read off what to draw."""
    cell = SimCell(product, template, placement or {}, realism=realism)
    try:
        cid, scene = cell.cid, cell.scene
        out = Layout(deposit=tuple(float(v) for v in cell.deposit_world))
        out.fixtures += _boxes(cid, scene.table, "table")
        out.fixtures += _boxes(cid, scene.tray, "tray")
        if scene.support is not None:
            out.fixtures += _boxes(cid, scene.support, "support")
        for item, body in zip(cell.clutter, scene.clutter, strict=True):
            out.fixtures += _boxes(cid, body, f"clutter_{item.name}")
        if scene.tooling:  # a tool changer's stand (its parked tool changes during a job)
            out.fixtures += _boxes(cid, scene.tooling[0], "tool_stand")
        for part in product.parts:
            body = scene.parts.get(part.id)
            if body is None:
                continue
            pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=cid)
            out.parts.append(Box(part.id, tuple(part.size), tuple(pos), wxyz(quat),
                                 cell.part_rgb[part.id]))
        pos, quat = p.getBasePositionAndOrientation(cell.marker, physicsClientId=cid)
        out.marker = (tuple(pos), wxyz(quat))
        rot, eye = cell.camera.pose()  # OpenCV axes, as viser's frustums use
        out.camera = (tuple(float(v) for v in eye), matrix_wxyz(rot))
        spec = cell.camera.spec
        out.camera_fov, out.camera_aspect = math.radians(spec.fov_deg), spec.width / spec.height
        return out
    finally:
        cell.close()


@lru_cache(maxsize=1)
def marker_image() -> np.ndarray:
    """The marker texture (with its white border) as an RGB array."""
    png, _ = marker_files()
    return cv2.cvtColor(cv2.imread(str(png)), cv2.COLOR_BGR2RGB)


def matrix_wxyz(rot: np.ndarray) -> Wxyz:
    """A rotation matrix as a (w, x, y, z) quaternion."""
    m = np.eye(4)
    m[:3, :3] = rot
    q = trimesh.transformations.quaternion_from_matrix(m)  # already ordered w, x, y, z
    return tuple(float(v) for v in q)
