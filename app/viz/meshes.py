"""Robot meshes for the 3D view: URDF mesh files as small GLB payloads, built once per process."""

from __future__ import annotations

import io
from functools import lru_cache

import fast_simplification
import numpy as np
import trimesh

KEEP_FACES = 0.15  # fraction of a visual mesh's triangles the view keeps
MIN_FACES = 300  # parts this small are drawn as they are


@lru_cache(maxsize=64)
def mesh_glb(path: str, scale: tuple[float, float, float]) -> bytes:
    """A URDF mesh file (OBJ, STL, DAE...) as GLB bytes, simplified, loaded once per process.

    Without a GPU the browser renders in software, where the Panda's 100k visual triangles cost
    a core even while nothing moves; 15% of them, one flat colour per material, look the same
    at the view's scale. Loading takes seconds, so every viewer session shares the result.
    """
    loaded = trimesh.load(path)
    parts = list(loaded.geometry.values()) if isinstance(loaded, trimesh.Scene) else [loaded]
    scene = trimesh.Scene([simplify(part) for part in parts if len(part.faces)])
    if scale != (1.0, 1.0, 1.0):
        scene = scene.scaled(scale)
    with io.BytesIO() as buf:
        scene.export(buf, file_type="glb")
        return buf.getvalue()


def material_rgba(mesh: trimesh.Trimesh) -> np.ndarray:
    """One colour for a mesh: its texture's mean where it has one, else its material colour."""
    visual = mesh.visual
    material = getattr(visual, "material", None)
    if getattr(material, "image", None) is not None and hasattr(visual, "to_color"):
        return np.asarray(visual.to_color().vertex_colors, float).mean(axis=0)
    if material is not None and getattr(material, "main_color", None) is not None:
        return np.asarray(material.main_color, float)
    return np.asarray(getattr(visual, "main_color", (180, 180, 180, 255)), float)


def simplify(mesh: trimesh.Trimesh, keep: float = KEEP_FACES) -> trimesh.Trimesh:
    """The mesh with `keep` of its triangles (quadric decimation), in one flat colour."""
    rgba = np.clip(material_rgba(mesh), 0, 255).astype(np.uint8)
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    if len(faces) >= MIN_FACES:
        # Texture seams duplicate vertices; welded first, the decimation leaves no holes there.
        welded = trimesh.Trimesh(vertices, faces, process=True)
        vertices, faces = fast_simplification.simplify(
            np.asarray(welded.vertices), np.asarray(welded.faces), target_reduction=1.0 - keep)
    return trimesh.Trimesh(vertices, faces, process=False,
                           vertex_colors=np.tile(rgba, (len(vertices), 1)))
