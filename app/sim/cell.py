"""SimCell: the pybullet work cell behind the pipeline's Cell interface (one DIRECT client each)."""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pybullet as p

from app.errors import BadInput, MotionFailed, SafetyStop
from app.pipeline.cell import ActionResult, CellInfo, Frame
from app.pipeline.schemas import Action
from app.sim.arm import Arm
from app.sim.camera import Camera, CameraSpec
from app.sim.collision import CollisionChecker
from app.sim.gripper import VacuumCup
from app.sim.marker import BORDER_LENGTH, MARKER_DICTIONARY, MARKER_ID, MARKER_LENGTH, add_marker
from app.sim.primitives import DT, Motion
from app.sim.products import ProductSpec
from app.sim.realism import ClutterItem, ClutterZone, Realism, footprint_distance
from app.sim.rehearsal import RehearsalWorld
from app.sim.robot import RobotTemplate
from app.sim.world import (
    DEPOSIT_WORLD,
    PRODUCT_ORIGIN,
    TRAY_WALL,
    Placement,
    Scene,
    Wall,
    add_box,
    add_clutter,
    add_parts,
    add_skirted_box,
    add_support,
    add_table,
    add_tray,
    dress_table,
    footprint,
    in_deposit,
    product_frame,
    skirt_walls,
    table_corners,
    wake,
)

SETTLE_TIME = 0.5  # s of physics after spawning, before the clock starts, so parts rest


ARM_PATH_HALF_WIDTH = 0.12  # m either side of the arm's paths that clutter keeps clear of
BASE_KEEP_OUT = 0.25  # m around the robot's base


