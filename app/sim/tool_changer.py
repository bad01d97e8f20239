"""A tool changer: a stand on the table with a slot for each tool, and the rack of tools that
stands in for the cell's gripper, the one on the flange answering for it.

The flange takes a tool by coming straight down onto it in its slot and leaves one the same
way (`change_tool`): the moves to the stand are planned around everything in the cell, the
stand and the parked tool included, and run on the motion clock like any pick, so a change
costs what its motion costs. Both tools have the same tool point (the template's tool_offset:
the cup's tip, the point between the fingertips), so reach and the cell's suggestions do not
depend on which is worn.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pybullet as p

from app.errors import MotionFailed
from app.sim.arm import DOWN, Arm
from app.sim.grasping import jaw_orientation
from app.sim.jaws import Gripper, JawGripper, make_cup
from app.sim.robot import RobotTemplate
from app.sim.robot_tools import ToolKind
from app.sim.world import Scene, add_box

STAND_SIZE = (0.26, 0.56, 0.10)  # m: across the slots, along them, high
STAND_RGB = (115, 107, 97)
SLOT_OFFSET = 0.14  # m from the stand's centre to each slot, along the stand
PARK_GAP = 0.003  # m between a parked tool's tip and the stand's top
DOCK_RISE = 0.15  # m above the docking point where the straight moves start and end
TOOL_WORDS = {"suction": "the vacuum cup", "parallel_jaw": "the jaws"}


class ToolRack:
    """The robot's tools on a changer: one on the flange (or none, between leaving one and
    taking the other), the others parked in their slots. The motion, the checker and the cell
    see it as their gripper: what they ask is answered by the tool worn."""

    def __init__(self, cid: int, arm: Arm, template: RobotTemplate, scene: Scene):
        tools, changer = template.tools, template.tools.changer if template.tools else None
        assert tools is not None and changer is not None and tools.parallel_jaw is not None
        self.cid, self.arm, self.scene = cid, arm, scene
        self.lock_time = changer.lock_time
        self.tools: dict[ToolKind, Gripper] = {
            "suction": make_cup(cid, arm, template),
            "parallel_jaw": JawGripper(cid, arm, tools.parallel_jaw, template.library_roots())}
        centre = template.to_world((*changer.stand, 0.0))
        along = template.base_pose.rotation() @ np.array([0.0, 1.0, 0.0])
        turn = p.getQuaternionFromEuler((0.0, 0.0, math.atan2(along[1], along[0]) - math.pi / 2))
        self.stand = add_box(cid, (STAND_SIZE[0] / 2, STAND_SIZE[1] / 2, STAND_SIZE[2] / 2),
                             (float(centre[0]), float(centre[1]), STAND_SIZE[2] / 2),
                             STAND_RGB, quat=turn)
        # The tool point where the flange meets each tool in its slot, the tool down with its
        # fingers across the stand.
        self.docks = {kind: np.array([centre[0], centre[1], STAND_SIZE[2] + PARK_GAP])
                      + sign * SLOT_OFFSET * along
                      for kind, sign in (("suction", -1.0), ("parallel_jaw", 1.0))}
        self.dock_orn = jaw_orientation(np.cross(along, (0.0, 0.0, 1.0)))
        self.worn_kind: ToolKind | None = changer.worn
        self._locks: dict[ToolKind, int | None] = {}
        for kind in self.tools:
            if kind != self.worn_kind:
                self._park_at_slot(kind)
        self._tell_scene()

    # --- which tool -------------------------------------------------------------------------

    @property
    def worn(self) -> Gripper | None:
        """The tool on the flange, if any."""
        return None if self.worn_kind is None else self.tools[self.worn_kind]

    def parked(self) -> list[int]:
        """The bodies of the tools in their slots: obstacles like the stand."""
        return [self.tools[k].body for k in self.tools if k != self.worn_kind]

    def _tell_scene(self) -> None:
        """The stand and the parked tools are the scene's fixtures while parked."""
        self.scene.tooling = [self.stand, *self.parked()]

    def bodies(self) -> dict[int, str]:
        """Every tool body and the stand, as collision messages name them."""
        named = {self.tools[k].body: TOOL_WORDS[k] for k in self.tools}
        return {**named, self.stand: "the tool stand"}

    def _park_at_slot(self, kind: ToolKind) -> None:
        """Put a tool in its slot as the flange would leave it there (building the cell)."""
        flange = self.docks[kind] + np.array([0.0, 0.0, self.arm.tool_offset])
        body = self.tools[kind].body
        if kind == "suction":
            pos, quat = p.multiplyTransforms(tuple(flange), self.dock_orn,
                                             (0, 0, self.arm.tool_offset / 2), (0, 0, 0, 1))
        else:
            pos, quat = p.multiplyTransforms(tuple(flange), self.dock_orn, *p.getDynamicsInfo(
                body, -1, physicsClientId=self.cid)[3:5])
        p.resetBasePositionAndOrientation(body, pos, quat, physicsClientId=self.cid)
        self._lock(kind)

    def _lock(self, kind: ToolKind) -> None:
        """Hold a parked tool still where it is (the stand's clamp)."""
        body = self.tools[kind].body
        p.resetBaseVelocity(body, (0, 0, 0), (0, 0, 0), physicsClientId=self.cid)
        self._locks[kind] = None
        if kind == "parallel_jaw":  # the cup is static; the gripper's body has a mass
            self.tools[kind].unmount()
            pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=self.cid)
            self._locks[kind] = p.createConstraint(
                body, -1, -1, -1, p.JOINT_FIXED, (0, 0, 0), (0, 0, 0), pos,
                childFrameOrientation=quat, physicsClientId=self.cid)

    def leave(self) -> None:
        """The worn tool stays where it is, in its slot; the flange is bare."""
        assert self.worn_kind is not None and self.held is None
        kind, self.worn_kind = self.worn_kind, None
        self._lock(kind)
        self._tell_scene()

    def take(self, kind: ToolKind) -> None:
        """The bare flange takes the tool it is docked on."""
        assert self.worn_kind is None
        lock = self._locks.pop(kind, None)
        if lock is not None:
            p.removeConstraint(lock, physicsClientId=self.cid)
        self.worn_kind = kind
        if kind == "parallel_jaw":
            self.tools[kind].mount()
        self.follow()
        self._tell_scene()

    def wear_now(self, kind: ToolKind | None) -> None:
        """Wear `kind` at once, the other parked (a cell restored from a snapshot)."""
        if kind == self.worn_kind:
            return
        if self.worn_kind is not None:
            self._park_at_slot(self.worn_kind)
            self.worn_kind = None
        if kind is not None:
            self.take(kind)
        self._tell_scene()

    # --- the gripper's interface, answered by the worn tool ------------------------------

    @property
    def held(self) -> int | None:
        return None if self.worn is None else self.worn.held

    @property
    def body(self) -> int | None:
        return None if self.worn is None else self.worn.body

    @property
    def rigid(self) -> bool:
        return True if self.worn is None else self.worn.rigid

    @property
    def kind(self) -> ToolKind | None:
        return self.worn_kind

    def follow(self) -> None:
        if self.worn is not None:
            self.worn.follow()

    def carry(self) -> None:
        if self.worn is not None:
            self.worn.carry()

    def touching(self, candidates: list[int]) -> int | None:
        return None if self.worn is None else self.worn.touching(candidates)

    def release(self) -> int | None:
        return None if self.worn is None else self.worn.release()

    def __getattr__(self, name: str) -> Any:
        worn = self.__dict__.get("worn_kind")
        if worn is None:
            raise AttributeError(f"no tool on the flange to ask for {name!r}")
        return getattr(self.__dict__["tools"][worn], name)


