"""Robot templates: a robot is data (a YAML file in robot_templates/), never a code branch."""

from __future__ import annotations

import logging
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Literal

import numpy as np
import pybullet_data
import yaml
from pydantic import (
    BaseModel,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)

from app.errors import BadInput, NotFound
from app.paths import TEMPLATES_DIR
from app.sim.robot_fields import (
    SMALL_ENVELOPE,
    STANDARD_ENVELOPE,
    Envelope,
    JointRef,
    Pose,
    ToolFrame,
    joint_ref,
)
from app.sim.robot_tools import ToolKind, Tools, check_fingers

NAME_PATTERN = r"^[a-z][a-z0-9_]{0,39}$"  # a template name is also its file name
DEFAULT_CUP_LENGTH = 0.05  # m: a vacuum cup's length when the template gives none
DEFAULT_PRIMITIVES = ("pick_and_place", "drag")  # what a template that lists none can do
log = logging.getLogger(__name__)

# Templates kept outside the robot directories: the uploads in the store, which a worker on
# any host reads (app/store/robots.py). A function giving, per name (all of them, or only the
# one asked for), the template's fields and the local path of its URDF (None: the template
# names a URDF of the library). The jobs layer makes one (app/jobs/intake.py); this package
# never imports the store.
TemplateSource = Callable[[str | None], dict[str, tuple[dict, str | None]]]


@dataclass(frozen=True)
class RobotLibrary:
    """Where robot templates come from: the uploads (`source`), a folder of template files
    (the setting robot_dir) and robot_templates/, in that order of precedence. Whoever holds
    the settings and the store makes one and passes it on; nothing here is process-wide."""

    robot_dir: Path | None = None
    source: TemplateSource | None = None

    def dirs(self) -> list[Path]:
        """Where template files live: the robot directory, then robot_templates/."""
        dirs = [self.robot_dir.resolve()] if self.robot_dir is not None else []
        return dirs + [TEMPLATES_DIR] if TEMPLATES_DIR not in dirs else dirs

    def roots(self) -> list[Path]:
        """Where a relative `urdf` is looked up: each robot directory's urdf/, then
        pybullet_data."""
        return [*(d / "urdf" for d in self.dirs()), Path(pybullet_data.getDataPath())]

    def urdf(self, name: str) -> Path | None:
        """The library file a relative `urdf` names (`library_urdf`), or None."""
        return library_urdf(name, self.roots())

    def stored(self, only: str | None = None) -> dict[str, RobotTemplate]:
        """The uploaded templates (or only the one called `only`), by name; an invalid one is
        left out, logged."""
        if self.source is None:
            return {}
        out = {}
        for name, (data, urdf_file) in self.source(only).items():
            try:
                template = RobotTemplate.model_validate(data)
            except ValidationError as exc:
                log.warning("stored robot template %r is invalid: %s", name, exc)
                continue
            template._urdf_file, template._roots = urdf_file, self.roots()
            out[name] = template
        return out

    def load(self, name_or_path: str | Path) -> RobotTemplate:
        """A template by name (uploads first, then <robot dir>/<name>.yaml) or by path to a
        YAML file; NotFound names the robot, not where it was looked for."""
        path = Path(name_or_path)
        if path.suffix not in (".yaml", ".yml"):
            # One row, not every upload: a job loads its robot this way.
            stored = self.stored(str(name_or_path)).get(str(name_or_path))
            if stored is not None:
                return stored
            found = [d / f"{name_or_path}.yaml" for d in self.dirs()
                     if (d / f"{name_or_path}.yaml").is_file()]
            path = found[0] if found else TEMPLATES_DIR / f"{name_or_path}.yaml"
        if not path.is_file():
            raise NotFound(f"robot template {path.stem!r} not found")
        template = parse_template(path.read_text())
        template._roots = self.roots()
        return template

    def templates(self) -> list[RobotTemplate]:
        """Every template, sorted by name; _*.yaml are not robots, uploads win over files."""
        paths: dict[str, Path] = {}
        for d in reversed(self.dirs()):  # the robot directory last, so that it wins
            paths.update({p.stem: p for p in d.glob("*.yaml") if not p.name.startswith("_")})
        found = {name: self.load(p) for name, p in paths.items()}
        found.update(self.stored())
        return sorted(found.values(), key=lambda t: t.name)

    def require_urdf(self, template: RobotTemplate) -> None:
        """Refuse an uploaded template (sent without its URDF) whose urdf is not here."""
        if self.urdf(template.urdf) is None:
            raise BadInput(NOT_IN_LIBRARY.format(name=template.urdf))


