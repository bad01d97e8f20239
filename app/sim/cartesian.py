"""Straight Cartesian moves of the cup tip, tool down: IK waypoints along the line, timed by a
trapezoidal profile, optionally stopping at the first contact."""

from __future__ import annotations

import math
import time

import numpy as np

from app.errors import MotionFailed
from app.sim.ik_goals import IkGoals
from app.sim.motion import trapezoid_duration, trapezoid_position
from app.sim.motion_clock import DT, STILL_CHECK_EVERY

CART_STEP = 0.01  # IK waypoint spacing along straight moves, metres
CART_SPEED, CART_ACC = 0.20, 1.0  # m/s, m/s^2 for straight tool moves


class CartesianMoves(IkGoals):
    """Straight moves of the tool point."""

    def cartesian(self, target: np.ndarray, name: str,
                  stop_on: list[int] | None = None) -> int | None:
        """Move the cup tip in a straight line, tool down; with stop_on, stop at first contact.

        Returns the body touched (None if the line was completed without contact).
        """
        t_plan, wall_start = time.perf_counter(), time.time()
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
        # The line is not collision-checked, so dynamics may be skipped only while the robot
        # is CLEAR_M from every body (the tip covers at most half that between two looks).
        others, still = self.everything_else(), False
        for k in range(1, steps + 1):
            s, _ = trapezoid_position(min(k * DT, total), dist, CART_SPEED, CART_ACC)
            x = (s / dist) * n if dist > 0 else n
            i = min(int(x), n - 1)
            q = qs[i] + (qs[i + 1] - qs[i]) * (x - i)
            if (k - 1) % STILL_CHECK_EVERY == 0:
                still = self.scene_still(others)
            self.tick(q, (q - prev) / DT, dynamics=not still, place=k % STILL_CHECK_EVERY == 0)
            length += float(np.linalg.norm(q - prev))
            prev = q
            if stop_on is not None and not still:  # clear of everything, the cup touches none
                touched = self.cup.touching(stop_on)
                if touched is not None:
                    break
        self.catch_up()
        self.arm.drive(prev)  # come to rest where the line stopped
        # The waypoints passed, and where the line stopped.
        self.add_segment(name, "cartesian", planning, length, n + 1, [*qs[:i + 1], prev], t0,
                         wall_start)
        return touched
