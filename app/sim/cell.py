"""SimCell: the pybullet work cell behind the pipeline's Cell interface (one DIRECT client each).

Building the cell is here; what it holds and shows (frames, snapshots) is app.sim.cell_state,
running actions app.sim.cell_actions, and what a person does to the product
app.sim.cell_changes.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pybullet as p

from app.pipeline.cell import CellInfo, JawInfo
from app.sim.arm import Arm
from app.sim.backdrop import table_backdrop
from app.sim.camera import Camera, CameraSpec
from app.sim.cell_actions import CellActions
from app.sim.cell_changes import SceneChanges
from app.sim.cell_origin import suggest_product_origin
from app.sim.cell_state import SETTLE_TIME
from app.sim.cell_suggestions import suggest_deposit, suggest_home
from app.sim.clutter import ClutterZone
from app.sim.collision import CollisionChecker
from app.sim.jaws import Gripper, make_gripper
from app.sim.marker import BORDER_LENGTH, MARKER_DICTIONARY, MARKER_ID, MARKER_LENGTH, add_marker
from app.sim.motion_clock import DT
from app.sim.primitives import Motion
from app.sim.products import PRODUCTS, ProductSpec
from app.sim.reach_checks import largest_part
from app.sim.realism import Realism
from app.sim.rehearsal import RehearsalWorld
from app.sim.robot import RobotTemplate
from app.sim.robot_urdf import home_is_provisional, resolve, with_home
from app.sim.scoring import score
from app.sim.tool_changer import STAND_SIZE, ToolRack
from app.sim.workspace import tool_down_workspace
from app.sim.world import (
    DEPOSIT_WORLD,
    PRODUCT_ORIGIN,
    TRAY_WALL,
    Placement,
    Scene,
    add_clutter,
    add_parts,
    add_support,
    add_table,
    add_tray,
    dress_table,
    footprint,
    product_frame,
    table_corners,
)

__all__ = ["SETTLE_TIME", "SimCell", "resolved_with_home"]

ARM_PATH_HALF_WIDTH = 0.12  # m either side of the arm's paths that clutter keeps clear of
BASE_KEEP_OUT = 0.25  # m around the robot's base


class SimCell(CellActions, SceneChanges):
    """A table, a robot from its template, a product at a placement, a marker and a camera.

    `realism` (scene_options.realism, see app.sim.realism) randomises the light, the camera
    and its sensor, the table, the parts' tints and puts distractors on the table; None (or
    level none) builds the cell exactly as without it.
    """

    def __init__(self, product: ProductSpec, template: RobotTemplate,
                 placement: dict[str, float] | None = None, *, seed: int = 0,
                 plan_time: float = 1.0, camera: CameraSpec | None = None, pace: float = 0.0,
                 planner: str = "RRTConnect", realism: dict[str, Any] | Realism | None = None,
                 suggest: bool = True):
        # The template in indices, every field filled (app.sim.robot_urdf); a template with no
        # home gets the suggested one (app.sim.workspace), computed once in a cell of its own.
        template = resolve(template)
        if suggest and (home_is_provisional(template) or "suggested" in (
                template.deposit, template.product_origin)):
            template = resolved_with_home(template)
        for field in ("deposit", "product_origin"):  # a reference cell: the default, for now
            if getattr(template, field) == "suggested":
                template = _with_derived(template, field, None)
        self.product = product
        self.template = template
        self.placement = Placement.from_dict(placement)
        self.realism = Realism.from_options(realism)
        self.part_rgb = {part.id: self.realism.part_rgb(i, part.color)
                         for i, part in enumerate(product.parts)}
        self.clutter = []
        self._rehearsal = None
        # A template may bring its own deposit (base frame) and product origin (small robots).
        self.deposit_world = DEPOSIT_WORLD
        if template.deposit is not None:
            self.deposit_world = tuple(float(v) for v in template.to_world(template.deposit))
        built = self._built_placement()
        self.cid = p.connect(p.DIRECT)
        try:
            self._build_scene(built)
            self._build_robot()
            self._build_cameras(camera)
            self._built, self._shifted = built, np.zeros(2)  # where the product is (disturb)
            self._build_clutter(built)
            self.motion = Motion(self.arm, self.cup, self.checker, self.scene, template,
                                 plan_time=plan_time, seed=seed, pace=pace, planner=planner)
            self._start_at_home()
        except BaseException:
            p.disconnect(physicsClientId=self.cid)
            raise

    # --- building --------------------------------------------------------------------------

    def _built_placement(self) -> Placement:
        """The placement the product is built at: the job's, offset by the template's origin."""
        ox, oy, oz = self.product_origin()
        return Placement(x=self.placement.x + ox - PRODUCT_ORIGIN[0],
                         y=self.placement.y + oy - PRODUCT_ORIGIN[1],
                         z=self.placement.z + oz - PRODUCT_ORIGIN[2], yaw=self.placement.yaw)

    def _build_scene(self, built: Placement) -> None:
        """Physics settings, the table (dressed), the tray, the product on its support, the
        marker."""
        cid, product = self.cid, self.product
        p.setGravity(0.0, 0.0, -9.81, physicsClientId=cid)
        p.setTimeStep(DT, physicsClientId=cid)
        table = add_table(cid)
        tray = add_tray(cid, self.deposit_world[:2], self.template.tray_size)
        self.scene = Scene(table=table, tray=tray, support=add_support(cid, product, built))
        self.scene.parts = add_parts(cid, product, built, self.part_rgb)
        self.scene.no_seal = {pt.id: pt.no_seal_radius for pt in product.parts
                              if pt.no_seal_radius > 0}
        self.table_look = self.realism.table_look()
        self.table_top = dress_table(cid, table, self.table_look)
        self.marker = add_marker(cid, self._marker_xy(), self.template.base_pose.rpy[2])

    def _build_robot(self) -> None:
        """The arm, the cup bolted to its hand, and the collision checker."""
        self.arm = Arm(self.cid, self.template)
        tools = self.template.tools
        if tools is not None and tools.changer is not None:  # both, and a stand to swap them
            self.cup: Gripper | ToolRack = ToolRack(self.cid, self.arm, self.template,
                                                    self.scene)
        else:
            self.cup = make_gripper(self.cid, self.arm, self.template)  # the cup or the jaws
        self.checker = CollisionChecker(self.arm, self.cup, self.scene.table)

    def _build_cameras(self, camera: CameraSpec | None) -> None:
        """The work camera and a small second camera over the tray, with their sensor models."""
        real = self.realism
        self.camera = Camera(self.cid, camera, sensor=real.sensor("work"),
                             pose_error=real.camera_error("work"))
        dx, dy, _ = self.deposit_world
        # A small second camera over the tray lets verification see parts arrive.
        self.deposit_camera = Camera(self.cid, CameraSpec(
            eye=(dx, dy - 0.25, 0.9), target=(dx, dy, 0.0), width=240, height=180,
            fov_deg=45.0), sensor=real.sensor("deposit"),
            pose_error=real.camera_error("deposit"))
        backdrop = table_backdrop(self.cid, self.scene.table, self.table_top, self.table_look)
        self.camera.backdrop = self.deposit_camera.backdrop = backdrop

    def _build_clutter(self, built: Placement) -> None:
        """The distractors (none without realism), and the names collisions give each body."""
        self.clutter = self.realism.clutter(self._clutter_zone(built))
        self.scene.clutter = add_clutter(self.cid, self.clutter)
        self.checker.labels.update(self._body_labels())

    def _start_at_home(self) -> None:
        """The arm at home and the parts at rest: the poses scoring starts from, the first
        scene frame."""
        self.arm.drive(self.arm.home)
        self._settle()
        self.initial_poses = self._part_poses()
        self.withheld = []
        self.skirts = {}
        self._last_frames = {}
        self.motion.record_frame()

    def product_origin(self) -> tuple[float, float, float]:
        """The nominal product frame origin in the world (before the placement offsets it)."""
        return tuple(self.template.product_origin or PRODUCT_ORIGIN)  # type: ignore[return-value]

    def _marker_xy(self) -> tuple[float, float]:
        """Where the marker lies: marker_to_base's xy in the base frame, so the template holds."""
        mx, my, _ = self.template.marker_to_base
        x, y, _ = self.template.to_world((mx, my, -self.template.base_pose.xyz[2]))
        return float(x), float(y)

    def _clutter_zone(self, built: Placement) -> ClutterZone:
        """Where distractors may stand: in the work camera's view, clear of the product, the
        deposit, the marker, the robot's base and the arm's paths between them."""
        centre, half = footprint(self.product, built)
        origin, yaw = product_frame(built)
        top = origin[2] + max(pt.position[2] + pt.size[2] / 2 for pt in self.product.parts)
        cam, spec = self.camera, self.camera.spec

        def visible(point: tuple[float, float, float]) -> bool:
            uv = cam.project(point)
            return uv is not None and 15 <= uv[0] <= spec.width - 15 \
                and 15 <= uv[1] <= spec.height - 15

        base = tuple(float(v) for v in self.template.base_pose.xyz[:2])
        deposit = tuple(float(v) for v in self.deposit_world[:2])
        product_xy = (float(centre[0]), float(centre[1]))
        tray = (self.template.tray_size / 2 + TRAY_WALL[0]) * math.sqrt(2) + 0.05
        paths = [(base, product_xy), (base, deposit), (product_xy, deposit)]
        colours = [pt.color for pt in self.product.parts]
        return ClutterZone(
            product_xy=product_xy, product_half=(float(half[0]), float(half[1])),
            product_yaw=yaw, product_top=float(top), camera_xy=(float(cam.eye[0]),
                                                                 float(cam.eye[1])),
            visible=visible,
            keep_out=[(base, BASE_KEEP_OUT), (deposit, tray), *self._stand_keep_out(),
                      (self._marker_xy(), BORDER_LENGTH / math.sqrt(2) + 0.05)],
            corridors=[(a, b, ARM_PATH_HALF_WIDTH) for a, b in paths],
            target_colours=sorted({pt.color for pt in self.product.parts if pt.rests_on}),
            product_colours=sorted(set(colours)))

    def _stand_keep_out(self) -> list[tuple[tuple[float, float], float]]:
        """Where a tool stand is, distractors are not (none without a changer)."""
        tools = self.template.tools
        if tools is None or tools.changer is None:
            return []
        x, y, _ = self.template.to_world((*tools.changer.stand, 0.0))
        return [((float(x), float(y)), math.hypot(*STAND_SIZE[:2]) / 2 + 0.1)]

    def _body_labels(self) -> dict[int, str]:
        """What collision messages call each body of the scene."""
        scene = self.scene
        labels = {scene.tray: "the deposit tray"}
        if scene.support is not None:
            labels[scene.support] = "the product's support block"
        labels.update({body: f"part {pid!r}" for pid, body in scene.parts.items()})
        labels.update({body: f"clutter item {k}" for k, body in enumerate(scene.clutter)})
        if isinstance(self.cup, ToolRack):
            labels.update(self.cup.bodies())
        return labels

    # --- the Cell interface ----------------------------------------------------------------

    def describe(self) -> CellInfo:
        """The cell's data sheet: robot card, marker, offsets, deposit in the base frame."""
        t = self.template
        deposit = tuple(float(v) for v in t.to_base(self.deposit_world))
        corners = [tuple(float(c) for c in t.to_base(xyz)[:2]) for xyz in table_corners()]
        jaw = t.tools.parallel_jaw if t.tools is not None else None
        return CellInfo(robot=t.name, robot_card=t.card, primitives=list(t.primitives),
                        marker_dictionary=MARKER_DICTIONARY, marker_id=MARKER_ID,
                        marker_length=MARKER_LENGTH, marker_to_base=tuple(t.marker_to_base),
                        deposit=deposit, reach=t.reach, views=["work", "deposit"],
                        table_z=float(t.to_base((0.0, 0.0, 0.0))[2]), table_xy=corners,
                        tools=t.tool_kinds(), jaw=None if jaw is None else JawInfo(
                            stroke=jaw.stroke, finger_length=jaw.finger_length,
                            finger_width=jaw.finger_width,
                            finger_thickness=jaw.finger_thickness))

    def rehearser(self) -> RehearsalWorld:
        """The cell's private rehearsal world: its robot, table and tray, no parts (made on
        first use, closed with the cell)."""
        if self._rehearsal is None:
            self._rehearsal = RehearsalWorld(self.template, self.deposit_world)
        return self._rehearsal

    def close(self) -> None:
        """Disconnect the physics client; the cell is unusable afterwards."""
        if self._rehearsal is not None:
            self._rehearsal.close()
            self._rehearsal = None
        if self.cid >= 0:
            p.disconnect(physicsClientId=self.cid)
            self.cid = -1

    def to_world(self, point_base: Sequence[float]) -> np.ndarray:
        """A point of the robot's base frame in the world frame."""
        return self.template.to_world(point_base)

    def score(self) -> dict[str, Any]:
        """Paper Eq. 2 scores from ground truth (see app.sim.scoring)."""
        return score(self)

    def __enter__(self) -> SimCell:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_SUGGESTED: dict[str, dict[str, Any]] = {}  # suggested origins, homes, deposits by template