class SimCell:
    """A table, a robot from its template, a product at a placement, a marker and a camera.

    `realism` (scene_options.realism, see app.sim.realism) randomises the light, the camera
    and its sensor, the table, the parts' tints and puts distractors on the table; None (or
    level none) builds the cell exactly as without it.
    """

    def __init__(self, product: ProductSpec, template: RobotTemplate,
                 placement: dict[str, float] | None = None, *, seed: int = 0,
                 plan_time: float = 1.0, camera: CameraSpec | None = None, pace: float = 0.0,
                 planner: str = "RRTConnect", realism: dict[str, Any] | Realism | None = None):
        self.product = product
        self.template = template
        self.placement = Placement.from_dict(placement)
        self.realism = Realism.from_options(realism)
        self.part_rgb = {part.id: self.realism.part_rgb(i, part.color)
                         for i, part in enumerate(product.parts)}
        self.clutter: list[ClutterItem] = []
        self._rehearsal: RehearsalWorld | None = None
        # A template may bring its own deposit (base frame) and product origin (small robots).
        self.deposit_world: tuple[float, float, float] = DEPOSIT_WORLD
        if template.deposit is not None:
            self.deposit_world = tuple(float(v) for v in template.to_world(template.deposit))
        ox, oy, oz = self.product_origin()
        built = Placement(x=self.placement.x + ox - PRODUCT_ORIGIN[0],
                          y=self.placement.y + oy - PRODUCT_ORIGIN[1],
                          z=self.placement.z + oz - PRODUCT_ORIGIN[2], yaw=self.placement.yaw)
        self.cid = p.connect(p.DIRECT)
        cid = self.cid
        try:
            p.setGravity(0.0, 0.0, -9.81, physicsClientId=cid)
            p.setTimeStep(DT, physicsClientId=cid)
            table = add_table(cid)
            tray = add_tray(cid, self.deposit_world[:2], template.tray_size)
            self.scene = Scene(table=table, tray=tray, support=add_support(cid, product, built))
            self.scene.parts = add_parts(cid, product, built, self.part_rgb)
            self.scene.no_seal = {pt.id: pt.no_seal_radius for pt in product.parts
                                  if pt.no_seal_radius > 0}
            self.table_top = dress_table(cid, table, self.realism.table_look())
            self.marker = add_marker(cid, self._marker_xy(), template.base_pose.rpy[2])
            self.arm = Arm(cid, template)
            self.cup = VacuumCup(cid, self.arm)
            for link in range(-1, self.arm.num_links):  # the cup is bolted to the hand
                p.setCollisionFilterPair(self.cup.body, self.arm.body, -1, link, 0,
                                         physicsClientId=cid)
            self.checker = CollisionChecker(self.arm, self.cup, table)
            real = self.realism
            self.camera = Camera(cid, camera, sensor=real.sensor("work"),
                                 pose_error=real.camera_error("work"))
            dx, dy, _ = self.deposit_world
            # A small second camera over the tray lets verification see parts arrive.
            self.deposit_camera = Camera(cid, CameraSpec(
                eye=(dx, dy - 0.25, 0.9), target=(dx, dy, 0.0), width=240, height=180,
                fov_deg=45.0), sensor=real.sensor("deposit"),
                pose_error=real.camera_error("deposit"))
            self._built, self._shifted = built, np.zeros(2)  # where the product is (disturb)
            self.clutter = real.clutter(self._clutter_zone(built))
            self.scene.clutter = add_clutter(cid, self.clutter)
            self.checker.labels.update(self._body_labels())
            self.motion = Motion(self.arm, self.cup, self.checker, self.scene, template,
                                 plan_time=plan_time, seed=seed, pace=pace, planner=planner)
            self.arm.drive(self.arm.home)
            for _ in range(round(SETTLE_TIME / DT)):
                p.stepSimulation(physicsClientId=cid)
            self.initial_poses = self._part_poses()
            self.withheld: list[str] = []  # parts left out of the scene (scene_options.missing)
            self.skirts: dict[str, list[Wall]] = {}  # part id -> its walls (scene_options.cover)
            self._last_frames: dict[str, tuple[tuple, Frame]] = {}  # view -> (scene, frame)
            self.motion.record_frame()
        except BaseException:
            p.disconnect(physicsClientId=cid)
            raise

    def product_origin(self) -> tuple[float, float, float]:
        """The nominal product frame origin in the world (before the placement offsets it)."""
        return tuple(self.template.product_origin or PRODUCT_ORIGIN)  # type: ignore[return-value]

    def _marker_xy(self) -> tuple[float, float]:
        """Where the marker lies: marker_to_base's xy in the base frame, so the template holds."""
        mx, my, _ = self.template.marker_to_base
        x, y, _ = self.template.to_world((mx, my, -self.template.base_pose.xyz[2]))
        return float(x), float(y)

    def _clutter_zone(self, built: Placement) -> ClutterZone:
        """Where distractors may stand: in the work camera's view, clear of the product, the
        deposit, the marker, the robot's base and the arm's paths between them."""
        centre, half = footprint(self.product, built)
        origin, yaw = product_frame(built)
        top = origin[2] + max(pt.position[2] + pt.size[2] / 2 for pt in self.product.parts)
        cam, spec = self.camera, self.camera.spec

        def visible(point: tuple[float, float, float]) -> bool:
            uv = cam.project(point)
            return uv is not None and 15 <= uv[0] <= spec.width - 15 \
                and 15 <= uv[1] <= spec.height - 15

        base = tuple(float(v) for v in self.template.base_pose.xyz[:2])
        deposit = tuple(float(v) for v in self.deposit_world[:2])
        product_xy = (float(centre[0]), float(centre[1]))
        tray = (self.template.tray_size / 2 + TRAY_WALL[0]) * math.sqrt(2) + 0.05
        paths = [(base, product_xy), (base, deposit), (product_xy, deposit)]
        colours = [pt.color for pt in self.product.parts]
        return ClutterZone(
            product_xy=product_xy, product_half=(float(half[0]), float(half[1])),
            product_yaw=yaw, product_top=float(top), camera_xy=(float(cam.eye[0]),
                                                                 float(cam.eye[1])),
            visible=visible,
            keep_out=[(base, BASE_KEEP_OUT), (deposit, tray),
                      (self._marker_xy(), BORDER_LENGTH / math.sqrt(2) + 0.05)],
            corridors=[(a, b, ARM_PATH_HALF_WIDTH) for a, b in paths],
            target_colours=sorted({pt.color for pt in self.product.parts if pt.rests_on}),
            product_colours=sorted(set(colours)))

    def _body_labels(self) -> dict[int, str]:
        """What collision messages call each body of the scene."""
        scene = self.scene
        labels = {scene.tray: "the deposit tray"}
        if scene.support is not None:
            labels[scene.support] = "the product's support block"
        labels.update({body: f"part {pid!r}" for pid, body in scene.parts.items()})
        labels.update({body: f"clutter item {k}" for k, body in enumerate(scene.clutter)})
        return labels

    def _part_poses(self) -> dict[str, dict[str, list[float]]]:
        out = {}
        for pid, body in self.scene.parts.items():
            pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=self.cid)
            out[pid] = {"pos": list(pos), "quat": list(quat)}
        return out

    # --- the Cell interface ----------------------------------------------------------------

    def describe(self) -> CellInfo:
        """The cell's data sheet: robot card, marker, offsets, deposit in the base frame."""
        t = self.template
        deposit = tuple(float(v) for v in t.to_base(self.deposit_world))
        corners = [tuple(float(c) for c in t.to_base(xyz)[:2]) for xyz in table_corners()]
        return CellInfo(robot=t.name, robot_card=t.card, primitives=list(t.primitives),
                        marker_dictionary=MARKER_DICTIONARY, marker_id=MARKER_ID,
                        marker_length=MARKER_LENGTH, marker_to_base=tuple(t.marker_to_base),
                        deposit=deposit, reach=t.reach, views=["work", "deposit"],
                        table_z=float(t.to_base((0.0, 0.0, 0.0))[2]), table_xy=corners)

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

    def execute(self, action: Action) -> ActionResult:
        """Run one primitive; a failure is an ActionResult with a reason, the arm back home."""
        motion = self.motion
        motion.segments = []
        motion.max_penetration, motion.deepest_contact = 0.0, None
        t0 = motion.time
        try:
            if action.type not in self.template.primitives:
                raise MotionFailed(f"{self.template.name} has no {action.type} primitive",
                                   reason="unsupported")
            if action.type == "pick_and_place":
                motion.pick_and_place(action)
            else:
                motion.drag(action)
            ok, reason, message = True, None, action.description
        except (MotionFailed, SafetyStop) as exc:
            failure = self._after_failure(exc)
            ok, reason, message = False, failure.reason, str(failure)
        motion.phase("loop")
        return ActionResult(ok=ok, reason=reason, message=message, sim_time=motion.time - t0,
                            segments=list(motion.segments),
                            max_penetration_mm=round(motion.max_penetration * 1000.0, 2))

    def _after_failure(self, exc: MotionFailed | SafetyStop) -> MotionFailed | SafetyStop:
        """Back home with the cup empty after a failed motion, unless the arm was stopped: a
        stopped arm stays put, holding what it holds. Returns the failure to report."""
        if isinstance(exc, SafetyStop):
            return exc
        try:
            self.motion.recover()
        except SafetyStop as stopped:  # stopped on the way home: it stays there
            return stopped
        return exc

    def snapshot(self) -> dict[str, Any]:
        """JSON-able state: part poses, arm joints, clock, and the initial poses for scoring."""
        return {"time": self.motion.time, "joints": self.arm.q().tolist(),
                "parts": self._part_poses(), "initial": self.initial_poses,
                "withheld": list(self.withheld), "held": self._held_part()}

    def _held_part(self) -> str | None:
        """The id of the part on the cup, if any."""
        return next((pid for pid, body in self.scene.parts.items() if body == self.cup.held),
                    None)

    def restore(self, state: dict[str, Any]) -> None:
        """Put parts and arm back as a snapshot had them (a resumed job after a worker crash)."""
        self.cup.release()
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
        self.motion.time = float(state.get("time", self.motion.time))
        if state.get("held"):
            self.cup.attach(self.scene.parts[state["held"]])  # poses restored together
        if "initial" in state:
            self.initial_poses = state["initial"]

    def rehearser(self) -> RehearsalWorld:
        """The cell's private rehearsal world: its robot, table and tray, no parts (made on
        first use, closed with the cell)."""
        if self._rehearsal is None:
            self._rehearsal = RehearsalWorld(self.template, self.deposit_world)
        return self._rehearsal

    def close(self) -> None:
        """Disconnect the physics client; the cell is unusable afterwards."""
        if self._rehearsal is not None:
            self._rehearsal.close()
            self._rehearsal = None
        if self.cid >= 0:
            p.disconnect(physicsClientId=self.cid)
            self.cid = -1

    # --- beyond the interface --------------------------------------------------------------

    def _matching_parts(self, keys: list[str]) -> list[str]:
        """Ids of removable parts named by id, name or type."""
        wanted = {k.lower() for k in keys}
        return [s.id for s in self.product.parts
                if s.rests_on and wanted & {s.id.lower(), s.name.lower(), s.type.lower()}]

    def holding(self) -> str | None:
        """The part on the cup (after a safety stop), or None."""
        return self._held_part()

    def return_home(self) -> bool:
        """After a safety stop with nothing on the cup: back off upwards and go home, so the
        step starts again from where it would have (True if the arm had to move)."""
        if np.linalg.norm(self.arm.q() - self.arm.home) < 1e-3:
            return False
        self.motion.segments = []
        self.motion.recover()
        return True

    def go_home(self, message: str) -> ActionResult:
        """Go home from wherever the arm is (a step stopped on its way home), as a result."""
        motion = self.motion
        t0 = motion.time
        self.return_home()
        return ActionResult(ok=True, message=message, sim_time=motion.time - t0,
                            segments=list(motion.segments))

    def record_frame(self) -> None:
        """Record the scene as it is now for the 3D view (drained with drain_scene_frames)."""
        self.motion.record_frame()

    def stream_frames(self, sink: Callable[[], None] | None) -> None:
        """Have `sink` called every few recorded frames while the arm moves (the live view)."""
        self.motion.on_frames = sink

    def to_world(self, point_base: Sequence[float]) -> np.ndarray:
        """A point of the robot's base frame in the world frame."""
        return self.template.to_world(point_base)

    def finish_held(self) -> ActionResult:
        """Resume after a safety stop: carry the held part to the deposit and go home."""
        motion = self.motion
        motion.segments, t0 = [], motion.time
        try:
            motion.finish_held(np.asarray(self.deposit_world, float))
        except (MotionFailed, SafetyStop) as exc:
            failure = self._after_failure(exc)
            return ActionResult(ok=False, reason=failure.reason, message=str(failure),
                                sim_time=motion.time - t0, segments=list(motion.segments))
        return ActionResult(ok=True, message="carried the held part to the deposit",
                            sim_time=motion.time - t0, segments=list(motion.segments))

    def set_halt(self, halt: threading.Event,
                 on_phase: Callable[[str], None] | None = None) -> None:
        """Share the safety-stop signal with the motion loop (and, with on_phase, say what
        the cell is doing: ik, planning, motion, render, loop)."""
        self.motion.halt = halt
        self.motion.on_phase = on_phase

    def knock_off(self, after_s: float = 0.3) -> None:
        """Test hook: the next transit loses its part this many seconds in, as after a bump."""
        self.motion.knock_off_after_s = after_s

    def spoil_seal(self, keys: list[str], radius: float) -> list[str]:
        """Make the named parts' top centres unable to hold the cup within `radius` m (a hole
        or a raised label there); returns their ids."""
        ids = self._matching_parts(keys)
        self.scene.no_seal.update({pid: radius for pid in ids})
        return ids

    def withhold(self, keys: list[str]) -> list[str]:
        """Leave parts out of the product, as if never delivered; what rested on them settles."""
        ids = [pid for pid in self._matching_parts(keys) if pid in self.scene.parts]
        for pid in ids:
            p.removeBody(self.scene.parts.pop(pid), physicsClientId=self.cid)
        self.withheld += ids
        if ids:
            wake(self.cid, list(self.scene.parts.values()))  # what rested on them falls
            self.motion.idle(0.5)
        return ids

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

    def cover(self, keys: list[str]) -> list[str]:
        """Rebuild the named parts with a skirt down to what their supports stand on (see
        app.sim.world.skirt_walls), so no camera sees what lies under them until they are
        lifted; same id, pose, mass and colour. Returns the ids that got a skirt (a part with
        nothing under it gets none)."""
        ids = []
        for pid in self._matching_parts(keys):
            try:
                walls = skirt_walls(self.product, pid)
            except ValueError as exc:
                raise BadInput(f"scene_options.cover: {exc}") from exc
            if not walls:
                continue
            self.skirts[pid] = walls
            ids.append(pid)
            old = self.scene.parts.get(pid)
            if old is None:
                continue  # withheld: built with its skirt when a person places it
            pos, quat = p.getBasePositionAndOrientation(old, physicsClientId=self.cid)
            p.removeBody(old, physicsClientId=self.cid)
            self.checker.labels.pop(old, None)
            self._build_part(pid, pos, quat)
        if ids:
            self._last_frames.clear()  # a reused body id at the same pose would look unchanged
        return ids

    def place_missing(self, keys: list[str]) -> list[str]:
        """Do what a person asked to fetch a part would: put it where it belongs, and put back
        on top of it whatever of the product (not yet in the deposit) had slumped into its place."""
        ids = [pid for pid in self._matching_parts(keys) if pid in self.withheld]
        for pid in ids:
            above = [s.id for s in self.product.parts if pid in s.rests_on]
            self._spawn_withheld(pid)
            while above:
                part = above.pop()
                body = self.scene.parts.get(part)
                pos = p.getBasePositionAndOrientation(body, physicsClientId=self.cid)[0] \
                    if body is not None else None
                if pos is not None and not in_deposit(pos, self.deposit_world):
                    pose = self.initial_poses[part]
                    p.resetBasePositionAndOrientation(body, pose["pos"], pose["quat"],
                                                      physicsClientId=self.cid)
                    above += [s.id for s in self.product.parts if part in s.rests_on]
        if ids:
            wake(self.cid, list(self.scene.parts.values()))
            self.motion.idle(0.5)
        return ids

    def disturb(self, dx: float, dy: float) -> None:
        """Shift the product (and its support) on the table, as a person bumping it would.

        Parts already in the deposit tray stay; the base's scoring goal moves with it, since
        where the robot should leave the base is where the product now stands. Clutter the
        product would run into is pushed along with it (the 3D view keeps it where it stood)."""
        cid = self.cid
        bodies = [b for b in self.scene.parts.values()
                  if not in_deposit(p.getBasePositionAndOrientation(b, physicsClientId=cid)[0],
                                    self.deposit_world)]
        if self.scene.support is not None:
            bodies.append(self.scene.support)
        self._shifted += (dx, dy)
        bodies += self._clutter_in_the_way()
        for body in bodies:
            pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=cid)
            p.resetBasePositionAndOrientation(body, (pos[0] + dx, pos[1] + dy, pos[2]), quat,
                                              physicsClientId=cid)
            p.resetBaseVelocity(body, (0, 0, 0), (0, 0, 0), physicsClientId=cid)
        wake(cid, list(self.scene.parts.values()))
        base = self.initial_poses[self.product.base.id]["pos"]
        self.initial_poses[self.product.base.id]["pos"] = [base[0] + dx, base[1] + dy, base[2]]
        for _ in range(round(SETTLE_TIME / DT)):
            p.stepSimulation(physicsClientId=cid)
        self.motion.record_frame()

    def _clutter_in_the_way(self) -> list[int]:
        """The clutter bodies the product's footprint overlaps, shifted as disturbs moved it."""
        centre, half = footprint(self.product, self._built)
        out = []
        for item, body in zip(self.clutter, self.scene.clutter, strict=True):
            pos = p.getBasePositionAndOrientation(body, physicsClientId=self.cid)[0]
            gap = footprint_distance(pos, tuple(centre + self._shifted), tuple(half),
                                     self._built.yaw)
            if gap < math.hypot(*item.size[:2]) / 2 + 0.005:
                out.append(body)
        return out

    def drain_scene_frames(self) -> list[dict[str, Any]]:
        """The scene frames recorded since the last call (about 10 per simulated second)."""
        frames, self.motion.frames = self.motion.frames, []
        return frames

    def score(self) -> dict[str, Any]:
        """Paper Eq. 2 scores from ground truth (see app.sim.scoring)."""
        from app.sim.scoring import score

        return score(self)

    def __enter__(self) -> SimCell:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
