"""TAMP primitives: pick-and-place and drag, as planned joint moves and straight Cartesian moves
(the jaws' pick-and-place is app.sim.grasping).

The arm is driven kinematically (joint positions and velocities set every 240 Hz tick) while physics
steps where contact can happen (the descent, the grip, the lift, the release, anything still
moving); a planned move through a still cell goes without dynamics (app.sim.motion_clock).
Positions in actions are in the robot base frame; everything here is world frame.
`Motion` builds on the clock (app.sim.motion_clock), the IK goals (app.sim.ik_goals) and the
straight moves (app.sim.cartesian); the planned joint moves and the sequences of the primitives
are here.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import pybullet as p

from app.errors import MotionFailed
from app.pipeline.schemas import Action
from app.sim.arm import Arm
from app.sim.cartesian import CART_STEP
from app.sim.collision import CollisionChecker
from app.sim.grasping import APPROACH_HEIGHT, DROP_TOL, RELEASE_TIME, JawMoves
from app.sim.gripper import VacuumCup
from app.sim.ik_goals import IK_TOL, TILTS, tilted_down
from app.sim.motion import rounded_waypoints, sample_path
from app.sim.motion_clock import DT, STILL_CHECK_EVERY, SceneFrame
from app.sim.planner import plan_joint_path, planner_class
from app.sim.robot import RobotTemplate
from app.sim.world import Scene

# Kept importable from here, where they were defined before the clock, the IK goals and the
# straight moves had modules of their own.
__all__ = ["APPROACH_HEIGHT", "CART_STEP", "DT", "IK_TOL", "TILTS", "Motion", "SceneFrame",
           "tilted_down"]

MAX_DESCENT = 0.10  # below move_from before giving up on contact
CONTACT_DEPTH = 0.01  # below the part's top the descent must reach, checked before moving


class Motion(JawMoves):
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
        self._ticks, self._unplaced = 0, None
        # Wall seconds per simulated second (0: as fast as possible). Pacing lets a person
        # watch the robot live and gives tests time to act between steps.
        self.pace = pace
        self.knock_off_after_s: float | None = None  # test hook, see SimCell.knock_off
        # Set = safety stop: checked every tick, before every IK solve and during planning.
        self.halt = None
        # Told what the motion is doing ("ik", "planning", "motion"), for the halt's record.
        self.on_phase = None
        self._pace_ref = (time.monotonic(), 0.0)
        self.frames: list[dict[str, Any]] = []
        self.on_frames = None  # called about every FLUSH_S (app.sim.motion_clock)
        self._flushed_at = time.monotonic()
        self.segments: list[dict[str, Any]] = []
        self.max_penetration = 0.0  # metres, deepest robot/cup contact since the last reset
        self.release_tilt_deg = 0.0  # the cup's tilt at the last release goal found
        self.moving = "idle"  # the segment the arm is in (named in the deepest contact)
        # The segment and contact of max_penetration: what went into what, where.
        self.deepest_contact = None
        # (body, link) of the arm's links that can collide; the tool's are added per call.
        self._arm_links = [(arm.body, k) for k in range(-1, arm.num_links)
                           if p.getCollisionShapeData(arm.body, k, physicsClientId=self.cid)]
        scale = template.speed_scale
        self.vmax = np.asarray(template.max_velocity) * scale
        self.amax = np.asarray(template.max_acceleration) * scale

    @property
    def _solid_links(self) -> list[tuple[int, int]]:
        """(body, link) of everything on the robot that can collide: the arm's links and the
        worn tool's body (the cup; a gripper of its own; none for the arm's own fingers)."""
        body = self.cup.body
        if body is None:
            return self._arm_links
        return [*self._arm_links, *((body, k) for k in
                                    range(-1, p.getNumJoints(body, physicsClientId=self.cid)))]

    # --- planned joint moves --------------------------------------------------------------

    def move_joint(self, goal: np.ndarray, name: str, *exclude: int | None) -> None:
        """Plan to goal (straight line or OMPL, clear of the scene) and follow the timed path."""
        self.check_halt()
        wall_start = time.time()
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
        # With the scene still the planned path needs no dynamics (motion_clock.scene_still);
        # looked at again every few ticks, since a moving robot may come near what it ignores.
        ignored = tuple(b for b in exclude if b is not None)
        still = False
        for k, (q, qd) in enumerate(sample_path(path.waypoints, self.vmax, self.amax, DT)):
            if k % STILL_CHECK_EVERY == 0 and self.knock_off_after_s is None:
                still = self.scene_still(ignored)
            # A free move places the arm only for the next look (and the frames).
            self.tick(q, qd, dynamics=not still, place=(k + 1) % STILL_CHECK_EVERY == 0)
            if (name == "transit" and self.knock_off_after_s is not None
                    and self.time - t0 >= self.knock_off_after_s):
                self.knock_off_after_s = None
                self.cup.release()  # the test hook's bump: the seal breaks mid-transit
        self.catch_up()
        self.add_segment(name, path.planner, path.planning_time_s, path.length_rad,
                         len(path.waypoints), path.waypoints, t0, wall_start)

    def _explained(self, exc: MotionFailed, segment: str, start: np.ndarray,
                   goal: np.ndarray) -> MotionFailed:
        """A planning failure with the segment, the configuration and what collides in it."""
        if exc.reason != "no_path":
            return exc
        lines = [f"{segment}: {exc}"]
        for label, q in (("start", start), ("goal", goal)):
            contact = self.checker.first_contact(q)
            if contact is not None:
                lines.append(f"at the {label} {rounded_waypoints([q])[0]}: {contact}")
        return MotionFailed("; ".join(lines), reason="no_path")

    # --- primitives ------------------------------------------------------------------------

    def pick_and_place(self, action: Action) -> None:
        """Approach above move_from, descend to contact, suck, lift, carry to move_to, release."""
        pick = self.template.to_world(action.move_from)
        place = self.template.to_world(action.move_to)
        above = pick + np.array([0.0, 0.0, APPROACH_HEIGHT])
        bottom = pick - np.array([0.0, 0.0, MAX_DESCENT])
        # The cup meets the part's top tool height below move_from: the descent must get there.
        deep = pick - np.array([0.0, 0.0, self.template.marker_to_base[2] + CONTACT_DEPTH])
        q_above = self.descent_ik(above, deep)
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
        t0, wall_start = self.time, time.time()
        self.idle(RELEASE_TIME)
        self.add_segment("release", "none", 0.0, 0.0, 1, [self.arm.q()], t0, wall_start)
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
        self.move_joint(self.descent_ik(above, start), "approach")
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