def resolved_with_home(template: RobotTemplate) -> RobotTemplate:
    """The template resolved (app.sim.robot_urdf.resolve) and, when it gives no home or asks
    for a suggested product origin or deposit, with those its reference cell suggests: the
    first product it is offered at the middle of its envelope, raised to the envelope's top
    (kept per template, per process, so every process derives the same). The origin comes
    first (the home faces the product), then the home (IK starts from it), then the deposit."""
    template = resolve(template)
    wants_deposit = template.deposit == "suggested"
    wants_origin = template.product_origin == "suggested"
    if not home_is_provisional(template) and not wants_deposit and not wants_origin:
        return template
    key = json.dumps([template.model_dump(mode="json"), template._urdf_file], sort_keys=True)
    if key not in _SUGGESTED:
        _SUGGESTED[key] = _suggestions(template, wants_origin, wants_deposit)
    found = _SUGGESTED[key]
    out = template
    if wants_origin:
        origin = found["origin"]
        out = _with_derived(out, "product_origin", origin and origin["product_origin"],
                            "suggested: " + origin["detail"] if origin else "the standard "
                            "cell's product origin: no suggestion was reached")
    if wants_deposit:
        deposit = found["deposit"]
        out = _with_derived(out, "deposit", deposit and deposit["deposit"],
                            "suggested: " + deposit["detail"] if deposit else
                            "the cell's deposit: no suggestion was reached")
    if "home" in found:
        out = with_home(out, found["home"]["home"], detail="suggested: "
                        + found["home"]["detail"], ok=found["home"]["ok"])
    return out


