"""A template in the URDF's own words, resolved: joint and link names turned into pybullet
indices, the tool frame put on its mount link (and a gripper's geometry dropped) in a derived
copy of the URDF, and what the template leaves out taken from the URDF or derived.

`resolve(template)` returns a template with indices only and every field filled, which is
what the cell, the arm, the rehearsal world and the 3D view work on; the template as written
(names, fields left out) is what the API shows. What each derived value came from is in
`derived(template)`. The URDF is never edited: the derived copy lives in the temporary folder,
its meshes referred to by absolute path, as the light copy of app.sim.light_urdf does.
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import tempfile
import threading
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import pybullet as p

from app.errors import BadInput
from app.sim.light_urdf import _absolute
from app.sim.robot import RobotTemplate
from app.sim.robot_fields import JointRef
from app.sim.robot_tools import resolved_tools

TOOL_LINK = "actflex_tool"  # the link a tool frame adds to the derived URDF
TOOL_JOINT = "actflex_tool_joint"
# The acceleration a template that gives none gets: full speed in a quarter of a second.
ACCEL_PER_VELOCITY = 4.0
DEFAULT_VELOCITY = 1.0  # rad/s for a joint whose URDF gives no velocity limit
DEFAULT_EFFORT = 0.0  # no effort limit in the URDF: 0 (unknown)
# Where the marker lies in the world when a template gives no marker_to_base: the spot the
# standard templates put it at, inside the camera image; and the tool height above the detected
# surface at which a pick starts.
MARKER_SPOT = (-0.4, -0.8)
MARKER_PICK_HEIGHT = 0.05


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
              rpy: tuple[float, float, float], drop: list[str]) -> str:
    """A copy of the URDF with the tool frame as a link of its own (TOOL_LINK, fixed to
    `mount` at xyz, rpy) and the geometry of the `drop` links removed (their joints fixed),
    written once into the temporary folder; its path."""
    source = Path(path)
    text = source.read_bytes()
    key = hashlib.sha256(b"\0".join([str(source.resolve()).encode(), text, json.dumps(
        [mount, list(xyz), list(rpy), sorted(drop)]).encode()])).hexdigest()[:12]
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
        if child is not None and child.get("link") in dropped:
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


def resolve(template: RobotTemplate) -> RobotTemplate:
    """The template with indices only and every field filled (see the module's doc); a
    resolved template comes back as it is. BadInput names what the URDF lacks."""
    if template._resolved:
        return template
    key = json.dumps(template.model_dump(mode="json"), sort_keys=True)
    return _copy(_resolve(key, template.urdf_path(), template))


def _copy(resolved: RobotTemplate) -> RobotTemplate:
    """A copy of a cached resolution, private attributes and all (model_copy keeps them)."""
    out = resolved.model_copy(deep=True)
    out._derived = copy.deepcopy(resolved._derived)
    return out


_resolved_cache: dict[tuple[str, str, int, int], RobotTemplate] = {}


def _resolve(key: str, path: str, template: RobotTemplate) -> RobotTemplate:
    stat = os.stat(path)
    cache_key = (key, path, stat.st_mtime_ns, stat.st_size)
    if cache_key in _resolved_cache:
        return _resolved_cache[cache_key]
    resolved = _resolve_now(template, path)
    if len(_resolved_cache) > 64:
        _resolved_cache.clear()
    _resolved_cache[cache_key] = resolved
    return resolved


def _resolve_now(template: RobotTemplate, path: str) -> RobotTemplate:
    info = urdf_info(path)
    derived: dict[str, Any] = {}
    # Names first, against the URDF as written: indices of an old template are its numbers.
    arm = [info.joint(j, "arm joint") for j in template.arm_joints]
    for j in arm:
        if not info.joints[j].movable:
            raise BadInput(f"arm joint {template.arm_joints[arm.index(j)]!r} "
                           f"({info.joints[j].name}) is not a movable joint; "
                           f"{info.movable_names()}")
    fixed = {info.joint(j, "fixed joint"): q for j, q in template.fixed_joints.items()}
    coupled = {info.joint(c, "coupled joint"): {info.joint(a, "arm joint"): k
                                                for a, k in terms.items()}
               for c, terms in template.coupled_joints.items()}
    for c, terms in coupled.items():
        if c in arm or not set(terms) <= set(arm):
            raise BadInput(f"coupled joint {info.joints[c].name} must be driven by arm joints "
                           "only")
    mount = info.link(template.mount_link(), "tool link" if template.tool is None or
                      template.tool.mount is None else "tool.mount")
    if mount < 0:
        raise BadInput("the cup cannot be mounted on the base link")
    tool = template.tool
    urdf_file, tool_index, written = path, mount, info
    if tool is not None and tool.moves_the_frame():
        drop_idx = info.below(mount) if tool.drop == "below_mount" else \
            [info.link(d, "tool.drop link") for d in tool.drop]
        keep_idx = {info.link(k, "tool.keep link") for k in tool.keep}
        drop_idx = [d for d in drop_idx if d not in keep_idx and d >= 0]
        # The arm's own links, up to the link its last joint moves, keep their geometry; the
        # end effector from there on (a gripper's housing and fingers) may go.
        arm_links = set(_chain(info, info.joints[arm[-1]].parent)) | set(coupled)
        if set(drop_idx) & arm_links:
            named = ", ".join(info.link_name(d) for d in sorted(set(drop_idx) & arm_links))
            raise BadInput(f"tool.drop names links of the arm itself ({named}); drop only "
                           "links of the end effector, from the link the last arm joint "
                           "moves on")
        names = {j.index: j.name for j in info.joints}
        urdf_file = tool_urdf(path, info.link_name(mount), tool.xyz, tool.rpy,
                              [info.link_name(d) for d in drop_idx])
        tooled = urdf_info(urdf_file)
        by_name = {j.name: j.index for j in tooled.joints}
        arm = [by_name[names[j]] for j in arm]
        # Joints of dropped links are fixed now: nothing holds them any more.
        fixed = {by_name[names[j]]: q for j, q in fixed.items()
                 if tooled.joints[by_name[names[j]]].movable}
        coupled = {by_name[names[c]]: {by_name[names[a]]: k for a, k in terms.items()}
                   for c, terms in coupled.items()}
        tool_index = tooled.link(TOOL_LINK, "tool link")
        derived["dropped_links"] = [info.link_name(d) for d in drop_idx]
        derived["tool_frame"] = {"xyz": list(tool.xyz), "rpy": list(tool.rpy)}
        info = tooled
    limits = _limits(template, [info.joints[j] for j in arm], derived)
    marker = template.marker_to_base
    if marker is None:
        marker = _marker_to_base(template)
        derived["marker_to_base"] = {"value": list(marker), "from": "base_pose and the cell: "
                                     f"the marker at {list(MARKER_SPOT)} in the world"}
    resolved = template.model_copy(update={
        "arm_joints": arm, "fixed_joints": fixed, "coupled_joints": coupled,
        "tool_link": tool_index, "tool_offset": template.cup_length(), "tool": None,
        "tools": resolved_tools(template.tools, written, info), "marker_to_base": marker, **limits})
    resolved._urdf_file, resolved._roots = urdf_file, template._roots
    derived["arm_joints"] = [info.joints[j].name for j in arm]
    derived["tool_link"] = info.link_name(tool_index)
    derived["mount_link"] = info.link_name(tool_index if tool is None or not
                                           tool.moves_the_frame() else info.joints[
                                               tool_index].parent)
    resolved._resolved = True
    resolved._derived = derived
    if template.home is None:  # the cell suggests one (app.sim.cell, app.sim.workspace)
        resolved = with_home(resolved, _middle(info, arm), provisional=True)
    return resolved


def with_home(template: RobotTemplate, home: list[float], *, provisional: bool = False,
              detail: str | None = None, ok: bool = True) -> RobotTemplate:
    """A resolved template with `home` (private attributes kept); `provisional` marks a home
    only to build the cell that suggests the real one."""
    out = template.model_copy(update={"home": [float(v) for v in home]})
    out._urdf_file, out._roots, out._resolved = (template._urdf_file, template._roots,
                                                 template._resolved)
    out._derived = copy.deepcopy(template._derived or {})
    out._derived["home"] = {"value": out.home, "provisional": provisional, "ok": ok,
                            "from": detail or "a posture to start from"}
    return out


def home_is_provisional(template: RobotTemplate) -> bool:
    """Whether the template's home only stands in until a suggested one is computed."""
    return bool((template._derived or {}).get("home", {}).get("provisional"))


def _chain(info: UrdfInfo, link: int) -> list[int]:
    """The links from the base to `link`, inclusive."""
    out = []
    while link >= 0:
        out.append(link)
        link = info.joints[link].parent
    return out


def _middle(info: UrdfInfo, arm: list[int]) -> list[float]:
    """A posture to start from: 0 where the range holds it, else the middle of the range."""
    out = []
    for j in arm:
        lo, hi = info.joints[j].lower, info.joints[j].upper
        out.append(0.0 if hi <= lo or lo <= 0.0 <= hi else round((lo + hi) / 2, 3))
    return out


def _limits(template: RobotTemplate, joints: list, derived: dict) -> dict[str, list[float]]:
    """Velocity and effort limits from the URDF unless given, and the default acceleration."""
    out: dict[str, list[float]] = {}
    velocity = template.max_velocity
    if velocity is None:
        velocity = [j.velocity if j.velocity > 0 else DEFAULT_VELOCITY for j in joints]
        missing = [j.name for j in joints if j.velocity <= 0]
        derived["max_velocity"] = {"value": velocity, "from": "the URDF's <limit velocity>"
                                   + (f"; {DEFAULT_VELOCITY} rad/s for {', '.join(missing)}, "
                                      "which it gives none" if missing else "")}
        out["max_velocity"] = velocity
    if template.max_acceleration is None:
        accel = [round(ACCEL_PER_VELOCITY * v, 3) for v in velocity]
        derived["max_acceleration"] = {"value": accel, "from": "the default: "
                                       f"{ACCEL_PER_VELOCITY:g} x the velocity limit (full "
                                       "speed in 0.25 s)"}
        out["max_acceleration"] = accel
    if template.max_effort is None:
        effort = [j.effort if j.effort > 0 else DEFAULT_EFFORT for j in joints]
        derived["max_effort"] = {"value": effort, "from": "the URDF's <limit effort>"}
        out["max_effort"] = effort
    return out


def _marker_to_base(template: RobotTemplate) -> tuple[float, float, float]:
    """marker_to_base that puts the marker at MARKER_SPOT in the world, whatever base_pose."""
    x, y, _ = template.to_base((*MARKER_SPOT, 0.0))
    return (round(float(x), 4), round(float(y), 4), MARKER_PICK_HEIGHT)


def derived(template: RobotTemplate) -> dict[str, Any]:
    """Where a resolved template's values came from (empty for one not resolved)."""
    return copy.deepcopy(template._derived or {})

