"""Robot templates as data: loading, validation, frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from app.errors import BadInput, NotFound
from app.sim.robot import Pose, list_templates, load_template, parse_template


def test_panda_template_loads_with_its_urdf() -> None:
    t = load_template("panda")
    assert t.name == "panda" and len(t.arm_joints) == len(t.home) == 7
    assert Path(t.urdf_path()).is_file()
    assert t.marker_to_base == (-0.4, -0.8, 0.05)
    assert "panda" in [x.name for x in list_templates()]
    assert load_template(Path(__file__).parents[2] / "robot_templates" / "panda.yaml") == t


def test_base_frame_round_trip() -> None:
    t = load_template("panda").model_copy(
        update={"base_pose": Pose(xyz=(0.1, 0.2, 0.0), rpy=(0.0, 0.0, np.pi / 2))})
    p = np.array([0.3, -0.4, 0.5])
    assert np.allclose(t.to_base(t.to_world(p)), p)
    assert np.allclose(t.to_world((1.0, 0.0, 0.0)), (0.1, 1.2, 0.0))


def test_bad_templates_are_rejected() -> None:
    text = (Path(__file__).parents[2] / "robot_templates" / "panda.yaml").read_text()
    with pytest.raises(BadInput, match="home"):
        parse_template(text.replace("home: [0.0, -0.785,", "home: ["))
    with pytest.raises(BadInput):
        parse_template("name: [unclosed")
    with pytest.raises(NotFound):
        load_template("no_such_robot")
