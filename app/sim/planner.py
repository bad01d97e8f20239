"""Joint-space motion planning: the straight line if it is clear, else OMPL (RRTConnect by default)
and path simplification."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from app.errors import BadInput, Halt, MotionFailed, SafetyStop

ou.setLogLevel(ou.LOG_ERROR)  # OMPL is chatty at INFO; failures are reported as MotionFailed

# Collision checks along an edge every this fraction of the space's extent: ~0.05 rad for a
# 7-joint arm, i.e. a few centimetres at the hand.
CHECK_RESOLUTION = 0.004


_seeded = False


def _seed_once(seed: int) -> None:
    """Seed OMPL's global RNG once per process; later seeds would not be honoured anyway."""
    global _seeded
    if not _seeded:
        ou.RNG.setSeed(seed)
        _seeded = True


def _termination(seconds: float, halt: Halt | None) -> ob.PlannerTerminationCondition:
    """Stop the search after `seconds`, or at once when a safety stop is set (the planner
    asks before every iteration, so a stop ends a search within milliseconds)."""
    timed = ob.timedPlannerTerminationCondition(seconds)
    if halt is None:
        return timed
    return ob.plannerOrTerminationCondition(timed, ob.PlannerTerminationCondition(halt.is_set))


@dataclass
class JointPath:
    """A planned path: waypoints in joint space and the planning figures."""

    waypoints: list[np.ndarray]
    planner: str
    planning_time_s: float

    @property
    def length_rad(self) -> float:
        """Sum of Euclidean joint-space distances between waypoints."""
        steps = np.diff(np.asarray(self.waypoints), axis=0)
        return float(np.linalg.norm(steps, axis=1).sum()) if len(steps) else 0.0


def planner_class(name: str) -> type:
    """The OMPL geometric planner class of that name; BadInput for an unknown one."""
    found = getattr(og, name, None)
    if not isinstance(found, type):
        raise BadInput(f"unknown OMPL planner {name!r} (try RRTConnect, RRT, PRM, KPIECE1)")
    return found


def plan_joint_path(start: np.ndarray, goal: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                    is_valid: Callable[[np.ndarray], bool], *, time_limit: float = 1.0,
                    seed: int = 0, planner: str = "RRTConnect",
                    halt: Halt | None = None) -> JointPath:
    """A collision-free path from start to goal; MotionFailed('no_path') when none in time,
    MotionFailed('safety_stop') as soon as `halt` is set during the search."""
    n = len(start)
    t0 = time.perf_counter()
    if not is_valid(np.asarray(goal, float)):
        raise MotionFailed("the goal configuration is in collision", reason="no_path")
    if not is_valid(np.asarray(start, float)):
        raise MotionFailed("the start configuration is in collision", reason="no_path")
    _seed_once(seed)
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, float(lower[i]))
        bounds.setHigh(i, float(upper[i]))
    space.setBounds(bounds)
    space.setup()
    setup = og.SimpleSetup(space)
    setup.setStateValidityChecker(lambda s: is_valid(np.array([s[i] for i in range(n)])))
    setup.getSpaceInformation().setStateValidityCheckingResolution(CHECK_RESOLUTION)
    setup.setPlanner(planner_class(planner)(setup.getSpaceInformation()))
    a, b = space.allocState(), space.allocState()
    for i in range(n):
        a[i], b[i] = float(start[i]), float(goal[i])
    setup.setStartAndGoalStates(a, b)
    # Most moves between the home pose and a pose above the product are clear in a straight
    # joint-space line; checking that line first costs a few dozen checks, a search hundreds.
    if setup.getSpaceInformation().checkMotion(a, b):
        return JointPath(waypoints=[np.asarray(start, float), np.asarray(goal, float)],
                         planner="direct", planning_time_s=time.perf_counter() - t0)
    remaining = max(0.01, time_limit - (time.perf_counter() - t0))
    solved = setup.solve(_termination(remaining, halt))
    if halt is not None and halt.is_set():
        raise SafetyStop("safety stop while planning")
    if not (solved and setup.haveExactSolutionPath()):
        raise MotionFailed(f"no collision-free path found in {time_limit:.2f} s", reason="no_path")
    # Shortcutting only: SimpleSetup.simplifySolution adds B-spline smoothing, which costs
    # hundreds of collision checks for no gain on a path that is then time-parameterised.
    path = setup.getSolutionPath()
    simplifier = og.PathSimplifier(setup.getSpaceInformation())
    simplifier.reduceVertices(path)
    simplifier.ropeShortcutPath(path)
    waypoints = [np.array([path.getState(k)[i] for i in range(n)])
                 for k in range(path.getStateCount())]
    return JointPath(waypoints=waypoints, planner=planner,
                     planning_time_s=time.perf_counter() - t0)