def change_tool(motion: Any, rack: ToolRack, kind: ToolKind) -> dict[str, Any]:
    """Leave the worn tool in its slot and take `kind` from its own, then go home: planned,
    straight and timed like any motion. What the change did, for the step's outcome."""
    t0, was = motion.time, rack.worn_kind
    try:
        if rack.worn_kind is not None:
            _dock(motion, rack, rack.worn_kind, rack.leave)
        _dock(motion, rack, kind, lambda: rack.take(kind))
    finally:
        motion.tool_orn = DOWN
    motion.move_joint(motion.arm.home, "change_tool: home")
    return {"from": was, "to": kind, "seconds": round(motion.time - t0, 3)}


def _dock(motion: Any, rack: ToolRack, kind: ToolKind, lock: Callable[[], None]) -> None:
    """Come down onto `kind`'s slot, work the lock, go back up."""
    dock = rack.docks[kind]
    above = dock + np.array([0.0, 0.0, DOCK_RISE])
    motion.tool_orn = rack.dock_orn
    try:
        q_above = motion._ik(above)
    except MotionFailed as exc:
        raise MotionFailed(f"the arm cannot reach the tool stand's {TOOL_WORDS[kind]} slot "
                           f"({exc})", reason=exc.reason) from exc
    motion.move_joint(q_above, f"change_tool: to {kind}")
    motion.cartesian(dock, "change_tool: dock")
    t0, wall = motion.time, time.time()
    motion.idle(rack.lock_time)
    lock()
    motion.checker.obstacles = motion._obstacles()
    motion.add_segment("change_tool: lock", "none", 0.0, 0.0, 1, [motion.arm.q()], t0, wall)
    motion.cartesian(above, "change_tool: undock")
