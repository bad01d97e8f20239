"""Forward kinematics for the 3D view: the robot's URDF in a private pybullet DIRECT client.

The worker stores only arm joint positions; the viewer turns them into link poses with the
simulator's own `Arm` (same URDF loader, base pose, fixed and linkage-coupled joints), so link
frames agree exactly. The client never steps physics: joints are set and link states read.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
import pybullet as p

from app.sim.arm import Arm
from app.sim.cell import resolved_with_home
from app.sim.jaws import finger_joints
from app.sim.robot import RobotTemplate, library_urdf

Pose = tuple[tuple[float, float, float], tuple[float, float, float, float]]  # pos, wxyz


@dataclass(frozen=True)
class Visual:
    """One visual shape of a link: a mesh file or a primitive, placed in the link frame."""

    link: int  # -1 for the base
    geometry: int  # pybullet GEOM_* constant
    dimensions: tuple[float, ...]  # box: full extents; sphere: (r,); cylinder/capsule: (h, r)
    mesh_file: str | None
    mesh_scale: tuple[float, float, float]
    position: tuple[float, float, float]
    wxyz: tuple[float, float, float, float]
    rgba: tuple[float, float, float, float]


def wxyz(xyzw: tuple[float, ...] | list[float]) -> tuple[float, float, float, float]:
    """pybullet's (x, y, z, w) quaternion as viser's (w, x, y, z)."""
    x, y, z, w = xyzw
    return (float(w), float(x), float(y), float(z))


class RobotModel:
    """A robot template's URDF for forward kinematics only; thread-safe."""

    def __init__(self, template: RobotTemplate):
        # Indices, the tool frame and a home, as the cell has them (app.sim.robot_urdf).
        template = resolved_with_home(template)
        self.template = template
        self._lock = threading.Lock()
        self.cid = p.connect(p.DIRECT)
        try:
            self.arm = Arm(self.cid, template, full_visuals=True)  # the meshes people see
        except BaseException:
            p.disconnect(physicsClientId=self.cid)
            raise
        self.body = self.arm.body
        self._base_quat = p.getQuaternionFromEuler(template.base_pose.rpy)
        self.visuals = [self._visual(v) for v in
                        p.getVisualShapeData(self.body, physicsClientId=self.cid)]
        # The tool link carries the vacuum cup even when the URDF gives it no visual.
        self.links = sorted({v.link for v in self.visuals} | {template.tool_link})
        # A gripper of its own (parallel_jaw.urdf): a body of its own here too, its URDF frame
        # at the origin, so its link frames read as poses on the tool link.
        jaw = template.tools.parallel_jaw if template.tools is not None else None
        self.gripper: int | None = None
        self.gripper_visuals: list[Visual] = []
        if jaw is not None and jaw.urdf is not None:
            path = library_urdf(jaw.urdf, template.library_roots())
            self.gripper = p.loadURDF(str(path), physicsClientId=self.cid)
            self.gripper_visuals = [self._visual(v) for v in p.getVisualShapeData(
                self.gripper, physicsClientId=self.cid)]
            self._gripper_fingers = finger_joints(self.cid, self.gripper, jaw)

    def _visual(self, row: tuple) -> Visual:
        mesh = row[4].decode() if row[2] == p.GEOM_MESH and row[4] else None
        return Visual(link=row[1], geometry=row[2], dimensions=tuple(row[3]), mesh_file=mesh,
                      mesh_scale=tuple(row[3]) if mesh else (1.0, 1.0, 1.0),
                      position=tuple(row[5]), wxyz=wxyz(row[6]), rgba=tuple(row[7]))

    def link_poses(self, joints: list[float], fingers: list[float] | None = None
                   ) -> dict[int, Pose]:
        """World pose of every link frame that carries a visual, for these arm joint values
        (and the jaws' finger joints, when the frame has them)."""
        with self._lock:
            self._set(joints)
            self._set_fingers(fingers or [])
            out: dict[int, Pose] = {}
            for link in self.links:
                if link == -1:
                    # The base is fixed where the template puts it; pybullet's base pose would
                    # be its inertial frame, not the URDF link frame the visuals hang from.
                    out[link] = (tuple(self.template.base_pose.xyz), wxyz(self._base_quat))
                    continue
                s = p.getLinkState(self.body, link, computeForwardKinematics=True,
                                   physicsClientId=self.cid)
                out[link] = (tuple(s[4]), wxyz(s[5]))
            return out

    def tool_point(self, joints: list[float]) -> np.ndarray:
        """World position of the cup tip: tool link moved tool_offset along its z axis."""
        with self._lock:
            self._set(joints)
            return self.arm.tool_point()

    def _set(self, joints: list[float]) -> None:
        if len(joints) == len(self.template.arm_joints):  # a malformed frame leaves the pose
            self.arm.set(np.asarray(joints, dtype=float))

    def _set_fingers(self, fingers: list[float]) -> None:
        jaw = self.template.tools.parallel_jaw if self.template.tools is not None else None
        # A gripper of its own (a tool changer's) is not a part of this URDF: not drawn here.
        if jaw is not None and jaw.urdf is None and len(fingers) == len(jaw.fingers):
            for joint, q in zip(jaw.fingers, fingers, strict=True):
                p.resetJointState(self.body, int(joint), q, physicsClientId=self.cid)

    def gripper_poses(self, fingers: list[float] | None) -> dict[int, Pose]:
        """Each link frame of a gripper of its own on the tool link, its fingers at these
        values (open when not given)."""
        assert self.gripper is not None
        with self._lock:
            for joint, q in zip(self._gripper_fingers, fingers or [], strict=False):
                p.resetJointState(self.gripper, joint, q, physicsClientId=self.cid)
            out: dict[int, Pose] = {-1: ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))}
            for link in range(p.getNumJoints(self.gripper, physicsClientId=self.cid)):
                s = p.getLinkState(self.gripper, link, computeForwardKinematics=True,
                                   physicsClientId=self.cid)
                out[link] = (tuple(s[4]), wxyz(s[5]))
            return out

    def close(self) -> None:
        """Disconnect the pybullet client."""
        with self._lock:
            if self.cid >= 0:
                p.disconnect(physicsClientId=self.cid)
                self.cid = -1
