"""What a SimCell holds and shows: its attributes, the frames its cameras give, the scene frames
it records, and its snapshots (state to resume from) and their restoring."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pybullet as p

from app.errors import BadInput
from app.pipeline.cell import Frame
from app.sim.appearance import TableLook
from app.sim.arm import Arm
from app.sim.camera import Camera
from app.sim.clutter import ClutterItem
from app.sim.collision import CollisionChecker
from app.sim.gripper import VacuumCup
from app.sim.motion_clock import DT
from app.sim.primitives import Motion
from app.sim.products import ProductSpec
from app.sim.realism import Realism
from app.sim.rehearsal import RehearsalWorld
from app.sim.robot import RobotTemplate
from app.sim.world import Placement, Scene, Wall, add_box, add_skirted_box, wake

SETTLE_TIME = 0.5  # s of physics after spawning or moving the product, so parts rest


class CellState:
    """The state of a SimCell (built by app.sim.cell.SimCell, which builds on this): bodies,
    cameras, motion, the parts' poses, what is withheld or skirted, the last frames."""

    product: ProductSpec
    template: RobotTemplate
    placement: Placement
    realism: Realism
    part_rgb: dict[str, tuple[int, int, int]]
    clutter: list[ClutterItem]
    deposit_world: tuple[float, float, float]
    cid: int
    scene: Scene
    table_top: Any
    table_look: TableLook | None
    marker: int
    arm: Arm
    cup: VacuumCup
    checker: CollisionChecker
    camera: Camera
    deposit_camera: Camera
    motion: Motion
    initial_poses: dict[str, dict[str, list[float]]]
    withheld: list[str]  # parts left out of the scene (scene_options.missing)
    skirts: dict[str, list[Wall]]  # part id -> its walls (scene_options.cover)
    _last_frames: dict[str, tuple[tuple, Frame]]  # view -> (scene, frame)
    _built: Placement  # where the product was built
    _shifted: np.ndarray  # how far disturbs have moved it since
    _rehearsal: RehearsalWorld | None

    def _settle(self) -> None:
        """Let physics run SETTLE_TIME with nothing moving, so parts come to rest."""
        for _ in range(round(SETTLE_TIME / DT)):
            p.stepSimulation(physicsClientId=self.cid)

    def _part_poses(self) -> dict[str, dict[str, list[float]]]:
        """Every part's world pose, JSON-able."""
        out = {}
        for pid, body in self.scene.parts.items():
            pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=self.cid)
            out[pid] = {"pos": list(pos), "quat": list(quat)}
        return out

    def sense(self, view: str = "work") -> Frame:
        """One RGB-D frame from the work camera or the camera over the deposit tray.

        A camera whose scene has not moved since its last frame returns that frame again (the
        frame that verified one step is the one the next step perceives): a render costs
        ~0.1 s, comparing every body's pose a few microseconds.
        """
        cameras = {"work": self.camera, "deposit": self.deposit_camera}
        if view not in cameras:
            raise BadInput(f"unknown view {view!r}; this cell has work and deposit")
        state = self._scene_state()
        cached = self._last_frames.get(view)
        if cached is not None and cached[0] == state:
            return cached[1]
        self.motion.phase("render")
        frame = cameras[view].render()
        self.motion.phase("loop")
        for array in (frame.rgb, frame.depth):
            array.flags.writeable = False  # shared by every reader of this frame
        self._last_frames[view] = (state, frame)
        return frame

    def _scene_state(self) -> tuple:
        """Everything a camera sees, exactly: every body's pose and the arm's joint angles."""
        cid = self.cid
        bodies = [p.getBodyUniqueId(i, physicsClientId=cid)
                  for i in range(p.getNumBodies(physicsClientId=cid))]
        poses = tuple((b, p.getBasePositionAndOrientation(b, physicsClientId=cid))
                      for b in bodies)
        joints = p.getJointStates(self.arm.body, range(self.arm.num_links), physicsClientId=cid)
        return poses, tuple(j[0] for j in joints)

    def snapshot(self) -> dict[str, Any]:
        """JSON-able state: part poses, arm joints, clock, and the initial poses for scoring."""
        return {"time": self.motion.time, "joints": self.arm.q().tolist(),
                "parts": self._part_poses(), "initial": self.initial_poses,
                "withheld": list(self.withheld), "held": self._held_part(),
                # The jaws' gap on a held part: a rebuilt cell closes them on it again.
                "jaw_width": None if self.cup.rigid else round(self.cup.width(), 5),
                # On a tool changer, the tool on the flange.
                "tool": getattr(self.cup, "worn_kind", None)}

    def _held_part(self) -> str | None:
        """The id of the part on the cup, if any."""
        return next((pid for pid, body in self.scene.parts.items() if body == self.cup.held),
                    None)

    def clock(self) -> float:
        """The cell's simulated time: the job's, carried on by `restore` after a resume, and the
        `t` of every scene frame."""
        return self.motion.time

    def holding(self) -> str | None:
        """The part on the cup (after a safety stop), or None."""
        return self._held_part()

    def restore(self, state: dict[str, Any]) -> None:
        """Put parts and arm back as a snapshot had them (a resumed job after a worker crash)."""
        self.cup.release()
        if state.get("tool") is not None and hasattr(self.cup, "wear_now"):
            self.cup.wear_now(state["tool"])
        for pid in [w for w in self.withheld if w not in state.get("withheld", [])]:
            self._spawn_withheld(pid)  # placed by a person after this cell's snapshot
        unknown = set(state["parts"]) - set(self.scene.parts)
        if unknown:
            raise BadInput(f"snapshot has parts this cell does not: {sorted(unknown)}")
        for pid, pose in state["parts"].items():
            body = self.scene.parts[pid]
            p.resetBasePositionAndOrientation(body, pose["pos"], pose["quat"],
                                              physicsClientId=self.cid)
            p.resetBaseVelocity(body, (0, 0, 0), (0, 0, 0), physicsClientId=self.cid)
        wake(self.cid, list(self.scene.parts.values()))
        self.arm.drive(state.get("joints", self.arm.home))
        self.cup.follow()
        self.motion.set_clock(float(state.get("time", self.motion.time)))
        if state.get("held"):
            if not self.cup.rigid and state.get("jaw_width") is not None:
                self.cup.squeeze_at(float(state["jaw_width"]))
            self.cup.attach(self.scene.parts[state["held"]])  # poses restored together
        if "initial" in state:
            self.initial_poses = state["initial"]

    def _spawn_withheld(self, pid: str) -> None:
        """Create a withheld part's body at its assembled pose."""
        pose = self.initial_poses[pid]
        self._build_part(pid, pose["pos"], pose["quat"])
        self.withheld.remove(pid)

    def _build_part(self, pid: str, pos: Sequence[float], quat: Sequence[float]) -> None:
        """Create a part's body at a pose (with its skirt, when it has one) and name it."""
        spec = self.product.part(pid)
        half = tuple(d / 2 for d in spec.size)
        walls = self.skirts.get(pid)
        body = add_skirted_box(self.cid, half, walls, pos, self.part_rgb[pid], mass=spec.mass,
                               quat=quat) if walls else \
            add_box(self.cid, half, pos, self.part_rgb[pid], mass=spec.mass, quat=quat)
        self.scene.parts[pid] = body
        self.checker.labels[body] = f"part {pid!r}"

    def record_frame(self) -> None:
        """Record the scene as it is now for the 3D view (drained with drain_scene_frames)."""
        self.motion.record_frame()

    def stream_frames(self, sink: Callable[[], None] | None) -> None:
        """Have `sink` called every few recorded frames while the arm moves (the live view)."""
        self.motion.on_frames = sink

    def drain_scene_frames(self) -> list[dict[str, Any]]:
        """The scene frames recorded since the last call (about 10 per simulated second)."""
        frames, self.motion.frames = self.motion.frames, []
        return frames
