"""What a tab of the 3D view draws into its client's scene: the cell, the robot and the parts of
a job (or of a robot's dry run), and the marks that grow with the job (tool path, keypoints).
The Session (app/viz/session.py) keeps the handles and decides when to draw."""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
import pybullet as p
import viser

from app.sim.gripper import CUP_RADIUS
from app.store.outcome import step_labels
from app.store.tables import Step
from app.viz import cell
from app.viz.kinematics import RobotModel, Visual
from app.viz.meshes import mesh_glb
from app.viz.reach_shell import shell
from app.viz.timeline import Timeline

ROOT = "/job"
KEYPOINT_RGB = (230, 0, 230)
# One colour per step for the tool path (step None: before the first step).
WORKSPACE_RGB = (20, 110, 230)
WORKSPACE_OPACITY = 0.2
PATH_RGB = [(20, 110, 230), (230, 120, 20), (30, 160, 80), (200, 40, 160), (120, 80, 200),
            (20, 170, 180), (180, 150, 20)]


def draw_cell(scene: viser.SceneApi, layout: cell.Layout) -> Any:
    """The cell's fixtures, marker, camera and labels; returns the camera's frustum."""
    for box in layout.fixtures:
        scene.add_box(f"{ROOT}/cell/{box.name}", color=box.rgb, dimensions=box.size,
                      position=box.position, wxyz=box.wxyz, cast_shadow=False)
    pos, quat = layout.marker
    scene.add_image(f"{ROOT}/cell/marker", cell.marker_image(), cell.MARKER_SIDE,
                    cell.MARKER_SIDE, position=pos, wxyz=quat, cast_shadow=False)
    eye, quat = layout.camera
    frustum = scene.add_camera_frustum(
        f"{ROOT}/cell/camera", fov=layout.camera_fov, aspect=layout.camera_aspect,
        scale=0.12, thickness=0.006, color=(40, 40, 40), position=eye, wxyz=quat)
    scene.add_label(f"{ROOT}/cell/camera/label", "camera", position=(0.0, -0.05, 0.0))
    dx, dy, _ = layout.deposit
    scene.add_label(f"{ROOT}/cell/deposit", "deposit", position=(dx, dy + 0.15, 0.06))
    return frustum


def draw_robot(scene: viser.SceneApi, model: RobotModel, log: logging.Logger) -> dict[int, Any]:
    """The robot's links and their visuals; returns the link frames."""
    links = {}
    for link in model.links:
        links[link] = scene.add_frame(f"{ROOT}/robot/link{link}", show_axes=False)
    for k, visual in enumerate(model.visuals):
        add_visual(scene, f"{ROOT}/robot/link{visual.link}/v{k}", visual, log)
    return links


class ToolMarks:
    """The tools drawn on the tool link: the vacuum cup and a gripper of its own (the arm's own
    fingers are links of its URDF, drawn with it). On a tool changer the scene frames say which
    is on: a frame with finger values has the jaws on, one without the cup."""

    def __init__(self, scene: viser.SceneApi, model: RobotModel, log: logging.Logger):
        template, self.model = model.template, model
        tool = f"{ROOT}/robot/link{template.tool_link}"
        kinds = template.tool_kinds()
        self.cup = None if "suction" not in kinds else scene.add_cylinder(
            f"{tool}/cup", radius=CUP_RADIUS, height=template.tool_offset, color=(50, 50, 56),
            position=(0.0, 0.0, template.tool_offset / 2))
        self.jaws, self.links = None, {}
        if model.gripper is not None:
            self.jaws = scene.add_frame(f"{tool}/jaws", show_axes=False)
            for link in model.gripper_poses(None):
                self.links[link] = scene.add_frame(f"{tool}/jaws/link{link}", show_axes=False)
            for k, visual in enumerate(model.gripper_visuals):
                add_visual(scene, f"{tool}/jaws/link{visual.link}/v{k}", visual, log)
        self.pose(None)

    def pose(self, fingers: list[float] | None) -> None:
        """Show the tool on and put a gripper's fingers where the frame has them."""
        jaws_on = fingers is not None or self.cup is None
        if self.cup is not None:
            self.cup.visible = not jaws_on or self.jaws is None
        if self.jaws is None:
            return
        self.jaws.visible = jaws_on
        for link, (pos, quat) in self.model.gripper_poses(fingers).items():
            self.links[link].position, self.links[link].wxyz = pos, quat


