"""Time parameterisation: limits respected, the path followed, the goal reached at rest."""

from __future__ import annotations

import numpy as np
import pytest

from app.sim.motion import sample_path, trapezoid_duration, trapezoid_position

DT = 1.0 / 240.0


@pytest.mark.parametrize("dist", [0.01, 0.5, 3.0])
def test_trapezoid_reaches_the_end_at_rest(dist: float) -> None:
    vmax, amax = 1.0, 4.0
    total = trapezoid_duration(dist, vmax, amax)
    s, v = trapezoid_position(total, dist, vmax, amax)
    assert s == pytest.approx(dist) and v == 0.0
    mid_s, mid_v = trapezoid_position(total / 2, dist, vmax, amax)
    assert mid_s == pytest.approx(dist / 2) and 0 < mid_v <= vmax


def test_sampled_path_respects_joint_limits_and_visits_waypoints() -> None:
    vmax = np.array([1.0, 0.5, 2.0])
    amax = np.array([5.0, 2.0, 10.0])
    wps = [np.zeros(3), np.array([1.0, 0.2, -0.5]), np.array([0.0, 1.0, 0.0])]
    samples = sample_path(wps, vmax, amax, DT)
    qs = np.array([q for q, _ in samples])
    qds = np.array([qd for _, qd in samples])
    assert np.allclose(qs[-1], wps[-1]) and np.allclose(qds[-1], 0.0)
    assert any(np.allclose(q, wps[1]) for q in qs)
    assert (np.abs(qds) <= vmax + 1e-9).all()
    acc = np.diff(np.vstack([np.zeros(3), qds]), axis=0) / DT
    assert (np.abs(acc) <= amax * 1.05 + 1e-6).all()
