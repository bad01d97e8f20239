"""Robot templates: a robot is data (a YAML file in robot_templates/), never a code branch."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

import numpy as np
import pybullet_data
import yaml
from pydantic import BaseModel, Field, ValidationError, model_validator

from app.errors import BadInput, NotFound

TEMPLATES_DIR = Path(__file__).resolve().parents[2] / "robot_templates"
NAME_PATTERN = r"^[a-z][a-z0-9_]{0,39}$"  # a template name is also its file name


def robot_dirs() -> list[Path]:
    """Where templates live: the upload directory (setting robot_dir), then robot_templates/."""
    from app.config import get_settings

    upload = get_settings().robot_dir
    dirs = [Path(upload).resolve()] if upload else []
    return dirs + [TEMPLATES_DIR] if TEMPLATES_DIR not in dirs else dirs


def upload_dir() -> Path:
    """Where POST /api/robots stores templates and their URDFs (robot_templates/ by default)."""
    return robot_dirs()[0]


class Pose(BaseModel):
    """A pose as translation (metres) and roll-pitch-yaw (radians, fixed axes x, y, z)."""

    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def rotation(self) -> np.ndarray:
        """The 3x3 rotation matrix R = Rz(yaw) Ry(pitch) Rx(roll), as pybullet uses."""
        r, p, y = self.rpy
        cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                                  math.cos(y), math.sin(y))
        return np.array([
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ])


class RobotTemplate(BaseModel):
    """One robot: its URDF, where it stands, its arm joints, tool and limits, and its card."""

    name: str = Field(pattern=NAME_PATTERN)
    urdf: str  # relative to <robot dir>/urdf/ or pybullet_data, or absolute
    base_pose: Pose = Field(default_factory=Pose)  # base frame in the world (table-top) frame
    arm_joints: list[int]
    fixed_joints: dict[int, float] = Field(default_factory=dict)
    # Passive joints driven by a linkage: joint -> {arm joint: coefficient}, q = sum(c * q_arm).
    # The uArm's parallel linkage keeps its head level: wrist_pitch = -(shoulder + elbow).
    coupled_joints: dict[int, dict[int, float]] = Field(default_factory=dict)
    tool_link: int
    tool_offset: float  # vacuum cup length along the tool link's z axis
    marker_to_base: tuple[float, float, float]
    home: list[float]
    max_velocity: list[float]  # rad/s per arm joint
    max_acceleration: list[float]  # rad/s^2 per arm joint
    speed_scale: float = Field(1.0, gt=0.0, le=1.0)
    primitives: list[str]
    reach: float = Field(gt=0.0)
    card: str
    # A robot too small for the standard cell brings its own: the deposit in its base frame
    # (default: the world deposit (0, 0.7, 0.5)), the tray's inner size and where the product
    # frame stands in the world (default (0, -0.5, 0)); placements offset it as usual.
    deposit: tuple[float, float, float] | None = None
    tray_size: float = Field(0.40, gt=0.0)
    product_origin: tuple[float, float, float] | None = None
    # What the simulated cameras see of the robot: its visual meshes, or its collision shapes
    # (same silhouette, far fewer triangles: each frame renders faster).
    sim_visuals: Literal["visual", "collision"] = "visual"

    @model_validator(mode="after")
    def _per_joint_lists(self) -> RobotTemplate:
        n = len(self.arm_joints)
        for field in ("home", "max_velocity", "max_acceleration"):
            if len(getattr(self, field)) != n:
                raise ValueError(f"{field} needs {n} values, one per arm joint")
        if any(v <= 0 for v in self.max_velocity + self.max_acceleration):
            raise ValueError("velocity and acceleration limits must be positive")
        for joint, terms in self.coupled_joints.items():
            if joint in self.arm_joints or not set(terms) <= set(self.arm_joints):
                raise ValueError(f"coupled joint {joint} must be driven by arm joints only")
        return self

    def urdf_path(self) -> str:
        """The URDF file: absolute, else robot_templates/urdf/, else pybullet_data."""
        candidates = [Path(self.urdf), *(d / "urdf" / self.urdf for d in robot_dirs()),
                      Path(pybullet_data.getDataPath()) / self.urdf]
        for path in candidates:
            if path.is_file():
                return str(path)
        raise NotFound(f"URDF {self.urdf!r} of robot {self.name!r} not found")

    def to_world(self, p_base: tuple[float, float, float] | np.ndarray) -> np.ndarray:
        """A point in the robot base frame expressed in the world frame."""
        rot, origin = self.base_pose.rotation(), np.asarray(self.base_pose.xyz)
        return rot @ np.asarray(p_base, float) + origin

    def to_base(self, p_world: tuple[float, float, float] | np.ndarray) -> np.ndarray:
        """A point in the world frame expressed in the robot base frame."""
        diff = np.asarray(p_world, float) - np.asarray(self.base_pose.xyz)
        return self.base_pose.rotation().T @ diff


def parse_template(text: str) -> RobotTemplate:
    """Validate a template's YAML text; BadInput says what is wrong."""
    try:
        data = yaml.safe_load(text)
        return RobotTemplate.model_validate(data)
    except yaml.YAMLError as exc:
        raise BadInput(f"robot template is not valid YAML: {exc}") from exc
    except ValidationError as exc:
        raise BadInput(f"robot template is invalid: {exc}") from exc


def load_template(name_or_path: str | Path) -> RobotTemplate:
    """A template by name (<robot dir>/<name>.yaml, uploads first) or by path to a YAML file."""
    path = Path(name_or_path)
    if path.suffix not in (".yaml", ".yml"):
        found = [d / f"{name_or_path}.yaml" for d in robot_dirs()
                 if (d / f"{name_or_path}.yaml").is_file()]
        path = found[0] if found else TEMPLATES_DIR / f"{name_or_path}.yaml"
    if not path.is_file():
        raise NotFound(f"robot template {str(name_or_path)!r} not found")
    return parse_template(path.read_text())


def list_templates() -> list[RobotTemplate]:
    """Every template in the robot directories, sorted by name; _*.yaml are not robots."""
    paths: dict[str, Path] = {}
    for d in reversed(robot_dirs()):  # uploads last, so that they win
        paths.update({p.stem: p for p in d.glob("*.yaml") if not p.name.startswith("_")})
    return sorted((load_template(p) for p in paths.values()), key=lambda t: t.name)
