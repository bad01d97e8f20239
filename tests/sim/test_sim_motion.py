"""Time parameterisation and planning: limits respected, paths followed, goals reached at rest."""

from __future__ import annotations

import numpy as np
import pytest

from app.sim.motion import sample_path, trapezoid_duration, trapezoid_position
from app.sim.planner import plan_joint_path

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


def _wall(q: np.ndarray) -> bool:
    """A 2-D toy space: a wall at x in (-0.2, 0.2) below y = 0.8."""
    return not (abs(q[0]) < 0.2 and q[1] < 0.8)


def test_a_clear_straight_line_needs_no_search() -> None:
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    path = plan_joint_path(np.array([-0.5, -0.5]), np.array([0.5, 0.9]), lo, hi,
                           lambda q: True)
    assert path.planner == "direct" and len(path.waypoints) == 2


def test_a_blocked_straight_line_falls_back_to_the_planner() -> None:
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    start, goal = np.array([-0.5, 0.0]), np.array([0.5, 0.0])
    path = plan_joint_path(start, goal, lo, hi, _wall, time_limit=2.0)
    assert path.planner == "RRTConnect"
    assert np.allclose(path.waypoints[0], start) and np.allclose(path.waypoints[-1], goal)
    for a, b in zip(path.waypoints, path.waypoints[1:], strict=False):
        for t in np.linspace(0.0, 1.0, 200):
            assert _wall(a + t * (b - a))  # every edge stays clear of the wall


def test_an_unknown_planner_fails_when_the_cell_is_built():
    from app.errors import BadInput
    from app.sim.cell import SimCell
    from app.sim.products import SB
    from app.sim.robot import load_template

    with pytest.raises(BadInput, match="unknown OMPL planner 'Nope'"):
        SimCell(SB, load_template("panda"), planner="Nope")


def test_a_free_move_in_a_still_cell_steps_no_physics_and_a_pick_still_does(monkeypatch):
    """Planned moves while every part rests skip the dynamics (the path is collision-checked);
    the descent, the grip, the lift and the release step physics as before."""
    import pybullet as p

    from app.pipeline.schemas import Action
    from app.sim import motion_clock
    from app.sim.cell import SimCell
    from app.sim.products import PRODUCTS
    from app.sim.robot import load_template

    steps = []
    real = p.stepSimulation
    monkeypatch.setattr(motion_clock.p, "stepSimulation",
                        lambda **kw: (steps.append(1), real(**kw))[1])
    with SimCell(PRODUCTS["SB"], load_template("panda"), {}) as cell:
        motion = cell.motion
        for _ in range(480):  # two simulated seconds: whatever the build left moving settles
            motion.tick(motion.arm.q())
        steps.clear()
        t0 = motion.time
        motion.move_joint(motion.arm.home + 0.3, "approach")
        assert steps == [] and motion.time > t0  # the clock ran, physics did not
        motion.move_joint(motion.arm.home, "retreat")
        lid = cell.scene.parts["lid"]
        pos, _ = p.getBasePositionAndOrientation(lid, physicsClientId=cell.cid)
        base = cell.template.to_base(pos)
        result = cell.execute(Action(type="pick_and_place", object_id="lid",
                                     move_from=(base[0], base[1], base[2] + 0.0075 + 0.05),
                                     move_to=cell.describe().deposit, description="lid"))
        assert result.ok, result.message
        assert len(steps) > 100  # the descent, the lift and the release


def test_a_descent_starts_from_a_posture_that_can_make_it(monkeypatch):
    """IK may reach the point above a part with the elbow where a joint limit ends the straight
    way down (some of the Panda's postures 0.6 m out do): another posture is found before the
    arm moves, and a posture that can make it is kept as it is."""
    from app.sim.arm import DOWN
    from app.sim.cell import SimCell
    from app.sim.ik_goals import IK_TOL, follow_line, random_postures
    from app.sim.products import PRODUCTS
    from app.sim.robot import load_template

    with SimCell(PRODUCTS["SB"], load_template("panda"), {}) as cell:
        motion, arm = cell.motion, cell.arm
        above = np.asarray(cell.template.base_pose.xyz) + [0.6, 0.0, 0.42]
        deep = above - [0.0, 0.0, 0.18]
        postures = [q for q, err in (arm.ik(above, DOWN, seed=s)
                                     for s in random_postures(arm, 40)) if err <= IK_TOL]
        stuck = [q for q in postures if follow_line(arm, q, above, deep, DOWN) is None]
        able = [q for q in postures if follow_line(arm, q, above, deep, DOWN) is not None]
        assert stuck and able  # both kinds exist at this point
        monkeypatch.setattr(type(motion), "clear_ik", lambda self, target: stuck[0])
        chosen = motion.descent_ik(above, deep)
        assert not np.allclose(chosen, stuck[0])
        assert follow_line(arm, chosen, above, deep, DOWN) is not None
        with arm.probing():
            arm.set(chosen)
            assert np.linalg.norm(arm.tool_point() - above) <= IK_TOL
        monkeypatch.setattr(type(motion), "clear_ik", lambda self, target: able[0])
        assert np.array_equal(motion.descent_ik(above, deep), able[0])