def built_in_roots() -> list[Path]:
    """The library of robot_templates/ alone: its urdf/, then pybullet_data."""
    return [TEMPLATES_DIR / "urdf", Path(pybullet_data.getDataPath())]


def library_urdf(name: str, roots: list[Path]) -> Path | None:
    """The file under one of `roots` that a relative `urdf` names, or None: absolute,
    climbing out with '..', resolving outside the library (a symlink) or missing all look
    the same."""
    rel = PurePosixPath(name)
    if not name or "\\" in name or "\0" in name or rel.is_absolute() or ".." in rel.parts:
        return None
    for root in roots:
        try:
            base = root.resolve()
            path = (base / rel).resolve()
            if path.is_relative_to(base) and path.is_file():
                return path
        except OSError:  # e.g. a name too long for the file system
            continue
    return None


# One answer whether the named file exists elsewhere on the server or not at all, so an
# upload cannot probe the server's files.
NOT_IN_LIBRARY = ("urdf {name!r} is not a URDF of the robot library: upload the URDF with the "
                  "template, or name one relative to robot_templates/urdf/ or pybullet_data "
                  "(e.g. kuka_iiwa/model.urdf)")
# A file an uploaded URDF refers to (a mesh): quoted filename="..." attributes.
FILENAME_ATTR = re.compile(rb"""filename\s*=\s*(["'])(.*?)\1""", re.DOTALL)


def check_uploaded_urdf(data: bytes) -> None:
    """Refuse an uploaded URDF that refers to files by absolute path, URL or '..': whatever
    such a file is on the server, the upload is refused alike."""
    for match in FILENAME_ATTR.finditer(data):
        ref = match.group(2).decode("utf-8", "replace").strip()
        rel = PurePosixPath(ref)
        if (not ref or "://" in ref or "\\" in ref or rel.is_absolute()
                or ".." in rel.parts):
            raise BadInput(f"the URDF refers to {ref!r}: an uploaded URDF may only refer to "
                           "files by a relative path without '..'")


