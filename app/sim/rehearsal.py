"""A private pybullet world where a pick-and-place is tried on believed parts before the arm
moves (the loop's `Rehearser`, app/pipeline/cell.py). The jaws' pick asks the same questions
of the open fingers (app/sim/rehearsal_jaws.py).

The world holds what the cell's data sheet and the robot's template say (the table, the
deposit tray, the robot with its cup) and, for each rehearsal, the parts the job believes
in: static boxes over their base-frame footprints, from their believed bottoms to their tops.
Nothing of the real cell's state is read. A believed part the arm at home stands in is the
camera's view of the robot itself and is left out (the prediction names it). The arm is only
posed, never simulated: IK and the planner's collision checks answer four questions in the
order the motion meets them:

- reach: the cup reaches above the part and down onto its top (`unreachable`);
- descend: the straight way down stays clear of the other parts (`collision`);
- lift: the part comes up without pushing another part, as one resting on it would
  (`lifts_another`; any other contact is `collision`);
- transit and release: the arm with the part on its cup reaches the release point and gets
  there clear of everything, and the part hangs over the tray (`collision`, `unreachable`,
  `off_deposit`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import pybullet as p

from app.errors import MotionFailed
from app.pipeline.cell import BelievedSolid, Prediction
from app.pipeline.schemas import Action
from app.sim.arm import DOWN, Arm
from app.sim.cartesian import CART_STEP
from app.sim.collision import CollisionChecker, Contact
from app.sim.ik_goals import (
    DESCENT_STARTS,
    IK_TOL,
    TILTS,
    descent_posture,
    random_postures,
    tilted_down,
)
from app.sim.jaws import Gripper, JawGripper, make_gripper
from app.sim.planner import plan_joint_path
from app.sim.primitives import APPROACH_HEIGHT
from app.sim.rehearsal_jaws import rehearse_jaw_pick
from app.sim.robot import RobotTemplate
from app.sim.robot_urdf import resolve
from app.sim.world import add_table, add_tray

# Believed boxes are estimates (a few millimetres off at their edges): only things closer
# than CLEARANCE count as touching, and the held box is SHRINK_M smaller on every side below
# its top, so that the part it stands on, or a neighbour it touches, is no collision.
CLEARANCE = 0.002
SHRINK_M = 0.004
# How deep a held part is taken to be at most. Its believed bottom is the top of what it rests
# on, or the table when the camera saw nothing under it (a lid over a hidden stack, a raised
# product's support): a column that deep would drag along everything beside it. Deeper parts
# are modelled short; the cell's own planner still checks the real motion.
HELD_DEPTH_M = 0.06
ABOVE_M = 0.005  # a top this much higher may rest on the held part (as the belief's rule)
PLAN_TIME_S = 0.3  # for a transit that is not clear in a straight line
RGB = (0.6, 0.6, 0.9, 0.4)


class RehearsalWorld:
    """The cell's robot, table and tray in a pybullet client of their own."""

    def __init__(self, template: RobotTemplate, deposit_world: Sequence[float]):
        template = resolve(template)  # the cell passes its own, resolved already
        self.template = template
        self.deposit = np.asarray(deposit_world, float)
        self.cid = p.connect(p.DIRECT)
        try:
            table = add_table(self.cid)
            self.tray = add_tray(self.cid, (self.deposit[0], self.deposit[1]),
                                 template.tray_size)
            self.arm = Arm(self.cid, template)
            self.cup = make_gripper(self.cid, self.arm, template)
            self.tools: dict[str, Gripper] = {self.cup.kind: self.cup}
            jaw = template.tools.parallel_jaw if template.tools is not None else None
            if jaw is not None and self.cup.kind != "parallel_jaw":  # a tool changer's
                self.tools["parallel_jaw"] = JawGripper(self.cid, self.arm, jaw,
                                                        template.library_roots())
            self.checker = CollisionChecker(self.arm, self.cup, table, clearance=CLEARANCE)
            self.checker.labels[self.tray] = "the deposit tray"
        except BaseException:
            p.disconnect(physicsClientId=self.cid)
            raise
        self.bodies: list[int] = []

    def close(self) -> None:
        """Disconnect the private client."""
        if self.cid >= 0:
            p.disconnect(physicsClientId=self.cid)
            self.cid = -1

    def rehearse(self, action: Action, parts: list[BelievedSolid], held: int | None
                 ) -> Prediction:
        """Try `action` on the believed `parts`, part `held` on the cup (module docstring)."""
        t0 = time.perf_counter()
        if action.type != "pick_and_place":
            return Prediction(ok=True, message=f"a {action.type} is not rehearsed")
        if action.tool not in self.tools:
            return Prediction(ok=False, reason="unreachable",
                              message=f"the robot wears no {action.tool}")
        self.cup = self.checker.cup = self.tools[action.tool]  # the tool the action uses
        self._build(parts, held)
        left_out = self._robot_itself(parts, held)
        try:
            if isinstance(self.cup, JawGripper):
                prediction = rehearse_jaw_pick(self, self.cup, action, parts, held, left_out)
            else:
                prediction = self._pick_and_place(action, parts, held, left_out)
        except MotionFailed as exc:
            prediction = Prediction(ok=False, reason=exc.reason, message=str(exc))
        finally:
            self.cup.release()
        prediction.seconds = time.perf_counter() - t0
        prediction.left_out = [parts[k].name for k in left_out]
        return prediction

    # --- the world ---------------------------------------------------------------------------

    def _build(self, parts: list[BelievedSolid], held: int | None) -> None:
        """Replace the believed boxes of the last rehearsal with these."""
        for body in self.bodies:
            p.removeBody(body, physicsClientId=self.cid)
            self.checker.labels.pop(body, None)
        self.bodies = []
        for index, part in enumerate(parts):
            shrink = 0.0
            if index == held:
                shrink = SHRINK_M
                part = replace(part, bottom_m=max(part.bottom_m, part.top_m - HELD_DEPTH_M))
            self.bodies.append(self._box(part, shrink))
            self.checker.labels[self.bodies[-1]] = f"the believed {part.name.removeprefix('the ')}"

    def _robot_itself(self, parts: list[BelievedSolid], held: int | None) -> set[int]:
        """The believed parts the arm at home stands in: the camera saw a piece of the robot
        (its base is gray like a case), not a part, so they are left out as obstacles."""
        inside = set()
        with self.arm.probing():
            self.arm.set(self.arm.home)
            for index, body in enumerate(self.bodies):
                points = p.getClosestPoints(self.arm.body, body, 0.0, physicsClientId=self.cid)
                if index != held and any(pt[8] < -CLEARANCE for pt in points):
                    inside.add(index)
        return inside

    def _box(self, part: BelievedSolid, shrink: float) -> int:
        """A static box over the part's footprint (world frame), `shrink` in from its sides
        and bottom."""
        centre = self.template.to_world((*part.centre, 0.0))
        yaw = part.yaw + self.template.base_pose.rpy[2]
        half = (*(max(h - shrink, 0.002) for h in part.half),
                max((part.top_m - part.bottom_m - shrink) / 2, 0.002))
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=self.cid)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=RGB,
                                  physicsClientId=self.cid)
        return p.createMultiBody(0.0, col, vis, basePosition=(centre[0], centre[1],
                                                              part.top_m - half[2]),
                                 baseOrientation=p.getQuaternionFromEuler((0.0, 0.0, yaw)),
                                 physicsClientId=self.cid)

    # --- the motion --------------------------------------------------------------------------

    def _pick_and_place(self, action: Action, parts: list[BelievedSolid], held: int | None,
                        left_out: set[int]) -> Prediction:
        """The four questions of the module's docstring, in order."""
        pick = self.template.to_world(action.move_from)
        place = self.template.to_world(action.move_to)
        if held is not None:  # the descent stops where the cup meets the part's top
            pick[2] = parts[held].top_m
        above = pick + np.array([0.0, 0.0, APPROACH_HEIGHT])
        others = [b for k, b in enumerate(self.bodies) if k != held and k not in left_out]
        self.checker.obstacles = [*others, self.tray]
        starts = iter(random_postures(self.arm, DESCENT_STARTS))
        q_above = descent_posture(self.arm, self._ik(above, None, "the point above the part"),
                                  above, pick, DOWN, starts, self.checker.clear_at)
        q_grip = self._ik(pick, q_above, "the part's top")
        if (problem := self._line(q_above, pick, "descend")) is not None:
            return problem
        if held is None:
            return Prediction(ok=True, message="no believed part under the grip: the reach "
                                               "and the descent are clear")
        self.arm.set(q_grip)
        self.cup.follow()
        self.cup.attach(self.bodies[held])
        self.checker.on_attach()
        self.checker.obstacles = self._lift_obstacles(parts, held, left_out)
        if (problem := self._line(q_grip, above, "lift", parts[held])) is not None:
            return problem
        self.checker.obstacles = [*others, self.tray]
        q_lifted = self.arm.q()
        q_release = self._release(place, q_lifted)
        if (problem := self._transit(q_lifted, q_release)) is not None:
            return problem
        return self._over_tray(q_release, parts[held])

    def _lift_obstacles(self, parts: list[BelievedSolid], held: int,
                        left_out: set[int]) -> list[int]:
        """What the lift must keep clear of: every part but those the held part already
        touches at rest whose tops are no higher than its own (what it stands on or beside:
        believed edges overlap by a centimetre or two where the camera sees sides), which the
        part moves away from. A part over it stays in: that one would be lifted with it."""
        held_body, top = self.bodies[held], parts[held].top_m
        keep = []
        for index, body in enumerate(self.bodies):
            if index == held or index in left_out:
                continue
            touching = p.getClosestPoints(held_body, body, CLEARANCE, physicsClientId=self.cid)
            if not touching or parts[index].top_m >= top + ABOVE_M:
                keep.append(body)
        return [*keep, self.tray]

    def _ik(self, target: np.ndarray, seed: np.ndarray | None, what: str) -> np.ndarray:
        """The configuration with the cup tip at `target`, pointing down; unreachable if none."""
        q, err = self.arm.ik(target, DOWN, seed=seed)
        if err > IK_TOL:
            raise MotionFailed(f"reach: the cup cannot reach {what} at "
                               f"{np.round(self.template.to_base(target), 3).tolist()} (base "
                               f"frame; IK error {err * 100:.1f} cm)", reason="unreachable")
        return q

    def _line(self, start_q: np.ndarray, target: np.ndarray, segment: str,
              held: BelievedSolid | None = None, orn: Sequence[float] = DOWN
              ) -> Prediction | None:
        """The straight tool move (the tool at `orn`) from where `start_q` puts it to
        `target`; None when clear."""
        with self.arm.probing():
            self.arm.set(start_q)
            start = self.arm.tool_point()
        n = max(1, math.ceil(float(np.linalg.norm(target - start)) / CART_STEP))
        q = start_q
        with self.checker.checking():
            for k in range(1, n + 1):
                q, err = self.arm.ik(start + (target - start) * k / n, orn, seed=q,
                                     nullspace=False)
                if err > IK_TOL:
                    return Prediction(ok=False, reason="unreachable", segment=segment,
                                      message=f"{segment}: the straight move leaves the arm's "
                                              f"reach (IK error {err * 100:.1f} cm)")
                contact = self.checker.first_contact(q)
                if contact is not None:
                    return self._collision(segment, contact, held)
        self.arm.set(q)
        self.cup.follow()
        return None

    def _collision(self, segment: str, contact: Contact, held: BelievedSolid | None
                   ) -> Prediction:
        """A contact as a prediction: lifting the part into another is `lifts_another`."""
        if held is not None and segment == "lift" and "held" in contact.first:
            return Prediction(ok=False, reason="lifts_another", segment=segment,
                              message=f"lift: {held.name} pushes {contact.second} up with it "
                                      f"({contact}): something rests on it")
        return Prediction(ok=False, reason="collision", segment=segment,
                          message=f"{segment}: {contact}")

    def _release(self, place: np.ndarray, lifted: np.ndarray) -> np.ndarray:
        """The release configuration as the cell's motion finds one: the cup down, else
        tilted, IK from home and from the lifted arm, and clear with the part on the cup (a
        wide lid can hit the arm's own links there)."""
        radial = place - np.asarray(self.template.base_pose.xyz)
        radial[2] = 0.0
        best, contact = math.inf, None
        where = f"{np.round(self.template.to_base(place), 3).tolist()} (base frame)"
        with self.checker.checking():
            for deg in TILTS:
                for seed in (None, lifted):
                    q, err = self.arm.ik(place, tilted_down(radial, deg), seed=seed)
                    best = min(best, err)
                    if err <= IK_TOL:
                        contact = self.checker.first_contact(q)
                        if contact is None:
                            return q
        if contact is not None:
            raise MotionFailed(f"release: every release pose found for {where} collides (the "
                               f"last: {contact})",
                               reason="collision")
        raise MotionFailed(f"release: the cup cannot reach the release point {where} (IK "
                           f"error {best * 100:.1f} cm)", reason="unreachable")

    def _transit(self, start: np.ndarray, goal: np.ndarray) -> Prediction | None:
        """A collision-free way with the part from above the product to the release."""
        with self.checker.checking():
            try:
                plan_joint_path(start, goal, self.arm.lower, self.arm.upper, self.checker.valid,
                                time_limit=PLAN_TIME_S)
            except MotionFailed as exc:
                where = [f"at the {name}: {contact}" for name, q in (("start", start),
                                                                     ("release", goal))
                         if (contact := self.checker.first_contact(q)) is not None]
                detail = f" ({'; '.join(where)})" if where else ""
                return Prediction(ok=False, reason="collision", segment="transit",
                                  message=f"transit: {exc}{detail}")
        return None

    def _over_tray(self, q_release: np.ndarray, held: BelievedSolid) -> Prediction:
        """Whether the held part hangs inside the tray's walls at the release."""
        with self.checker.checking():
            self.checker.first_contact(q_release)  # poses the arm and the held box
            centre = np.asarray(p.getBasePositionAndOrientation(
                self.cup.held, physicsClientId=self.cid)[0])
        off = np.abs(centre[:2] - self.deposit[:2])
        inside = self.template.tray_size / 2
        if (off > inside).any():
            return Prediction(ok=False, reason="off_deposit", segment="release",
                              message=f"release: {held.name} would fall "
                                      f"{(off.max() - inside) * 100:.1f} cm outside the tray "
                                      f"(its centre {np.round(centre[:2], 3).tolist()})")
        return Prediction(ok=True, message=f"{held.name} comes free, travels clear and "
                                           "falls into the tray")
