"""What the 3D view draws of the work cell besides the robot: the static fixtures, where the
parts are, the marker and the camera. Computed from the same constants and specs the simulator
builds its cell from, so the picture and the simulation agree."""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import fast_simplification
import numpy as np
import trimesh

from app.sim.camera import CameraSpec
from app.sim.marker import BORDER_LENGTH, marker_files
from app.sim.products import ProductSpec
from app.sim.robot import RobotTemplate
from app.sim.world import (
    DEPOSIT_WORLD,
    TABLE_RGB,
    TABLE_SIZE,
    TRAY_INNER,
    TRAY_WALL,
    WOOD_RGB,
    Placement,
    product_frame,
)
from app.vision.colors import COLOR_RGB

Wxyz = tuple[float, float, float, float]


def yaw_wxyz(yaw: float) -> Wxyz:
    """A rotation about world z as a (w, x, y, z) quaternion."""
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


@dataclass(frozen=True)
class Box:
    """A static box to draw: name, full extents, centre, orientation, colour."""

    name: str
    size: tuple[float, float, float]
    position: tuple[float, float, float]
    wxyz: Wxyz
    rgb: tuple[int, int, int]


def fixtures(product: ProductSpec, placement: Placement) -> list[Box]:
    """Table, tray walls and (for a raised placement) the support block, as the cell has them."""
    hz = TABLE_SIZE[2] / 2
    boxes = [Box("table", TABLE_SIZE, (0.0, -0.2, -hz), (1, 0, 0, 0), TABLE_RGB)]
    t, h = TRAY_WALL
    half_len = TRAY_INNER / 2 + t
    off = TRAY_INNER / 2 + t / 2
    dx, dy = DEPOSIT_WORLD[:2]
    walls = [((t, 2 * half_len, h), (-off, 0.0)), ((t, 2 * half_len, h), (off, 0.0)),
             ((2 * half_len, t, h), (0.0, -off)), ((2 * half_len, t, h), (0.0, off))]
    for i, (size, (ox, oy)) in enumerate(walls):
        boxes.append(Box(f"tray_{i}", size, (dx + ox, dy + oy, h / 2), (1, 0, 0, 0), WOOD_RGB))
    if placement.z > 0.0:
        base = product.base
        (x, y, _), yaw = product_frame(placement)
        c, s = math.cos(yaw), math.sin(yaw)
        cx = x + c * base.position[0] - s * base.position[1]
        cy = y + s * base.position[0] + c * base.position[1]
        margin = 0.02
        size = (base.size[0] + 2 * margin, base.size[1] + 2 * margin, placement.z)
        boxes.append(Box("support", size, (cx, cy, placement.z / 2), yaw_wxyz(yaw), WOOD_RGB))
    return boxes


def part_colors(product: ProductSpec) -> dict[str, tuple[int, int, int]]:
    """Each part's paint, as the simulator uses it."""
    return {part.id: COLOR_RGB[part.color] for part in product.parts}


def marker_pose(template: RobotTemplate) -> tuple[tuple[float, float, float], Wxyz]:
    """Where the ArUco marker lies: the template's marker-to-base offset, back in the world."""
    mx, my, _ = template.marker_to_base
    x, y, _ = template.to_world((mx, my, -template.base_pose.xyz[2]))
    return (float(x), float(y), 0.001), yaw_wxyz(template.base_pose.rpy[2])


@lru_cache(maxsize=1)
def marker_image() -> np.ndarray:
    """The marker texture (with its white border) as an RGB array."""
    png, _ = marker_files()
    return cv2.cvtColor(cv2.imread(str(png)), cv2.COLOR_BGR2RGB)


MARKER_SIDE = BORDER_LENGTH


def camera_pose(spec: CameraSpec | None = None) -> tuple[tuple[float, float, float], np.ndarray]:
    """The camera's position and 3x3 rotation in OpenCV axes (x right, y down, z forward)."""
    spec = spec or CameraSpec()
    eye = np.asarray(spec.eye, float)
    forward = np.asarray(spec.target, float) - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, spec.up)
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return tuple(eye.tolist()), np.column_stack([right, down, forward])


def matrix_wxyz(rot: np.ndarray) -> Wxyz:
    """A rotation matrix as a (w, x, y, z) quaternion."""
    q = trimesh.transformations.quaternion_from_matrix(
        np.vstack([np.column_stack([rot, np.zeros(3)]), [0, 0, 0, 1]]))
    return tuple(float(v) for v in q)  # trimesh already orders it w, x, y, z


KEEP_FACES = 0.15  # fraction of a visual mesh's triangles the view keeps
MIN_FACES = 400  # meshes this small are drawn as they are


@lru_cache(maxsize=64)
def mesh_glb(path: str, scale: tuple[float, float, float]) -> bytes:
    """A URDF mesh file (OBJ, STL, DAE...) as GLB bytes, simplified, loaded once per process.

    Loading the Panda's textured OBJs takes seconds, so every viewer session shares the result.
    """
    mesh = trimesh.load(path, force="mesh")
    if scale != (1.0, 1.0, 1.0):
        mesh.apply_scale(scale)
    mesh = simplify(mesh)
    with io.BytesIO() as buf:
        mesh.export(buf, file_type="glb")
        return buf.getvalue()


def simplify(mesh: trimesh.Trimesh, keep: float = KEEP_FACES) -> trimesh.Trimesh:
    """Fewer triangles, same look: quadric decimation, each kept vertex coloured by the mean
    of the original vertices merged into it (the texture sampled at those vertices).

    Without a GPU the browser renders in software, where the Panda's 100k visual triangles cost
    a core even while nothing moves; 15% of them look the same at the view's scale.
    """
    if len(mesh.faces) < MIN_FACES:
        return mesh
    visual = mesh.visual.to_color() if hasattr(mesh.visual, "to_color") else mesh.visual
    colors = np.asarray(visual.vertex_colors, dtype=float)
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    *_, collapses = fast_simplification.simplify(vertices, faces, target_reduction=1.0 - keep,
                                                 return_collapses=True)
    points, triangles, mapping = fast_simplification.replay_simplification(vertices, faces,
                                                                           collapses)
    kept = mapping >= 0  # -1: a vertex no face used
    sums = np.zeros((len(points), 4))
    counts = np.zeros(len(points))
    np.add.at(sums, mapping[kept], colors[kept])
    np.add.at(counts, mapping[kept], 1.0)
    rgba = (sums / np.maximum(counts, 1.0)[:, None]).round().astype(np.uint8)
    return trimesh.Trimesh(points, triangles, vertex_colors=rgba, process=False)
