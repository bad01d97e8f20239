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
import json
import os
from typing import Any

from app.errors import BadInput
from app.sim.idle_limbs import tucked_postures
from app.sim.robot import RobotTemplate
from app.sim.robot_defaults import REACH_SAMPLES, chain_joints, sampled_reach, written_card
from app.sim.robot_tools import resolved_tools
from app.sim.tool_suggest import suggest_frame
from app.sim.urdf_model import TOOL_LINK, UrdfInfo, tool_urdf, urdf_info

# The acceleration a template that gives none gets: full speed in a quarter of a second.
ACCEL_PER_VELOCITY = 4.0
DEFAULT_VELOCITY = 1.0  # rad/s for a joint whose URDF gives no velocity limit
DEFAULT_EFFORT = 0.0  # no effort limit in the URDF: 0 (unknown)
# Where the marker lies in the world when a template gives no marker_to_base: the spot the
# standard templates put it at, inside the camera image; and the tool height above the detected
# surface at which a pick starts.
MARKER_SPOT = (-0.4, -0.8)
MARKER_PICK_HEIGHT = 0.05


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
    mount = info.link(template.mount_link(), "tool link" if template.tool is None or
                      template.tool.mount is None else "tool.mount")
    if mount < 0:
        raise BadInput("the cup cannot be mounted on the base link")
    if template.arm_joints is None:
        template = _with_chain(template, info, mount, derived)
    arm, fixed, coupled = _joint_indices(template, info)
    tool, how = template.tool, ""
    if tool is not None and tool.derives():
        template, how = _derived_frame(template, path, info, mount, arm)
        tool = template.tool
    urdf_file, tool_index, written = path, mount, info
    if tool is not None and tool.moves_the_frame():
        urdf_file, arm, fixed, coupled, tool_index, info = _with_tool_frame(
            template, path, info, mount, arm, fixed, coupled, derived)
        if how:
            derived["tool_frame"]["from"] = how
    fixed = _with_tucked_limbs(template, urdf_file, info, arm, fixed, coupled, tool_index,
                               derived)
    limits = _limits(template, [info.joints[j] for j in arm], derived)
    marker = template.marker_to_base
    if marker is None:
        marker = _marker_to_base(template)
        derived["marker_to_base"] = {"value": list(marker), "from": "base_pose and the cell: "
                                     f"the marker at {list(MARKER_SPOT)} in the world"}
    written_out = _written_out(template, urdf_file, arm, fixed, tool_index, derived)
    resolved = template.model_copy(update={
        "arm_joints": arm, "fixed_joints": fixed, "coupled_joints": coupled,
        "tool_link": tool_index, "tool_offset": template.cup_length(), "tool": None,
        "tools": resolved_tools(template.tools, written, info), "marker_to_base": marker,
        **limits, **written_out})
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


def _with_chain(template: RobotTemplate, info: UrdfInfo, mount: int,
                derived: dict) -> RobotTemplate:
    """The template with the arm joints of the chain to its mount link, by name."""
    names = [info.joints[j].name for j in chain_joints(template, info, mount)]
    if template.home is not None and len(template.home) != len(names):
        raise BadInput(f"home has {len(template.home)} values but the arm found from the base "
                       f"to {info.link_name(mount)!r} has {len(names)} joints: "
                       f"{', '.join(names)}")
    derived["arm_joints_from"] = (f"the movable joints from the base to "
                                  f"{info.link_name(mount)!r}")
    return template.model_copy(update={"arm_joints": names})


def _with_tucked_limbs(template: RobotTemplate, urdf_file: str, info: UrdfInfo, arm: list[int],
                       fixed: dict, coupled: dict, tool_link: int, derived: dict) -> dict:
    """The held joints and, held with them, the tucked postures of the limbs the job does not
    use (app.sim.idle_limbs)."""
    mount = tool_link if info.link_name(tool_link) != TOOL_LINK else info.joints[tool_link].parent
    tucked = tucked_postures(template, urdf_file, info, arm, fixed, coupled, mount)
    if tucked["limbs"]:
        derived["idle_limbs"] = {"value": {info.joints[j].name: q
                                           for j, q in tucked["joints"].items()},
                                 "from": "; ".join(tucked["limbs"])}
    return {**fixed, **tucked["joints"]}


