"""A URDF read for what a template names (its joints and links, by name and index, in
pybullet's numbering), and the derived copy that puts a tool frame on a mount link and drops an
end effector's geometry; the file itself is never edited."""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
import threading
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as p

from app.errors import BadInput
from app.sim.light_urdf import _absolute
from app.sim.robot_fields import JointRef

TOOL_LINK = "actflex_tool"  # the link a tool frame adds to the derived URDF
TOOL_JOINT = "actflex_tool_joint"


@dataclass(frozen=True)
class Joint:
    """One joint of a loaded URDF as pybullet numbers it (its child link has the same index)."""

    index: int
    name: str
    kind: int  # pybullet JOINT_*
    link: str  # the child link's name
    parent: int  # the parent link's index (-1: the base)
    lower: float
    upper: float
    effort: float
    velocity: float

    @property
    def movable(self) -> bool:
        return self.kind in (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC)


@dataclass(frozen=True)
class UrdfInfo:
    """The joints of a URDF and its base link's name."""

    base: str
    joints: tuple[Joint, ...]

    def joint(self, ref: JointRef, what: str) -> int:
        """The index of a joint named `ref` (or `ref` itself, an index); BadInput lists the
        names there are."""
        names = {j.name: j.index for j in self.joints}
        if isinstance(ref, int):
            if not 0 <= ref < len(self.joints):
                raise BadInput(f"{what} {ref} does not exist: the URDF has joints "
                               f"0..{len(self.joints) - 1}; {self.movable_names()}")
            return ref
        if ref in names:
            return names[ref]
        links = {j.link: j.index for j in self.joints}
        if ref in links and self.joints[links[ref]].movable:  # a joint named by its link
            return links[ref]
        raise BadInput(f"{what} {ref!r} is not a joint of the URDF; {self.movable_names()}")

    def link(self, ref: JointRef, what: str) -> int:
        """The index of a link named `ref` (or `ref` itself, an index)."""
        if isinstance(ref, int):
            if not -1 <= ref < len(self.joints):
                raise BadInput(f"{what} {ref} does not exist: the URDF has links "
                               f"0..{len(self.joints) - 1}; {self.link_names()}")
            return ref
        if ref == self.base:
            return -1
        for j in self.joints:
            if j.link == ref:
                return j.index
        raise BadInput(f"{what} {ref!r} is not a link of the URDF; {self.link_names()}")

    def link_name(self, index: int) -> str:
        return self.base if index < 0 else self.joints[index].link

    def movable_names(self) -> str:
        movable = [j.name for j in self.joints if j.movable]
        return f"its movable joints are {', '.join(movable) or 'none'}"

    def link_names(self) -> str:
        return f"its links are {', '.join([self.base, *(j.link for j in self.joints)])}"

    def below(self, link: int) -> list[int]:
        """Every link under `link` (its children, theirs, ...)."""
        out, frontier = [], {link}
        for j in self.joints:  # pybullet numbers a child after its parent
            if j.parent in frontier:
                out.append(j.index)
                frontier.add(j.index)
        return out

    def as_dict(self) -> dict[str, Any]:
        """What the dry run's report shows of the URDF."""
        return {"base_link": self.base, "joints": [
            {"index": j.index, "name": j.name, "link": j.link, "movable": j.movable,
             "lower": round(j.lower, 4), "upper": round(j.upper, 4),
             "velocity": round(j.velocity, 4), "effort": round(j.effort, 4)}
            for j in self.joints]}


_lock = threading.Lock()


def sampling_ranges(limits: list[tuple[float, float]]) -> tuple[np.ndarray, np.ndarray]:
    """The (lower, upper) arrays random postures are drawn from, one row per joint's (lower,
    upper) limit: a continuous joint (no limits in the URDF, lower >= upper) turns all the way
    round, from -pi to pi."""
    lower = np.array([lo if lo < hi else -math.pi for lo, hi in limits], float)
    upper = np.array([hi if lo < hi else math.pi for lo, hi in limits], float)
    return lower, upper


