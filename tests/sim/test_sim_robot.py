"""Robot templates as data: loading, validation, frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as p
import pytest

from app.errors import BadInput, NotFound
from app.sim.light_urdf import light_urdf
from app.sim.robot import BUILT_IN, Pose, load_template, parse_template


def test_panda_template_loads_with_its_urdf() -> None:
    t = load_template("panda")
    assert t.name == "panda" and len(t.arm_joints) == len(t.home) == 7
    assert Path(t.urdf_path()).is_file()
    assert t.marker_to_base == (-0.4, -0.8, 0.05)
    assert "panda" in [x.name for x in BUILT_IN.templates()]
    assert load_template(Path(__file__).parents[2] / "robot_templates" / "panda.yaml") == t


def test_base_frame_round_trip() -> None:
    t = load_template("panda").model_copy(
        update={"base_pose": Pose(xyz=(0.1, 0.2, 0.0), rpy=(0.0, 0.0, np.pi / 2))})
    point = np.array([0.3, -0.4, 0.5])
    assert np.allclose(t.to_base(t.to_world(point)), point)
    assert np.allclose(t.to_world((1.0, 0.0, 0.0)), (0.1, 1.2, 0.0))


def test_bad_templates_are_rejected() -> None:
    text = (Path(__file__).parents[2] / "robot_templates" / "panda.yaml").read_text()
    with pytest.raises(BadInput, match="home"):
        parse_template(text.replace("home: [0.0, -0.785,", "home: ["))
    with pytest.raises(BadInput):
        parse_template("name: [unclosed")
    with pytest.raises(NotFound):
        load_template("no_such_robot")


def test_the_light_urdf_draws_collision_shapes_with_the_same_kinematics() -> None:
    """Panda's cameras see its collision meshes; links and joints are those of the original."""
    original = load_template("panda").urdf_path()
    cid = p.connect(p.DIRECT)
    try:
        full = p.loadURDF(original, useFixedBase=True, physicsClientId=cid)
        light = p.loadURDF(light_urdf(original), useFixedBase=True, physicsClientId=cid)
        n = p.getNumJoints(full, physicsClientId=cid)
        assert p.getNumJoints(light, physicsClientId=cid) == n
        for j in range(n):
            p.resetJointState(full, j, 0.3, physicsClientId=cid)
            p.resetJointState(light, j, 0.3, physicsClientId=cid)
        for link in range(n):
            a = p.getLinkState(full, link, computeForwardKinematics=True, physicsClientId=cid)
            b = p.getLinkState(light, link, computeForwardKinematics=True, physicsClientId=cid)
            assert np.allclose(a[4], b[4], atol=1e-9)
        meshes = {v[4].decode() for v in p.getVisualShapeData(light, physicsClientId=cid)
                  if v[2] == p.GEOM_MESH}
        assert meshes and all("/collision/" in m and Path(m).is_file() for m in meshes)
        assert any("/visual/" in v[4].decode()
                   for v in p.getVisualShapeData(full, physicsClientId=cid))
    finally:
        p.disconnect(physicsClientId=cid)
