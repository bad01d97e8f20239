"""Time parameterisation: rest-to-rest trapezoidal velocity profiles along joint-space waypoints,
and the waypoints as a segment records them."""

from __future__ import annotations

import math

import numpy as np


def trapezoid_duration(dist: float, vmax: float, amax: float) -> float:
    """Shortest rest-to-rest time over dist with speed and acceleration limits."""
    if dist <= 0.0:
        return 0.0
    if dist <= vmax * vmax / amax:  # never reaches vmax: a triangle
        return 2.0 * math.sqrt(dist / amax)
    return dist / vmax + vmax / amax


def trapezoid_position(t: float, dist: float, vmax: float, amax: float) -> tuple[float, float]:
    """Distance travelled and speed at time t of the shortest rest-to-rest profile."""
    total = trapezoid_duration(dist, vmax, amax)
    if dist <= 0.0 or t >= total:
        return dist, 0.0
    v_peak = min(vmax, math.sqrt(dist * amax))
    t_acc = v_peak / amax
    if t < t_acc:
        return 0.5 * amax * t * t, amax * t
    if t > total - t_acc:
        rem = total - t
        return dist - 0.5 * amax * rem * rem, amax * rem
    return 0.5 * amax * t_acc * t_acc + v_peak * (t - t_acc), v_peak


def segment_limits(q0: np.ndarray, q1: np.ndarray, vmax: np.ndarray,
                   amax: np.ndarray) -> tuple[float, float]:
    """Limits on the path parameter s in [0, 1] so that every joint respects its own limits."""
    dq = np.abs(q1 - q0)
    moving = dq > 1e-12
    if not moving.any():
        return math.inf, math.inf
    return float(np.min(vmax[moving] / dq[moving])), float(np.min(amax[moving] / dq[moving]))


def sample_path(waypoints: list[np.ndarray], vmax: np.ndarray, amax: np.ndarray,
                dt: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Joint positions and velocities every dt along the path, stopping at each waypoint.

    Every joint follows the same normalised profile on a segment, so the motion stays on the
    straight joint-space line that the planner checked for collisions.
    """
    samples: list[tuple[np.ndarray, np.ndarray]] = []
    for q0, q1 in zip(waypoints, waypoints[1:], strict=False):
        vs, as_ = segment_limits(q0, q1, vmax, amax)
        if math.isinf(vs):
            continue
        total = trapezoid_duration(1.0, vs, as_)
        steps = max(1, math.ceil(total / dt))
        for k in range(1, steps + 1):
            s, sd = trapezoid_position(min(k * dt, total), 1.0, vs, as_)
            samples.append((q0 + s * (q1 - q0), sd * (q1 - q0)))
    return samples



def rounded_waypoints(qs: list[np.ndarray]) -> list[list[float]]:
    """Joint waypoints as JSON-able lists (0.1 mrad is far below any tolerance here)."""
    return [[round(float(v), 4) for v in q] for q in qs]