def _written_out(template: RobotTemplate, urdf_file: str, arm: list[int], fixed: dict,
                 tool_link: int, derived: dict) -> dict[str, Any]:
    """The reach and the card of a template that gives none (app.sim.robot_defaults)."""
    out: dict[str, Any] = {}
    reach = template.reach
    if reach is None:
        reach = sampled_reach(urdf_file, arm, fixed, tool_link, template.cup_length())
        derived["reach"] = {"value": reach, "from": "the farthest the cup's tip gets from the "
                            f"base over {REACH_SAMPLES} random postures"}
        out["reach"] = reach
    if template.card is None:
        out["card"] = written_card(template, len(arm), reach)
        derived["card"] = {"value": out["card"], "from": "written from the template"}
    return out


def _joint_indices(template: RobotTemplate, info: Any) -> tuple[list[int], dict, dict]:
    """The arm, fixed and coupled joints as indices of the URDF as written (names looked up,
    an old template's indices kept), each checked for what it must be."""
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
    return arm, fixed, coupled


def _with_tool_frame(template: RobotTemplate, path: str, info: Any, mount: int,
                     arm: list[int], fixed: dict, coupled: dict, derived: dict) -> tuple:
    """The derived URDF with the tool frame on the mount link and the dropped links gone, and
    the joints and tool link as its indices: (urdf file, arm, fixed, coupled, tool link,
    its info)."""
    tool = template.tool
    assert tool is not None
    drop_idx = _dropped(template, info, mount)
    # The arm's own links, up to the link its last joint moves, keep their geometry; the end
    # effector from there on (a gripper's housing and fingers) may go.
    arm_links = set(_chain(info, info.joints[arm[-1]].parent)) | set(coupled)
    if set(drop_idx) & arm_links:
        named = ", ".join(info.link_name(d) for d in sorted(set(drop_idx) & arm_links))
        raise BadInput(f"tool.drop names links of the arm itself ({named}); drop only links "
                       "of the end effector, from the link the last arm joint moves on")
    names = {j.index: j.name for j in info.joints}
    urdf_file = tool_urdf(path, info.link_name(mount), tool.xyz, tool.rpy,
                          [info.link_name(d) for d in drop_idx],
                          tuple(info.joints[j].name for j in arm))
    tooled = urdf_info(urdf_file)
    by_name = {j.name: j.index for j in tooled.joints}
    arm = [by_name[names[j]] for j in arm]
    # Joints of dropped links are fixed now: nothing holds them any more.
    fixed = {by_name[names[j]]: q for j, q in fixed.items()
             if tooled.joints[by_name[names[j]]].movable}
    coupled = {by_name[names[c]]: {by_name[names[a]]: k for a, k in terms.items()}
               for c, terms in coupled.items()}
    derived["dropped_links"] = [info.link_name(d) for d in drop_idx]
    derived["tool_frame"] = {"xyz": list(tool.xyz), "rpy": list(tool.rpy)}
    return urdf_file, arm, fixed, coupled, tooled.link(TOOL_LINK, "tool link"), tooled


def _dropped(template: RobotTemplate, info: UrdfInfo, mount: int) -> list[int]:
    """The links whose geometry the tool frame removes (`tool.drop` less `tool.keep`)."""
    tool = template.tool
    assert tool is not None
    drop_idx = info.below(mount) if tool.drop == "below_mount" else \
        [info.link(d, "tool.drop link") for d in tool.drop]
    keep_idx = {info.link(k, "tool.keep link") for k in tool.keep}
    return [d for d in drop_idx if d not in keep_idx and d >= 0]


def _derived_frame(template: RobotTemplate, path: str, info: UrdfInfo, mount: int,
                   arm: list[int]) -> tuple[RobotTemplate, str]:
    """The template with its "suggested" tool frame values derived from the URDF, at its
    home (or the middle of the joint ranges), and how they were found."""
    tool = template.tool
    assert tool is not None
    posture = dict(zip(arm, template.home or _middle(info, arm), strict=False))
    xyz, rpy, how = suggest_frame(path, info, mount, arm, posture, tool.xyz, tool.rpy,
                                  [info.link_name(d) for d in _dropped(template, info, mount)])
    return template.model_copy(update={"tool": tool.model_copy(update={
        "xyz": xyz, "rpy": rpy})}), how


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