class RobotTemplate(BaseModel):
    """One robot: its URDF, where it stands, its arm joints, tool and limits, and its card.

    Joints and links are named as the URDF names them (pybullet indices are still read). What
    a template leaves out is derived when it is resolved (app.sim.robot_urdf.resolve): the
    velocity and effort limits from the URDF, a default acceleration, marker_to_base from the
    base pose and the cell, and a suggested home; the resolved template has indices only."""

    name: str = Field(pattern=NAME_PATTERN)
    urdf: str  # relative to <robot dir>/urdf/ or pybullet_data, or absolute
    base_pose: Pose = Field(default_factory=Pose)  # base frame in the world (table-top) frame
    # Default: the movable joints from the base to the tool's mount link, less the fixed and
    # coupled ones (app.sim.robot_defaults).
    arm_joints: list[JointRef] | None = None
    fixed_joints: dict[JointRef, float] = Field(default_factory=dict)
    # Passive joints driven by a linkage: joint -> {arm joint: coefficient}, q = sum(c * q_arm).
    # The uArm's parallel linkage keeps its head level: wrist_pitch = -(shoulder + elbow).
    coupled_joints: dict[JointRef, dict[JointRef, float]] = Field(default_factory=dict)
    tool_link: JointRef | None = None  # the link the cup is bolted to (or tool.mount)
    tool_offset: float | None = None  # vacuum cup length along the tool link's z axis
    tool: ToolFrame | None = None  # the cup's frame on a mount link, and links dropped
    # The end effector (app.sim.robot_tools): None is the cup alone, as before tools existed.
    tools: Tools | None = None
    # The package's SRDF (a path in the uploaded archive, read at upload): its
    # disable_collisions pairs become allowed_contacts (app.sim.srdf).
    srdf: str | None = None
    allowed_contacts: list[tuple[str, str]] = Field(default_factory=list)  # link names
    marker_to_base: tuple[float, float, float] | None = None  # default: from base_pose
    home: list[float] | None = None  # default: the suggested home
    max_velocity: list[float] | None = None  # rad/s per arm joint; default: the URDF's
    max_acceleration: list[float] | None = None  # rad/s^2 per arm joint; default: see below
    max_effort: list[float] | None = None  # N m (or N) per arm joint; default: the URDF's
    speed_scale: float = Field(1.0, gt=0.0, le=1.0)
    primitives: list[str] = Field(default_factory=lambda: list(DEFAULT_PRIMITIVES))
    reach: float | None = Field(None, gt=0.0)  # default: how far the URDF's cup tip gets
    card: str | None = None  # default: a card written from what the template resolves to
    # A robot too small for the standard cell brings its own: the deposit in its base frame
    # (default: the world deposit (0, 0.7, 0.5)), the tray's inner size and where the product
    # frame stands in the world (default (0, -0.5, 0)); placements offset it as usual.
    # "suggested": the dry run's suggestion (app.sim.cell_suggestions.suggest_deposit), derived in
    # the cell of every process alike.
    deposit: tuple[float, float, float] | Literal["suggested"] | None = None
    tray_size: float = Field(0.40, gt=0.0)
    # "suggested": derived like the deposit (app.sim.cell_origin), for an arm whose tool-down
    # workspace does not hold the standard cell's product.
    product_origin: tuple[float, float, float] | Literal["suggested"] | None = None
    # The placements and products the robot will be offered: the dry run picks every product
    # at every corner of the envelope, and a job outside them is refused (422) for a robot
    # that proved them. Default: the standard grid (or a small box in a cell of its own), and
    # SB and FB (the DEVICE in a cell of its own).
    envelope: Envelope | None = None
    products: list[str] | None = None
    # Fields the dry run may set to its own verified advice and run again (app/sim/
    # validate_adjust.py): the base pose (moved, raised or turned; a hand-given marker offset
    # follows), the envelope (lowered or narrowed), the product origin (a cell of its own),
    # the deposit (suggested, when the one given is out of reach).
    adjust: list[Literal["base_pose", "envelope", "product_origin", "deposit"]] = Field(
        default_factory=list)
    # What the simulated cameras see of the robot: its visual meshes, or its collision shapes
    # (same silhouette, far fewer triangles: each frame renders faster).
    sim_visuals: Literal["visual", "collision"] = "visual"
    # Where this process keeps the URDF of a template uploaded to the store (not shown: the
    # public `urdf` stays the name it was stored under).
    _urdf_file: str | None = PrivateAttr(default=None)
    # The library it was loaded from, where a relative `urdf` is found (None: built in only).
    _roots: list[Path] | None = PrivateAttr(default=None)
    # Set on a resolved template (app.sim.robot_urdf.resolve): indices only, nothing left out;
    # `_derived` says where each value came from.
    _resolved: bool = PrivateAttr(default=False)
    _derived: dict | None = PrivateAttr(default=None)

    @field_validator("arm_joints", mode="before")
    @classmethod
    def _joint_list(cls, value: object) -> object:
        return [joint_ref(v) for v in value] if isinstance(value, list) else value

    @field_validator("fixed_joints", mode="before")
    @classmethod
    def _joint_map(cls, value: object) -> object:
        return {joint_ref(k): v for k, v in value.items()} if isinstance(value, dict) else value

    @field_validator("coupled_joints", mode="before")
    @classmethod
    def _coupling_map(cls, value: object) -> object:
        if not isinstance(value, dict):
            return value
        return {joint_ref(k): ({joint_ref(a): c for a, c in v.items()}
                               if isinstance(v, dict) else v)
                for k, v in value.items()}

    @field_validator("tool_link", mode="before")
    @classmethod
    def _tool_ref(cls, value: object) -> object:
        return joint_ref(value)

    @model_validator(mode="after")
    def _per_joint_lists(self) -> RobotTemplate:
        arm = self.arm_joints or []
        for field in ("home", "max_velocity", "max_acceleration", "max_effort"):
            if self.arm_joints is not None and getattr(self, field) is not None \
                    and len(getattr(self, field)) != len(arm):
                raise ValueError(f"{field} needs {len(arm)} values, one per arm joint")
        if any(v <= 0 for v in (self.max_velocity or []) + (self.max_acceleration or [])):
            raise ValueError("velocity and acceleration limits must be positive")
        for joint, terms in self.coupled_joints.items():
            if self.arm_joints is not None and (joint in arm or not set(terms) <= set(arm)):
                raise ValueError(f"coupled joint {joint} must be driven by arm joints only")
        if self.tool_link is None and (self.tool is None or self.tool.mount is None):
            raise ValueError("name the link the cup is mounted on: tool_link, or tool.mount")
        if (self.tool is not None and self.tool.mount is not None
                and self.tool_link is not None and self.tool.mount != self.tool_link):
            raise ValueError("tool_link and tool.mount name different links; give one")
        check_fingers(self.tools, arm, list(self.fixed_joints), self.primitives)
        return self

    def tool_kind(self) -> ToolKind:
        """The tool the robot wears (at the start, on a tool changer): the cup unless its
        tools say otherwise."""
        return "suction" if self.tools is None else self.tools.kind()

    def tool_kinds(self) -> list[ToolKind]:
        """Every tool the robot can wear (two on a tool changer)."""
        return ["suction"] if self.tools is None else self.tools.kinds()

    def mount_link(self) -> JointRef:
        """The link the cup is mounted on, as the template names it."""
        if self.tool is not None and self.tool.mount is not None:
            return self.tool.mount
        assert self.tool_link is not None
        return self.tool_link

    def cup_length(self) -> float:
        """The cup's length along the tool frame's z axis (for jaws: from the tool link to
        the point between the fingertips)."""
        suction = self.tools.suction if self.tools is not None else None
        if suction is not None and suction.length is not None:
            return suction.length
        if self.tool is not None and self.tool.length is not None:
            return self.tool.length
        return self.tool_offset if self.tool_offset is not None else DEFAULT_CUP_LENGTH

    def own_cell(self) -> bool:
        """Whether the robot brings a small cell of its own (a product origin)."""
        return self.product_origin is not None

    def proved_envelope(self) -> Envelope:
        """The envelope the dry run picks at: the declared one, else the default."""
        if self.envelope is not None:
            return self.envelope
        return SMALL_ENVELOPE if self.own_cell() else STANDARD_ENVELOPE

    def offered_products(self) -> list[str]:
        """The products the dry run picks: the declared ones, else the default."""
        if self.products is not None:
            return list(self.products)
        return ["DEVICE"] if self.own_cell() else ["SB", "FB"]

    def proved(self) -> RobotTemplate:
        """The template as stored after a passing dry run: the envelope and products it was
        proved for written in, so a job is held to them."""
        return self.model_copy(update={"envelope": self.proved_envelope(),
                                       "products": self.offered_products()})

    def library_roots(self) -> list[Path]:
        """Where its relative `urdf` is looked up: the library it was loaded from."""
        return self._roots if self._roots is not None else built_in_roots()

    def urdf_path(self) -> str:
        """The URDF file: absolute (a template written on the server), else in the library
        (robot_templates/urdf/, the robot directory's urdf/, pybullet_data)."""
        if self._urdf_file is not None:
            if not Path(self._urdf_file).is_file():
                raise NotFound(f"URDF {self.urdf!r} of robot {self.name!r} not found")
            return self._urdf_file
        given = Path(self.urdf)
        path = library_urdf(self.urdf, self.library_roots()) if not given.is_absolute() \
            else given
        if path is None or not path.is_file():
            raise NotFound(f"URDF {self.urdf!r} of robot {self.name!r} not found")
        return str(path)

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


BUILT_IN = RobotLibrary()  # robot_templates/ only: for benchmarks, tools and tests


def load_template(name_or_path: str | Path) -> RobotTemplate:
    """A built-in template by name, or a template file by path (BUILT_IN.load)."""
    return BUILT_IN.load(name_or_path)