def draw_workspace(scene: viser.SceneApi, template: Any, workspace: dict[str, Any] | None
                   ) -> bool:
    """The tool-down workspace of the robot's dry run around its base (app/viz/reach_shell.py):
    a translucent sail and arcs, labelled; whether there was one to draw."""
    drawn = shell(template, workspace) if workspace else None
    if drawn is None:
        return False
    name = f"{ROOT}/workspace"
    scene.add_mesh_simple(f"{name}/sail", drawn.vertices.astype(np.float32), drawn.faces,
                          color=WORKSPACE_RGB, opacity=WORKSPACE_OPACITY, side="double",
                          cast_shadow=False, receive_shadow=False)
    scene.add_line_segments(f"{name}/arcs", points=drawn.arcs, colors=WORKSPACE_RGB,
                            thickness=0.002)
    scene.add_label(f"{name}/label", "tool-down workspace (the dry run's, cup pointing down)",
                    position=drawn.label_at)
    return True


def add_visual(scene: viser.SceneApi, name: str, v: Visual, log: logging.Logger) -> None:
    """One visual of a link: its mesh, or the box, sphere, cylinder or capsule it is."""
    rgb = tuple(int(255 * c) for c in v.rgba[:3])
    kw: dict[str, Any] = {"position": v.position, "wxyz": v.wxyz}
    if v.mesh_file:
        try:
            scene.add_glb(name, mesh_glb(v.mesh_file, v.mesh_scale), **kw)
            return
        except Exception:  # a mesh trimesh cannot read still gets a stand-in below
            log.exception("cannot load mesh %s", v.mesh_file)
        scene.add_icosphere(name, radius=0.03, color=rgb, **kw)
    elif v.geometry == p.GEOM_BOX:
        scene.add_box(name, color=rgb, dimensions=v.dimensions[:3], **kw)
    elif v.geometry == p.GEOM_SPHERE:
        scene.add_icosphere(name, radius=v.dimensions[0], color=rgb, **kw)
    elif v.geometry in (p.GEOM_CYLINDER, p.GEOM_CAPSULE):  # along z, as URDF and viser
        length, radius = v.dimensions[0], v.dimensions[1]
        scene.add_frame(name, show_axes=False, **kw)
        scene.add_cylinder(f"{name}/body", radius=radius, height=length, color=rgb)
        if v.geometry == p.GEOM_CAPSULE:
            for end in (-1, 1):
                scene.add_icosphere(f"{name}/end{end}", radius=radius, color=rgb,
                                    position=(0.0, 0.0, end * length / 2))


def draw_parts(scene: viser.SceneApi, layout: cell.Layout) -> dict[str, Any]:
    """The product's parts where the cell put them (until the first frame arrives)."""
    parts = {}
    for box in layout.parts:
        parts[box.name] = scene.add_box(
            f"{ROOT}/parts/{box.name}", color=box.rgb, dimensions=box.size,
            position=box.position, wxyz=box.wxyz)
    return parts


def draw_keypoints(scene: viser.SceneApi, model: RobotModel, steps: list[Step],
                   drawn: set[int]) -> None:
    """A labelled marker at each step's keypoint not in `drawn` (which it adds to)."""
    template = model.template
    labels = step_labels(steps)  # "green cell 2": the monitor's names
    for step, label in zip(steps, labels, strict=True):
        if step.point_3d is None or step.index in drawn:
            continue
        drawn.add(step.index)
        world = template.to_world(step.point_3d)
        name = f"{ROOT}/keypoints/k{step.index}"
        scene.add_icosphere(name, radius=0.012, color=KEYPOINT_RGB,
                            position=tuple(world.tolist()))
        # Stacked parts have keypoints a few cm apart: stagger the labels in height so
        # neighbouring steps' labels do not print over each other.
        scene.add_label(f"{name}/label", f"{step.index + 1}. {label}",
                        position=(0.0, 0.0, 0.03 + 0.045 * (step.index % 4)))


def draw_path(scene: viser.SceneApi, timeline: Timeline, counts: dict[int | None, int]) -> None:
    """The tool path per step, redrawn for the steps whose segment count in `counts` grew."""
    for step, segments in timeline.path_segments().items():
        if counts.get(step) == len(segments):
            continue
        counts[step] = len(segments)
        rgb = PATH_RGB[(step + 1 if step is not None else 0) % len(PATH_RGB)]
        scene.add_line_segments(f"{ROOT}/path/s{step}", points=segments.astype(np.float32),
                                colors=rgb, thickness=0.004)
