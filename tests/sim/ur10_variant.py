"""A UR10 variant for tests of what a template may leave to the URDF: robot_templates/'s UR10
URDF with links and joints of the test's own added, in a robot library of its own."""

from __future__ import annotations

from pathlib import Path

from app.sim.robot import RobotLibrary, RobotTemplate

ROOT = Path(__file__).resolve().parents[2]


def ur10_variant(folder: Path, name: str, template: str, *, head: str = "",
                 tail: str = "") -> RobotTemplate:
    """The template `template` (YAML) of robot `name`, whose URDF <name>.urdf is the UR10's with
    `head` written first in it and `tail` last."""
    (folder / "urdf").mkdir()
    ur10 = (ROOT / "robot_templates" / "urdf" / "ur10.urdf").read_text()
    (folder / "urdf" / f"{name}.urdf").write_text(
        ur10.replace('<robot name="ur10">', f'<robot name="{name}">' + head)
        .replace("</robot>", tail + "</robot>"))
    (folder / f"{name}.yaml").write_text(template)
    return RobotLibrary(robot_dir=folder).load(name)
