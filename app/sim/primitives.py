"""TAMP primitives: pick-and-place and drag, as planned joint moves and straight Cartesian moves.

The arm is driven kinematically (joint positions and velocities set every 240 Hz tick) while
physics steps, so carried parts hang on the suction constraint and released parts fall and pile
up physically. Positions in actions are in the robot base frame; everything here is world frame.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pybullet as p

from app.errors import Halt, MotionFailed, SafetyStop
from app.pipeline.schemas import Action
from app.sim.arm import DOWN, Arm
from app.sim.collision import CollisionChecker, Contact
from app.sim.gripper import VacuumCup
from app.sim.motion import sample_path, trapezoid_duration, trapezoid_position
from app.sim.planner import plan_joint_path, planner_class
from app.sim.robot import RobotTemplate
from app.sim.world import Scene

DT = 1.0 / 240.0
FRAME_EVERY = 24  # ticks: 10 scene frames per simulated second
# Ticks between pacing sleeps: the simulated arm runs at most 25 ms ahead of the wall clock,
# so a safety stop during a sleep finds it where a real arm would be.
PACE_EVERY = 6
# Wall seconds between hand-offs of recorded frames to `on_frames` (the store, for the live
# 3D view). Below the 0.1 s between frames at real-time pace, so there each frame is stored as
# it is recorded: with 0.25 s batches a frame waited 0.12 s on average before anyone could see
# it, the largest term of the live view's lag. Faster than real time it still batches.
FLUSH_S = 0.075
APPROACH_HEIGHT = 0.12  # above move_from, where the straight descent starts
MAX_DESCENT = 0.10  # below move_from before giving up on contact
CART_STEP = 0.01  # IK waypoint spacing along straight moves, metres
CART_SPEED, CART_ACC = 0.20, 1.0  # m/s, m/s^2 for straight tool moves
IK_TOL = 0.01  # metres: worse than this is unreachable
DROP_TOL = 0.02  # metres the held part may slip before it counts as dropped
RELEASE_TIME = 0.25  # s the arm waits after releasing, for the part to fall clear
TILTS = (0.0, 20.0, 40.0, 60.0)  # degrees from vertical allowed at the release point


def tilted_down(radial: np.ndarray, deg: float) -> tuple[float, ...]:
    """The DOWN orientation tipped by deg towards the horizontal direction radial."""
    if deg == 0.0 or np.linalg.norm(radial) < 1e-9:
        return DOWN
    axis = np.cross([0.0, 0.0, -1.0], radial / np.linalg.norm(radial))
    tip = p.getQuaternionFromAxisAngle(axis.tolist(), math.radians(deg))
    return p.multiplyTransforms((0, 0, 0), tip, (0, 0, 0), DOWN)[1]


def _rounded(qs: list[np.ndarray]) -> list[list[float]]:
    """Joint waypoints as JSON-able lists (0.1 mrad is far below any tolerance here)."""
    return [[round(float(v), 4) for v in q] for q in qs]


class SceneFrame(dict):
    """A recorded frame ({"t", "joints", "parts"}) that also knows the wall time it was taken,
    so a viewer can tell how far behind the worker it shows the cell."""

    __slots__ = ("wall",)

    def __init__(self, **fields: Any):
        super().__init__(**fields)
        self.wall: float | None = None


class Motion:
    """Executes actions on one cell: owns the simulated clock and the recorded scene frames."""

    def __init__(self, arm: Arm, cup: VacuumCup, checker: CollisionChecker, scene: Scene,
                 template: RobotTemplate, *, plan_time: float = 1.0, seed: int = 0,
                 pace: float = 0.0, planner: str = "RRTConnect"):
        self.arm, self.cup, self.checker = arm, cup, checker
        self.scene, self.template = scene, template
        self.cid = arm.cid
        self.plan_time = plan_time
        planner_class(planner)  # an unknown planner fails the cell, not a move half-way
        self.planner = planner
        self.seed = seed
        self.time = 0.0
        self._ticks = 0
        # Wall seconds per simulated second (0: as fast as possible). Pacing lets a person
        # watch the robot live and gives tests time to act between steps.
        self.pace = pace
        self.knock_off_after_s: float | None = None  # test hook, see SimCell.knock_off
        # Set = safety stop: checked every tick, before every IK solve and during planning.
        self.halt: Halt | None = None
        # Told what the motion is doing ("ik", "planning", "motion"), for the halt's record.
        self.on_phase: Callable[[str], None] | None = None
        self._pace_ref = (time.monotonic(), 0.0)
        self.frames: list[dict[str, Any]] = []
        self.on_frames: Callable[[], None] | None = None  # called about every FLUSH_S
        self._flushed_at = time.monotonic()
        self.segments: list[dict[str, Any]] = []
        self.max_penetration = 0.0  # metres, deepest robot/cup contact since the last reset
        self.release_tilt_deg = 0.0  # the cup's tilt at the last release goal found
        self.moving = "idle"  # the segment the arm is in (named in the deepest contact)
        # The segment and contact of max_penetration: what went into what, where.
        self.deepest_contact: tuple[str, Contact] | None = None
        # (body, link) of everything on the robot that can collide: arm links and the cup.
        self._solid_links = [(arm.body, k) for k in range(-1, arm.num_links)
                             if p.getCollisionShapeData(arm.body, k, physicsClientId=self.cid)]
        self._solid_links.append((cup.body, -1))
        scale = template.speed_scale
        self.vmax = np.asarray(template.max_velocity) * scale
        self.amax = np.asarray(template.max_acceleration) * scale

    # --- the clock -------------------------------------------------------------------------

    def halted(self) -> bool:
        """Whether a safety stop has been asked for."""
        return self.halt is not None and self.halt.is_set()

    def check_halt(self) -> None:
        """SafetyStop once a stop is asked for: nothing commands the arm after."""
        if self.halted():
            raise SafetyStop("safety stop")

    def phase(self, name: str) -> None:
        """Say what the motion is doing now (for the record of a halt)."""
        if self.on_phase is not None:
            self.on_phase(name)

    def tick(self, q: np.ndarray | None = None, qd: np.ndarray | None = None) -> None:
        """One 240 Hz control tick: set the arm (if q is given), step physics, maybe record."""
        if self.halted():
            # Safety stop: the arm brakes where the last tick left it; the cup keeps its seal.
            self.arm.brake()
            raise SafetyStop("safety stop")
        if q is not None:
            self.arm.drive(q, qd)
        self.cup.follow()
        p.stepSimulation(physicsClientId=self.cid)
        self._track_penetration()
        self.time += DT
        self._ticks += 1
        if self._ticks % FRAME_EVERY == 0:
            self.record_frame()
        if self.pace > 0 and self._ticks % PACE_EVERY == 0:
            self._keep_pace()

    def _track_penetration(self) -> None:
        """Deepest overlap of a robot link or the cup with the scene (the held part excluded).

        Closest points at distance 0 rather than contact points: the arm is kinematic and the
        cup static, and Bullet makes no contacts between two static bodies. Only the link/body
        pairs whose bounding boxes overlap are queried exactly: a bounding box costs a fifth of
        a closest-point query, and most pairs are far apart on most ticks.
        """
        cid, table = self.cid, self.scene.table
        others = [b for b in self.scene.fixtures + list(self.scene.parts.values())
                  if b != self.cup.held]
        boxes = [p.getAABB(b, physicsClientId=cid) for b in others]
        deepest = self.max_penetration
        for robot, link in self._solid_links:
            lo, hi = p.getAABB(robot, link, physicsClientId=cid)
            for body, (blo, bhi) in zip(others, boxes, strict=True):
                if (lo[0] > bhi[0] or blo[0] > hi[0] or lo[1] > bhi[1] or blo[1] > hi[1]
                        or lo[2] > bhi[2] or blo[2] > hi[2]):
                    continue
                if body == table and robot == self.arm.body and link in self.checker.table_ok:
                    continue  # the base standing on the table
                for pt in p.getClosestPoints(robot, body, 0.0, linkIndexA=link,
                                             physicsClientId=cid):
                    if -pt[8] > deepest:
                        deepest = -pt[8]
                        self.deepest_contact = (self.moving, self.checker.contact_of([pt]))
        self.max_penetration = deepest

    def _keep_pace(self) -> None:
        """Sleep so simulated time runs no faster than `pace` allows; never catch up in bursts."""
        wall0, sim0 = self._pace_ref
        ahead = wall0 + (self.time - sim0) * self.pace - time.monotonic()
        if ahead > 0:
            if isinstance(self.halt, threading.Event):
                self.halt.wait(ahead)  # a stop wakes the arm's loop at once, to brake
            else:
                time.sleep(ahead)
        elif ahead < -0.5:
            self._pace_ref = (time.monotonic(), self.time)

    def idle(self, seconds: float) -> None:
        """Hold the arm still while physics runs."""
        self.phase("motion")
        q = self.arm.q()
        for _ in range(max(1, round(seconds / DT))):
            self.tick(q)

    def record_frame(self) -> None:
        """Append a scene frame: sim time, arm joints, every part's world pose."""
        parts = {}
        for pid, body in self.scene.parts.items():
            pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=self.cid)
            parts[pid] = {"pos": [round(v, 5) for v in pos], "quat": [round(v, 5) for v in quat]}
        frame = SceneFrame(t=round(self.time, 4), joints=[round(v, 5) for v in self.arm.q()],
                           parts=parts)
        frame.wall = round(time.time(), 3)
        self.frames.append(frame)
        if self.on_frames is not None and time.monotonic() - self._flushed_at >= FLUSH_S:
            self._flushed_at = time.monotonic()
            self.on_frames()

    # --- building blocks -------------------------------------------------------------------

    def _obstacles(self, *exclude: int | None) -> list[int]:
        skip = {b for b in exclude if b is not None} | {self.cup.held, self.scene.table}
        bodies = self.scene.fixtures + list(self.scene.parts.values())
        return [b for b in bodies if b not in skip]

    def _ik(self, target: np.ndarray, seed: np.ndarray | None = None, *,
            nullspace: bool = True) -> np.ndarray:
        self.check_halt()
        self.phase("ik")
        q, err = self.arm.ik(target, DOWN, seed=seed, nullspace=nullspace)
        if err > IK_TOL:
            raise MotionFailed(f"cannot reach {np.round(target, 3).tolist()} (IK error "
                               f"{err * 100:.1f} cm)", reason="unreachable")
        return q

    def move_joint(self, goal: np.ndarray, name: str, *exclude: int | None) -> None:
        """Plan to goal (straight line or OMPL, clear of the scene) and follow the timed path."""
        self.check_halt()
        self.phase("planning")
        self.checker.obstacles = self._obstacles(*exclude)
        start = self.arm.q()
        with self.checker.checking():
            try:
                path = plan_joint_path(start, goal, self.arm.lower, self.arm.upper,
                                       self.checker.valid, time_limit=self.plan_time,
                                       seed=self.seed, planner=self.planner, halt=self.halt)
            except MotionFailed as exc:
                raise self._explained(exc, name, start, goal) from None
        self.phase("motion")
        t0, self.moving = self.time, name
        for q, qd in sample_path(path.waypoints, self.vmax, self.amax, DT):
            self.tick(q, qd)
            if (name == "transit" and self.knock_off_after_s is not None
                    and self.time - t0 >= self.knock_off_after_s):
                self.knock_off_after_s = None
                self.cup.release()  # the test hook's bump: the seal breaks mid-transit
        self.segments.append({"name": name, "planner": path.planner,
                              "planning_time_s": round(path.planning_time_s, 4),
                              "path_length_rad": round(path.length_rad, 4),
                              "waypoints": len(path.waypoints),
                              "trajectory": _rounded(path.waypoints),
                              "duration_s": round(self.time - t0, 4)})

    def _explained(self, exc: MotionFailed, segment: str, start: np.ndarray,
                   goal: np.ndarray) -> MotionFailed:
        """A planning failure with the segment, the configuration and what collides in it."""
        if exc.reason != "no_path":
            return exc
        lines = [f"{segment}: {exc}"]
        for label, q in (("start", start), ("goal", goal)):
            contact = self.checker.first_contact(q)
            if contact is not None:
                lines.append(f"at the {label} {_rounded([q])[0]}: {contact}")
        return MotionFailed("; ".join(lines), reason="no_path")

    def cartesian(self, target: np.ndarray, name: str,
                  stop_on: list[int] | None = None) -> int | None:
        """Move the cup tip in a straight line, tool down; with stop_on, stop at first contact.

        Returns the body touched (None if the line was completed without contact).
        """
        t_plan = time.perf_counter()
        start = self.arm.tool_point()
        dist = float(np.linalg.norm(target - start))
        n = max(1, math.ceil(dist / CART_STEP))
        qs = [self.arm.q()]
        for k in range(1, n + 1):
            # Seeded from the previous waypoint, without null-space pull: continuous joints.
            try:
                qs.append(self._ik(start + (target - start) * k / n, seed=qs[-1],
                                   nullspace=False))
            except MotionFailed:
                if stop_on is None or k == 1:
                    raise
                # A search for contact may end where the arm runs out of reach.
                dist, n = dist * (k - 1) / n, k - 1
                break
        planning = time.perf_counter() - t_plan
        self.phase("motion")
        total = trapezoid_duration(dist, CART_SPEED, CART_ACC)
        t0, touched, length, self.moving = self.time, None, 0.0, name
        steps = max(1, math.ceil(total / DT))
        prev, i = qs[0], 0
        for k in range(1, steps + 1):
            s, _ = trapezoid_position(min(k * DT, total), dist, CART_SPEED, CART_ACC)
            x = (s / dist) * n if dist > 0 else n
            i = min(int(x), n - 1)
            q = qs[i] + (qs[i + 1] - qs[i]) * (x - i)
            self.tick(q, (q - prev) / DT)
            length += float(np.linalg.norm(q - prev))
            prev = q
            if stop_on is not None:
                touched = self.cup.touching(stop_on)
                if touched is not None:
                    break
        self.arm.drive(prev)  # come to rest where the line stopped
        self.segments.append({"name": name, "planner": "cartesian",
                              "planning_time_s": round(planning, 4),
                              "path_length_rad": round(length, 4), "waypoints": n + 1,
                              # The waypoints passed, and where the line stopped.
                              "trajectory": _rounded([*qs[:i + 1], prev]),
                              "duration_s": round(self.time - t0, 4)})
        return touched

    def release_config(self, place: np.ndarray, *seeds: np.ndarray) -> np.ndarray:
        """A collision-free joint goal with the cup tip at place: down if possible, else tilted.

        IK starts from home (and home turned towards place), then from each of seeds. Whatever
        the cup holds is part of the check.
        """
        radial = (place - np.asarray(self.template.base_pose.xyz))[:2]
        radial = np.array([radial[0], radial[1], 0.0])
        self.checker.obstacles = self._obstacles()
        best_err, contact = math.inf, None
        self.phase("ik")
        for deg in TILTS:
            orn = tilted_down(radial, deg)
            for seed in (None, *seeds):
                self.check_halt()
                q, err = self.arm.ik(place, orn, seed=seed)
                best_err = min(best_err, err)
                if err <= IK_TOL:
                    with self.checker.checking():
                        contact = self.checker.first_contact(q)
                    if contact is None:
                        self.release_tilt_deg = deg
                        return q
        where = np.round(place, 3).tolist()
        if contact is not None:  # reached, but never clear: say what the last try hit
            raise MotionFailed(f"the arm collides at the release point {where}: {contact}",
                               reason="no_path")
        raise MotionFailed(f"cannot reach the release point {where} (IK error "
                           f"{best_err * 100:.1f} cm)", reason="unreachable")

    def _release_config_holding(self, place: np.ndarray, planned: np.ndarray) -> np.ndarray:
        """The release goal found before the pick, unless the part now on the cup hits something
        there (a wide lid against the arm or the tray): then solved again, also from here."""
        self.checker.obstacles = self._obstacles()
        with self.checker.checking():
            if self.checker.valid(planned):
                return planned
        return self.release_config(place, self.arm.q())

    # --- primitives ------------------------------------------------------------------------

    def pick_and_place(self, action: Action) -> None:
        """Approach above move_from, descend to contact, suck, lift, carry to move_to, release."""
        pick = self.template.to_world(action.move_from)
        place = self.template.to_world(action.move_to)
        above = pick + np.array([0.0, 0.0, APPROACH_HEIGHT])
        bottom = pick - np.array([0.0, 0.0, MAX_DESCENT])
        q_above = self._ik(above)
        self._ik(pick, seed=q_above)  # fail early, before moving, if the part is out of reach
        q_place = self.release_config(place)
        self.move_joint(q_above, "approach")
        touched = self.cartesian(bottom, "descend",
                                 stop_on=list(self.scene.parts.values()) + self.scene.fixtures)
        if touched is None or touched not in self.scene.parts.values():
            raise MotionFailed("the cup found no part to seal on", reason="grip_failed")
        self._check_seal(touched)
        self.cup.attach(touched)
        self.checker.on_attach()
        self.cartesian(np.array([pick[0], pick[1], above[2]]), "lift")
        self.move_joint(self._release_config_holding(place, q_place), "transit")
        if self.cup.slip() > DROP_TOL:
            raise MotionFailed("the part came off the cup on the way", reason="dropped")
        released = self.cup.release()
        t0 = self.time
        self.idle(RELEASE_TIME)
        self.segments.append({"name": "release", "planner": "none", "planning_time_s": 0.0,
                              "path_length_rad": 0.0, "waypoints": 1,
                              "trajectory": _rounded([self.arm.q()]),
                              "duration_s": round(self.time - t0, 4)})
        self.move_joint(self.arm.home, "retreat", released)

    def _check_seal(self, body: int) -> None:
        """MotionFailed(grip_failed) when the cup touched the part inside its no-seal zone.

        Only the cup judges this, from where it touched the part relative to the part's own
        top-face centre (a box's centre seen from above), as a real cup leaks on a hole."""
        pid = next(k for k, b in self.scene.parts.items() if b == body)
        radius = self.scene.no_seal.get(pid, 0.0)
        if radius <= 0:
            return
        pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=self.cid)
        inv_pos, inv_quat = p.invertTransform(pos, quat)
        local, _ = p.multiplyTransforms(inv_pos, inv_quat, tuple(self.arm.tool_point()),
                                        (0, 0, 0, 1))
        off = math.hypot(local[0], local[1])
        if off < radius:
            raise MotionFailed(f"the cup leaked on part {pid!r}: it touched {off * 100:.1f} cm "
                               f"from the top centre, where it cannot seal (within "
                               f"{radius * 100:.1f} cm)", reason="grip_failed")

    def finish_held(self, place: np.ndarray) -> None:
        """Carry what the cup still holds to `place` and release it (resuming a safety stop)."""
        self.checker.on_attach()
        self.checker.obstacles = self._obstacles()
        with self.checker.checking():
            clear = self.checker.valid(self.arm.q())
        if not clear:  # stopped in the grip or the lift, part still near the product
            self.cartesian(self.arm.tool_point() + np.array([0.0, 0.0, APPROACH_HEIGHT]), "lift")
        # IK starts from home whatever the arm's pose, so the drop is the one a pick makes.
        self.move_joint(self.release_config(place), "transit")
        released = self.cup.release()
        self.idle(RELEASE_TIME)
        self.move_joint(self.arm.home, "retreat", released)

    def drag(self, action: Action) -> None:
        """Lower the cup at move_from, push in a straight line to move_to, lift, go home."""
        start = self.template.to_world(action.move_from)
        end = self.template.to_world(action.move_to)
        end[2] = start[2]  # a push stays at one height
        above = start + np.array([0.0, 0.0, APPROACH_HEIGHT])
        self.move_joint(self._ik(above), "approach")
        self.cartesian(start, "descend", stop_on=self.scene.fixtures)
        self.cartesian(end, "push", stop_on=[self.scene.table])
        self.cartesian(self.arm.tool_point() + np.array([0.0, 0.0, APPROACH_HEIGHT]), "lift")
        self.move_joint(self.arm.home, "retreat")

    def recover(self) -> None:
        """After a failure: drop anything held, back off upwards, return home (teleport last)."""
        released = self.cup.release()
        if np.linalg.norm(self.arm.q() - self.arm.home) < 1e-3:
            return
        try:
            self.cartesian(self.arm.tool_point() + np.array([0.0, 0.0, 0.05]), "recover_lift")
            self.move_joint(self.arm.home, "recover_home", released)
        except MotionFailed:  # a SafetyStop passes: a stopped arm stays where it braked
            # A real cell would need an operator here; the simulator puts the arm back home.
            self.arm.drive(self.arm.home)
            self.cup.follow()