def suggested_origin(template: RobotTemplate) -> dict[str, Any] | None:
    """What `product_origin: suggested` would derive for `template`, from the same reference
    cell a job's cell gets it from: {"product_origin", "radius_m", "detail"}, or None. A cell
    of its own changes what the robot is offered unless the template says (`own_cell`)."""
    template = resolve(template).model_copy(update={"product_origin": "suggested"})
    key = json.dumps(["origin", template.model_dump(mode="json"), template._urdf_file],
                     sort_keys=True)
    if key not in _SUGGESTED:
        _SUGGESTED[key] = _suggestions(template, True, False)
    return _SUGGESTED[key]["origin"]


def _suggestions(template: RobotTemplate, wants_origin: bool,
                 wants_deposit: bool) -> dict[str, Any]:
    """What the reference cells suggest: {"origin", "home", "deposit"} as asked for."""
    names = [n for n in template.offered_products() if n in PRODUCTS]
    products = [PRODUCTS[n] for n in names] or [PRODUCTS["SB"]]
    env = template.proved_envelope()
    placement = {"x": sum(env.x) / 2, "y": sum(env.y) / 2, "z": env.z[1]}
    found: dict[str, Any] = {}
    reference = _with_derived(template, "deposit", None) if wants_deposit else template
    if wants_origin:
        reference = _with_derived(reference, "product_origin", None)
        found["origin"] = _origin_from(reference, products, placement, env)
        if found["origin"] is None and home_is_provisional(template):
            # IK may not start well from the provisional home (the middle of the joint
            # ranges: the PR2's arm folded up): a home for the standard cell, then again.
            with SimCell(products[0], reference, placement, suggest=False) as cell:
                first = suggest_home(cell)
            if first["ok"]:
                found["origin"] = _origin_from(with_home(reference, first["home"]), products,
                                               placement, env)
        reference = _with_derived(reference, "product_origin", found["origin"] and
                                  found["origin"]["product_origin"])
    if home_is_provisional(template):
        with SimCell(products[0], reference, placement, suggest=False) as cell:
            found["home"] = suggest_home(cell)
        reference = with_home(reference, found["home"]["home"])
    if wants_deposit:
        with SimCell(products[0], reference, placement, suggest=False) as cell:
            found["deposit"] = suggest_deposit(cell, tool_down_workspace(cell),
                                               largest_part(products))
    return found


def _origin_from(reference: RobotTemplate, products: list[ProductSpec],
                 placement: dict[str, float], env: Any) -> dict[str, Any] | None:
    """The product origin a reference cell of `reference` suggests (app.sim.cell_origin)."""
    with SimCell(products[0], reference, placement, suggest=False) as cell:
        return suggest_product_origin(cell, tool_down_workspace(cell), tuple(products),
                                      env.corners())


def _with_derived(template: RobotTemplate, field: str, value: list[float] | None,
                  source: str | None = None) -> RobotTemplate:
    """The resolved template with `field` (deposit or product_origin; None: the cell's
    default) set, private attributes kept, and where it came from when `source` says."""
    out = template.model_copy(update={field: tuple(value) if value else None})
    out._urdf_file, out._roots, out._resolved = (template._urdf_file, template._roots,
                                                 template._resolved)
    out._derived = dict(template._derived or {})
    if source is not None:
        out._derived[field] = {"value": value, "from": source}
    return out
