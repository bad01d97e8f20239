"""A copy of a URDF whose links look like their collision shapes, for the simulated cameras.

TinyRenderer's cost grows with triangles whether or not they are in view: the Panda's visual
meshes (about 9 MB of OBJ) add ~20 ms to every frame and ~0.15 s to loading the arm, while its
collision meshes have the same silhouette at a fraction of the triangles. Kinematics, collision
and the 3D view (which reads the original URDF) are unchanged.
"""

from __future__ import annotations

import copy
import hashlib
import os
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path


def _absolute(filename: str, urdf_dir: Path) -> str:
    """A mesh reference made absolute, so the copy can live anywhere."""
    if filename.startswith("package://"):
        filename = filename[len("package://"):]
    path = Path(filename)
    return str(path if path.is_absolute() else (urdf_dir / path).resolve())


def _as_collision(link: ET.Element) -> None:
    """Replace the link's visuals by one per collision element, keeping the first material."""
    collisions = link.findall("collision")
    visuals = link.findall("visual")
    if not collisions or not visuals:
        return
    material = visuals[0].find("material")
    for visual in visuals:
        link.remove(visual)
    for collision in collisions:
        visual = ET.SubElement(link, "visual")
        for tag in ("origin", "geometry"):
            if collision.find(tag) is not None:
                visual.append(copy.deepcopy(collision.find(tag)))
        if material is not None:
            visual.append(copy.deepcopy(material))


def light_urdf(urdf_path: str) -> str:
    """Path of the light copy of urdf_path, written once into the temp directory.

    Mesh paths are taken relative to the URDF's folder (`package://` included), as pybullet
    resolves the pybullet_data models.
    """
    source = Path(urdf_path)
    text = source.read_bytes()
    # Keyed by content and location: the copy points at the meshes next to this very file.
    key = hashlib.sha256(str(source.resolve()).encode() + b"\0" + text).hexdigest()[:12]
    out = Path(tempfile.gettempdir()) / f"actflex-light-{source.stem}-{key}.urdf"
    if out.is_file():
        return str(out)
    tree = ET.ElementTree(ET.fromstring(text))
    for link in tree.getroot().iter("link"):
        _as_collision(link)
    for mesh in tree.getroot().iter("mesh"):
        mesh.set("filename", _absolute(mesh.get("filename", ""), source.parent))
    # Written under a unique name and renamed: worker processes may do this at the same time.
    with tempfile.NamedTemporaryFile("wb", dir=out.parent, suffix=".tmp", delete=False) as tmp:
        tree.write(tmp)
    os.replace(tmp.name, out)
    return str(out)
