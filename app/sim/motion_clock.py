"""The simulated clock of one cell's motion: 240 Hz control ticks that step physics, watch for
a safety stop and for the robot going into the scene, keep pace with the wall clock, and
record scene frames and the segments moved.

The arm is driven kinematically (joint positions and velocities set every tick) while physics
steps, so carried parts hang on the suction constraint and released parts fall and pile up
physically. A planned move through a still cell skips the dynamics (`scene_still`).
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pybullet as p

from app.errors import Halt, SafetyStop
from app.sim.arm import Arm
from app.sim.collision import CollisionChecker, Contact
from app.sim.gripper import VacuumCup
from app.sim.motion import rounded_waypoints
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
# A part counts as still below these speeds (m/s, rad/s): resting parts only jitter in the
# solver's last digits. While every part but the held one is still and the robot is clear of
# what its planner was told to ignore, a planned joint move needs no dynamics (its path is
# collision-checked, the held part with it): the arm moves kinematically, carries the held part
# rigidly, and physics is not stepped, which is most of a job's ticks' cost. A straight move
# (the descent, the lift) does the same while the robot is clear of every body; contact (the
# grip, the first centimetres of a lift, the release) always steps physics.
STILL_M_S = 1e-3
STILL_RAD_S = 1e-2
STILL_CHECK_EVERY = 12  # ticks between looks while something still moves
CLEAR_M = 0.02  # how far the robot must be from an ignored body to move without dynamics
# A held part is carried rigidly only when the seal holds it with this margin over its weight
# (the arm's accelerations included); a heavier one rides on the constraint and may slip.
HOLD_MARGIN = 3.0


class SceneFrame(dict):
    """A recorded frame ({"t", "joints", "parts"}) that also knows the wall time it was taken,
    so a viewer can tell how far behind the worker it shows the cell."""

    __slots__ = ("wall",)

    def __init__(self, **fields: Any):
        super().__init__(**fields)
        self.wall: float | None = None


class MotionClock:
    """The clock, the halt, the penetration monitor and the records of a cell's motion (the
    state is set by app.sim.primitives.Motion, which builds on this)."""

    arm: Arm
    cup: VacuumCup
    checker: CollisionChecker
    scene: Scene
    template: RobotTemplate
    cid: int
    time: float
    _ticks: int
    _unplaced: np.ndarray | None  # the pose a tick left unplaced (tick's `place`)
    pace: float
    halt: Halt | None
    on_phase: Callable[[str], None] | None
    _pace_ref: tuple[float, float]
    frames: list[dict[str, Any]]
    on_frames: Callable[[], None] | None
    _flushed_at: float
    segments: list[dict[str, Any]]
    max_penetration: float
    moving: str
    deepest_contact: tuple[str, Contact] | None
    _solid_links: list[tuple[int, int]]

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

    def tick(self, q: np.ndarray | None = None, qd: np.ndarray | None = None,
             dynamics: bool = True, place: bool = True) -> None:
        """One 240 Hz control tick: set the arm (if q is given), step physics (unless the
        move needs no dynamics: `scene_still`), maybe record. A tick without dynamics and with
        `place` False leaves the arm where it is unless a frame is due: nothing reads the pose
        in between (the caller places it before it looks again, and `catch_up` at the end)."""
        if self.halted():
            # Safety stop: the arm brakes where the last tick left it; the cup keeps its seal.
            self.arm.brake()
            raise SafetyStop("safety stop")
        later = not dynamics and not place and (self._ticks + 1) % FRAME_EVERY != 0
        self._unplaced = q if later else None
        if not later:
            if q is not None and dynamics:
                self.arm.drive(q, qd)
            elif q is not None:  # without dynamics no motor acts: the joints are only placed
                self.arm.set(q)
            self.cup.follow()
        if dynamics:
            p.stepSimulation(physicsClientId=self.cid)
            self._track_penetration()
        elif not later:
            self.cup.carry()
        self.time += DT
        self._ticks += 1
        if self._ticks % FRAME_EVERY == 0:
            self.record_frame()
        if self.pace > 0 and self._ticks % PACE_EVERY == 0:
            self._keep_pace()

    def catch_up(self) -> None:
        """Place the arm (and what it carries) at the last tick's pose if that tick left it."""
        if self._unplaced is not None:
            self.arm.set(self._unplaced)
            self.cup.follow()
            self.cup.carry()
            self._unplaced = None

    def scene_still(self, ignored: tuple[int, ...] = ()) -> bool:
        """Whether a planned move may go without dynamics now: no part but the held one moves,
        and the robot (cup and held part included) is clear of the `ignored` bodies."""
        cid = self.cid
        held = self.cup.held
        # A part the jaws hold by friction moves with them only while physics steps.
        if held is not None and (not self.cup.rigid or p.getDynamicsInfo(
                held, -1, physicsClientId=cid)[0] * 9.81 * HOLD_MARGIN > self.cup.force):
            return False
        for body in self.scene.parts.values():
            if body == held:
                continue
            lin, ang = p.getBaseVelocity(body, physicsClientId=cid)
            if max(map(abs, lin)) > STILL_M_S or max(map(abs, ang)) > STILL_RAD_S:
                return False
        robot = [*self._solid_links, *([(held, -1)] if held is not None else [])]
        table, arm, on_table = self.scene.table, self.arm.body, self.checker.table_ok
        return not any(p.getClosestPoints(body, other, CLEAR_M, linkIndexA=link,
                                          physicsClientId=cid)
                       for body, link in robot for other in ignored
                       if not (other == table and body == arm and link in on_table))

    def everything_else(self) -> tuple[int, ...]:
        """Every body a straight move could touch: the fixtures and the parts not held."""
        return tuple(b for b in [*self.scene.fixtures, *self.scene.parts.values()]
                     if b != self.cup.held)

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

    def set_clock(self, t: float) -> None:
        """Run the clock on from `t` (a resumed job's), pacing from now: measured from the
        old reference, a resumed cell slept as long as the job had already run (9 s at
        pace 1 after a question at t = 9 s) before it moved again."""
        self.time = t
        self._pace_ref = (time.monotonic(), t)

    @contextlib.contextmanager
    def unpaced(self) -> Iterator[None]:
        """Physics as fast as it goes inside the block (a rebuilt cell set up as the job left
        it, a part a person puts back), paced again from where the clock then stands."""
        pace, self.pace = self.pace, 0.0
        try:
            yield
        finally:
            self.pace = pace
            self._pace_ref = (time.monotonic(), self.time)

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
        if not self.cup.rigid:  # the jaws: where the fingers are, for the 3D view
            frame["fingers"] = [round(v, 5) for v in self.cup.finger_q()]
        frame.wall = round(time.time(), 3)
        self.frames.append(frame)
        if self.on_frames is not None and time.monotonic() - self._flushed_at >= FLUSH_S:
            self._flushed_at = time.monotonic()
            self.on_frames()

    def add_segment(self, name: str, planner: str, planning_time_s: float,
                    path_length_rad: float, waypoints: int, trajectory: list[np.ndarray],
                    t0: float, wall_start: float) -> None:
        """Record a segment moved since sim time t0: how it was planned, its path and timing.

        `started_at` (when its planning began) and `ended_at` are wall-clock seconds: the
        trace's spans of the cell's motions are laid out by them (app/jobs/spans.py)."""
        self.segments.append({"name": name, "planner": planner,
                              "started_at": round(wall_start, 4),
                              "ended_at": round(time.time(), 4),
                              "planning_time_s": round(planning_time_s, 4),
                              "path_length_rad": round(path_length_rad, 4),
                              "waypoints": waypoints,
                              "trajectory": rounded_waypoints(trajectory),
                              "duration_s": round(self.time - t0, 4)})
