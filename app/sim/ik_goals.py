"""Joint goals of a cell's motion from IK: a point with the tool down, and the release
configuration at the deposit (straight down if it can be, else tilted), clear of the scene."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pybullet as p

from app.errors import MotionFailed
from app.sim.arm import DOWN
from app.sim.motion_clock import MotionClock

IK_TOL = 0.01  # metres: worse than this is unreachable
TILTS = (0.0, 20.0, 40.0, 60.0)  # degrees from vertical allowed at the release point
CLEAR_STARTS = 8  # random postures IK starts from when its first goal is not clear or not reached
DESCENT_STEP = 0.02  # m between the points that test a straight descent before the arm moves
# Random postures tried for a descent that the first goal's cannot make: IK from a random
# posture converges for about one in five (measured on a 7-joint arm on a torso), so enough
# that all failing is rare; tried only where the descent would fail.
DESCENT_STARTS = 32


def tilted_down(radial: np.ndarray, deg: float) -> tuple[float, ...]:
    """The DOWN orientation tipped by deg towards the horizontal direction radial."""
    if deg == 0.0 or np.linalg.norm(radial) < 1e-9:
        return DOWN
    axis = np.cross([0.0, 0.0, -1.0], radial / np.linalg.norm(radial))
    tip = p.getQuaternionFromAxisAngle(axis.tolist(), math.radians(deg))
    return p.multiplyTransforms((0, 0, 0), tip, (0, 0, 0), DOWN)[1]


def follow_line(arm: Any, q0: np.ndarray, start: np.ndarray, end: np.ndarray,
                orn: tuple[float, ...]) -> np.ndarray | None:
    """The joints at `end` when IK follows the straight line from `start` (where q0 puts the
    tool) with the tool at `orn`, each point seeded from the last as a straight move solves
    it; None where it leaves the arm's reach."""
    n = max(1, math.ceil(float(np.linalg.norm(end - start)) / DESCENT_STEP))
    q = q0
    for k in range(1, n + 1):
        q, err = arm.ik(start + (end - start) * k / n, orn, seed=q, nullspace=False)
        if err > IK_TOL:
            return None
    return q


def descent_posture(arm: Any, first: np.ndarray, above: np.ndarray, deep: np.ndarray,
                    orn: tuple[float, ...], starts: Iterator[np.ndarray],
                    clear: Callable[[np.ndarray], bool]) -> np.ndarray:
    """A posture with the tool at `above` from which the straight descent reaches `deep`:
    `first` when it does; else one IK finds from `starts`, at `above` or at `deep` and then
    followed up the line, that is `clear`; `first` when none does. A 7-joint arm may reach
    `above` with its elbow where a joint limit ends the way down."""
    if follow_line(arm, first, above, deep, orn) is not None:
        return first
    for start in starts:
        q, err = arm.ik(above, orn, seed=start)
        if err <= IK_TOL and clear(q) and follow_line(arm, q, above, deep, orn) is not None:
            return q
        q, err = arm.ik(deep, orn, seed=start)
        if err <= IK_TOL and (up := follow_line(arm, q, deep, above, orn)) is not None:
            if clear(up) and follow_line(arm, up, above, deep, orn) is not None:
                return up
    return first


def random_postures(arm: Any, count: int) -> np.ndarray:
    """`count` random postures within the arm's joint limits, the same on every run."""
    return np.random.default_rng(0).uniform(arm.lower, arm.upper, (count, len(arm.joints)))


class IkGoals(MotionClock):
    """The obstacles a move must clear and the joint goals IK finds for it."""

    release_tilt_deg: float
    # How the tool points in the straight and IK moves: down, or down turned about z so that
    # the jaws close along a grasp's line (app.sim.grasping sets it for a jaw pick).
    tool_orn: tuple[float, ...] = DOWN

    def _obstacles(self, *exclude: int | None) -> list[int]:
        skip = {b for b in exclude if b is not None} | {self.cup.held, self.scene.table}
        bodies = self.scene.fixtures + list(self.scene.parts.values())
        return [b for b in bodies if b not in skip]

    def _ik(self, target: np.ndarray, seed: np.ndarray | None = None, *,
            nullspace: bool = True) -> np.ndarray:
        self.check_halt()
        self.phase("ik")
        q, err = self.arm.ik(target, self.tool_orn, seed=seed, nullspace=nullspace)
        if err > IK_TOL and seed is None and not self.arm.beyond_span(target):
            # From home and facing the point IK may settle off it (a 7-joint arm on a torso):
            # again from seeded random postures, the closest answer kept.
            for start in self._random_starts():
                other, other_err = self.arm.ik(target, self.tool_orn, seed=start,
                                               nullspace=nullspace)
                if other_err < err:
                    q, err = other, other_err
                if err <= IK_TOL:
                    break
        if err > IK_TOL:
            raise MotionFailed(f"cannot reach {np.round(target, 3).tolist()} in the world frame "
                               f"(base frame {np.round(self.template.to_base(target), 3).tolist()}"
                               f"; IK error {err * 100:.1f} cm)", reason="unreachable")
        return q

    def clear_ik(self, target: np.ndarray) -> np.ndarray:
        """A joint goal with the tool at `target` (as `_ik`), clear of the scene and of the arm:
        when IK's first answer is not (an elbow folded into a torso beside the arm), IK again
        from seeded random postures; the first answer when none is clear."""
        q = self._ik(target)
        self.checker.obstacles = self._obstacles()
        if self.checker.clear_at(q):
            return q
        arm = self.arm
        for start in self._random_starts():
            other, err = arm.ik(target, self.tool_orn, seed=start)
            if err <= IK_TOL and self.checker.clear_at(other):
                return other
        return q

    def descent_ik(self, above: np.ndarray, deep: np.ndarray) -> np.ndarray:
        """A clear joint goal at `above` (as `clear_ik`) from which the straight descent
        reaches `deep` where one is found (`descent_posture`)."""
        q = self.clear_ik(above)
        self.checker.obstacles = self._obstacles()
        return descent_posture(self.arm, q, above, deep, self.tool_orn,
                               self._random_starts(DESCENT_STARTS), self.checker.clear_at)

    def _random_starts(self, count: int = CLEAR_STARTS) -> Iterator[np.ndarray]:
        """`count` seeded random postures within the joint limits, the halt checked."""
        for start in random_postures(self.arm, count):
            self.check_halt()
            yield start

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
        where = f"{np.round(place, 3).tolist()} (world frame)"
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