def urdf_info(path: str) -> UrdfInfo:
    """The joints of the URDF at `path`, read by pybullet from a copy without geometry (the
    numbering depends on the tree alone, and meshes cost time); kept per file version."""
    stat = os.stat(path)
    return _urdf_info(str(Path(path).resolve()), stat.st_mtime_ns, stat.st_size)


@lru_cache(maxsize=64)
def _urdf_info(path: str, _mtime: int, _size: int) -> UrdfInfo:
    try:
        root = ET.fromstring(Path(path).read_bytes())
    except ET.ParseError as exc:
        raise BadInput(f"the URDF is not valid XML: {exc}") from None
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    with tempfile.NamedTemporaryFile("wb", suffix=".urdf", delete=False) as tmp:
        ET.ElementTree(root).write(tmp)
    with _lock:
        cid = p.connect(p.DIRECT)
        try:
            body = p.loadURDF(tmp.name, useFixedBase=True, physicsClientId=cid)
            base = p.getBodyInfo(body, physicsClientId=cid)[0].decode()
            joints = []
            for j in range(p.getNumJoints(body, physicsClientId=cid)):
                i = p.getJointInfo(body, j, physicsClientId=cid)
                joints.append(Joint(index=i[0], name=i[1].decode(), kind=i[2],
                                    link=i[12].decode(), parent=i[16], lower=i[8], upper=i[9],
                                    effort=i[10], velocity=i[11]))
        except p.error as exc:
            raise BadInput(f"the URDF does not load in pybullet: {exc}") from None
        finally:
            p.disconnect(physicsClientId=cid)
            os.unlink(tmp.name)
    return UrdfInfo(base=base, joints=tuple(joints))


def tool_urdf(path: str, mount: str, xyz: tuple[float, float, float],
              rpy: tuple[float, float, float], drop: list[str],
              moving: tuple[str, ...] = ()) -> str:
    """A copy of the URDF with the tool frame as a link of its own (TOOL_LINK, fixed to
    `mount` at xyz, rpy) and the geometry of the `drop` links removed (their joints fixed,
    but for the joints in `moving`: an arm joint whose link carries the cup keeps turning),
    written once into the temporary folder; its path."""
    source = Path(path)
    text = source.read_bytes()
    key = hashlib.sha256(b"\0".join([str(source.resolve()).encode(), text, json.dumps(
        [mount, list(xyz), list(rpy), sorted(drop), sorted(moving)]).encode()])).hexdigest()[:12]
    out = Path(tempfile.gettempdir()) / f"actflex-tool-{source.stem}-{key}.urdf"
    if out.is_file():
        return str(out)
    root = ET.fromstring(text)
    dropped = set(drop)
    for link in root.iter("link"):
        if link.get("name") in dropped:
            for tag in ("visual", "collision"):
                for element in link.findall(tag):
                    link.remove(element)
    for joint in root.iter("joint"):
        child = joint.find("child")
        if child is not None and child.get("link") in dropped \
                and joint.get("name") not in moving:
            joint.set("type", "fixed")
    for mesh in root.iter("mesh"):
        mesh.set("filename", _absolute(mesh.get("filename", ""), source.parent))
    for texture in root.iter("texture"):
        if texture.get("filename"):
            texture.set("filename", _absolute(texture.get("filename", ""), source.parent))
    link = ET.SubElement(root, "link", name=TOOL_LINK)
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "mass", value="0.001")
    ET.SubElement(inertial, "inertia", ixx="1e-7", iyy="1e-7", izz="1e-7", ixy="0", ixz="0",
                  iyz="0")
    joint = ET.SubElement(root, "joint", name=TOOL_JOINT, type="fixed")
    ET.SubElement(joint, "origin", xyz=" ".join(f"{v:.6g}" for v in xyz),
                  rpy=" ".join(f"{v:.6g}" for v in rpy))
    ET.SubElement(joint, "parent", link=mount)
    ET.SubElement(joint, "child", link=TOOL_LINK)
    # Written under a unique name and renamed: worker processes may do this at the same time.
    with tempfile.NamedTemporaryFile("wb", dir=out.parent, suffix=".tmp", delete=False) as tmp:
        ET.ElementTree(root).write(tmp)
    os.replace(tmp.name, out)
    return str(out)
