"""Proves a robot template before it is accepted: a dry run of the work in scratch worlds.

`dry_run` loads the URDF, builds the cell the jobs would build and runs real pick-and-place
primitives on the small and the large product at the corners of the paper's placement grid,
with the full self-collision check (every pair of links that are not adjacent) and the
cell's obstacles. Every check reports what it found, and when it fails what failed (links,
obstacles, segment, configuration) and, where the cause is clear, what to change in the
template. Nothing here is a model of the product the pipeline could see: the pick points
come from the product's specification at the nominal placement, as a perfect perception
would give them; a check that fails with perfect perception fails in every job.
"""

from __future__ import annotations

import base64
import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import cv2
import numpy as np
import pybullet as p

from app.errors import ActFlexError, MotionFailed
from app.pipeline.schemas import Action
from app.sim.arm import DOWN
from app.sim.ik_goals import IK_TOL
from app.sim.marker import BORDER_LENGTH
from app.sim.primitives import APPROACH_HEIGHT
from app.sim.products import DEVICE, FB, SB, ProductSpec
from app.sim.robot import RobotTemplate
from app.sim.world import PRODUCT_ORIGIN, Placement, in_deposit, product_frame

# The corners of the paper's placement grid (x -0.1..0.1, y -0.1..0, z 0..0.2 m): a template
# that works there works inside. A robot with a product origin of its own (a desktop arm in
# a small cell) is tried at the corners of a 10 x 3 x 3 cm box instead.
CORNERS = [{"x": x, "y": y, "z": z} for x in (-0.1, 0.1) for y in (-0.1, 0.0) for z in (0.0, 0.2)]
SMALL_CORNERS = [{"x": x, "y": y, "z": z}
                 for x in (-0.05, 0.05) for y in (-0.03, 0.0) for z in (0.0, 0.03)]
MAX_PENETRATION_MM = 5.0  # deeper than this into the scene and a pick is not clean
IMAGE_MARGIN_PX = 10  # the marker's white border must lie this far inside the image
MAX_HIDDEN = 0.02  # fraction of the product (or marker) the arm may hide at home
REACH_SAMPLES = 3000  # random configurations that measure how far the tool point gets
# The world spot the standard templates put their marker at (inside the camera image).
MARKER_SPOT = (-0.4, -0.8)
OVERVIEW = {"eye": (1.5, -1.6, 1.3), "target": (0.0, -0.1, 0.3), "size": (480, 360)}


@dataclass
class Check:
    """One finding: its name, whether it passed, what was found and what to do about it."""

    name: str
    ok: bool
    detail: str
    suggestion: str | None = None
    data: dict[str, Any] = field(default_factory=dict)


@dataclass
class Report:
    """Every check of one template, in the order they ran, and the renders of the cell."""

    robot: str
    checks: list[Check] = field(default_factory=list)
    views: dict[str, str] = field(default_factory=dict)

    def add(self, check: Check) -> Check:
        self.checks.append(check)
        return check

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    def failures(self) -> list[Check]:
        return [c for c in self.checks if not c.ok]

    def to_dict(self, seconds: float) -> dict[str, Any]:
        return {"ok": self.ok, "robot": self.robot, "checks": [asdict(c) for c in self.checks],
                "views": self.views, "seconds": round(seconds, 2)}


def dry_run(template: RobotTemplate, products: tuple[ProductSpec, ...] | None = None,
            placements: list[dict[str, float]] | None = None) -> dict[str, Any]:
    """The validation report of `template`, never raising for what the template gets wrong:
    {"ok", "robot", "checks": [{"name", "ok", "detail", "suggestion", "data"}], "views":
    {"camera", "overview": PNG data URIs}, "seconds"}."""
    from app.sim.cell import SimCell  # the cell imports this package's modules

    t0 = time.perf_counter()
    report = Report(template.name)
    if not report.add(_check_urdf(template)).ok:
        return report.to_dict(time.perf_counter() - t0)
    own_cell = template.product_origin is not None
    products = products or ((DEVICE,) if own_cell else (SB, FB))
    placements = placements or (SMALL_CORNERS if own_cell else CORNERS)
    try:
        cell = SimCell(products[0], template, {})
    except ActFlexError as exc:
        report.add(Check("cell_builds", False, f"the cell cannot be built: {exc}"))
        return report.to_dict(time.perf_counter() - t0)
    except Exception as exc:  # pybullet raises plain errors for what a template got wrong
        report.add(Check("cell_builds", False, f"the cell cannot be built: {exc}"))
        return report.to_dict(time.perf_counter() - t0)
    with cell:
        report.add(_check_tool_axis(cell))
        report.add(_check_reach(cell))
        report.add(_check_home(cell))
        report.add(_check_marker(cell))
        report.add(_check_view(cell))
        report.add(_check_deposit(cell))
        report.views = _views(cell)
    for product in products:
        for placement in placements:
            report.add(_check_picks(template, product, placement))
    return report.to_dict(time.perf_counter() - t0)


def failure_summary(report: dict[str, Any]) -> str:
    """The failed checks of a report as one message: what failed, and what to change."""
    lines = []
    for c in report["checks"]:
        if not c["ok"]:
            advice = f" Suggestion: {c['suggestion']}" if c.get("suggestion") else ""
            lines.append(f"{c['name']}: {c['detail']}.{advice}")
    return f"robot {report['robot']!r} failed validation: " + " | ".join(lines)


# --- the checks ----------------------------------------------------------------------------

def _check_urdf(template: RobotTemplate) -> Check:
    """The URDF loads, the arm joints are movable joints and the tool link exists."""
    try:
        path = template.urdf_path()
    except ActFlexError as exc:
        return Check("urdf_loads", False, str(exc))
    cid = p.connect(p.DIRECT)
    try:
        try:
            body = p.loadURDF(path, useFixedBase=True, physicsClientId=cid)
        except p.error as exc:
            return Check("urdf_loads", False, f"URDF {template.urdf!r} does not load in "
                         f"pybullet: {exc}", "check that every mesh it names is in the upload")
        n = p.getNumJoints(body, physicsClientId=cid)
        info = [p.getJointInfo(body, j, physicsClientId=cid) for j in range(n)]
        movable = [i[0] for i in info if i[2] in (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC)]
        joints = [{"index": i[0], "name": i[1].decode(), "link": i[12].decode(),
                   "movable": i[2] in (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC)} for i in info]
        data = {"links": n, "joints": joints}
        if not 0 <= template.tool_link < n:
            return Check("urdf_loads", False, f"tool_link {template.tool_link} does not exist: "
                         f"the URDF has links 0..{n - 1}", _joint_hint(movable, info), data)
        for j in [*template.arm_joints, *template.fixed_joints]:
            if not 0 <= j < n:
                return Check("urdf_loads", False, f"joint {j} does not exist: the URDF has "
                             f"joints 0..{n - 1}", _joint_hint(movable, info), data)
            if j not in movable:
                return Check("urdf_loads", False, f"joint {j} ({info[j][1].decode()}) is not a "
                             "movable joint", _joint_hint(movable, info), data)
        data["tool_link"] = info[template.tool_link][12].decode()
        return Check("urdf_loads", True, f"{n} joints, {len(movable)} movable; the tool link is "
                     f"{data['tool_link']!r}", data=data)
    finally:
        p.disconnect(physicsClientId=cid)


def _joint_hint(movable: list[int], info: list) -> str:
    names = ", ".join(f"{j} {info[j][1].decode()}" for j in movable)
    last = info[-1][12].decode() if info else "?"
    return f"the movable joints are {names or 'none'}; the last link is {len(info) - 1} ({last})"


def _check_tool_axis(cell: Any) -> Check:
    """Whether the tool link's z axis points out of the arm, as a flange's does: the simulated
    cup is mounted along it, so a wrong axis passes every simulated pick and fails on the
    real arm. A note, never a failure: some arms hang their cup down from a level link.

    Out of the arm is the direction from the nearest link origin up the chain (at least 2 cm
    away) to the tool link's origin."""
    arm = cell.arm
    with arm.probing():
        arm.set(arm.home)
        tool, rot = arm.link_pose()
        link = arm.tool_link
        while link >= 0:
            link = p.getJointInfo(arm.body, link, physicsClientId=arm.cid)[16]
            origin = (np.asarray(p.getBasePositionAndOrientation(arm.body,
                                                                 physicsClientId=arm.cid)[0])
                      if link < 0 else arm.link_pose(link)[0])
            if np.linalg.norm(tool - origin) >= 0.02:
                break
    out = (tool - origin) / max(1e-9, float(np.linalg.norm(tool - origin)))
    axes = {name: float(rot[:, k] @ out) for k, name in enumerate("xyz")}
    data = {"cos_z_out": round(axes["z"], 3)}
    if axes["z"] >= 0.7:
        return Check("tool_axis", True, "the tool link's z axis points out of the arm", data=data)
    best = max(axes, key=lambda k: abs(axes[k]))
    sign = "" if axes[best] > 0 else "-"
    return Check("tool_axis", True, f"the tool link's z axis does not point out of the arm "
                 f"(its {sign}{best} axis does); the simulated cup is mounted along z",
                 "if the real cup is mounted along the flange's axis, add a fixed joint and a "
                 f"link to the URDF whose z axis is the tool link's {sign}{best} axis (rpy "
                 f"{_rpy_to_z(best, sign)}) and make that link tool_link", data)


def _rpy_to_z(axis: str, sign: str) -> str:
    """The URDF rpy of a child frame whose z axis is the parent's axis `sign``axis`."""
    turns = {("x", ""): "0 1.5708 0", ("x", "-"): "0 -1.5708 0", ("y", ""): "-1.5708 0 0",
             ("y", "-"): "1.5708 0 0", ("z", "-"): "3.1416 0 0", ("z", ""): "0 0 0"}
    return f'"{turns[(axis, sign)]}"'


def _check_reach(cell: Any) -> Check:
    """`reach` is no more than the URDF's tool point gets from the base (the action module
    accepts points within reach; a larger value lets it send the arm where it cannot go)."""
    arm, template = cell.arm, cell.template
    base = np.asarray(template.base_pose.xyz)
    rng = np.random.default_rng(0)
    far = 0.0
    with arm.probing():
        for q in rng.uniform(arm.lower, arm.upper, (REACH_SAMPLES, len(arm.joints))):
            arm.set(q)
            far = max(far, float(np.linalg.norm(arm.tool_point() - base)))
    data = {"reach": template.reach, "urdf_reach": round(far, 3)}
    if template.reach > far * 1.05:
        return Check("reach", False, f"reach is {template.reach} m but the tool point gets at "
                     f"most {far:.2f} m from the base", f"set reach: {math.floor(far * 100) / 100}",
                     data)
    return Check("reach", True, f"reach {template.reach} m; the tool point gets {far:.2f} m "
                 "from the base", data=data)


def _check_home(cell: Any) -> Check:
    """Home is clear of the table, the cell and the arm itself (every non-adjacent pair)."""
    template, checker, arm = cell.template, cell.checker, cell.arm
    names = checker.links
    ignored = [f"{names[a]} / {names[b]}" for a, b in checker.touching_at_home]
    data = {"self_pairs": len(checker.self_pairs), "touching_at_home": ignored,
            "home": list(template.home)}
    # Only the base (links up to the first arm joint's) may stand on the table at home.
    grounded = sorted(k for k in checker.table_ok if k > template.arm_joints[0])
    if grounded:
        return Check("home_clear", False, "links " + ", ".join(repr(names[k]) for k in grounded)
                     + " touch the table at home", "raise the home pose", data)
    checker.obstacles = cell.motion._obstacles()
    with checker.checking():
        contact = checker.first_contact(arm.home)
    if contact is not None:
        return Check("home_clear", False, f"at home {contact}",
                     "choose a home with the arm raised above the product and clear of it", data)
    note = f"; pairs touching at home, not checked: {', '.join(ignored)}" if ignored else ""
    return Check("home_clear", True, f"home is clear of the cell; {len(checker.self_pairs)} "
                 f"link pairs checked for self-collision{note}", data=data)


def _marker_corners(cell: Any) -> list[tuple[float, float, float]]:
    """The world corners of the marker's white border."""
    x, y = cell._marker_xy()
    yaw, h = cell.template.base_pose.rpy[2], BORDER_LENGTH / 2
    c, s = math.cos(yaw), math.sin(yaw)
    return [(x + c * u - s * v, y + s * u + c * v, 0.0)
            for u, v in ((-h, -h), (h, -h), (h, h), (-h, h))]


def _check_marker(cell: Any) -> Check:
    """The marker (where marker_to_base puts it) lies inside the work camera's image."""
    spec = cell.camera.spec
    pixels = [cell.camera.project(pt) for pt in _marker_corners(cell)]
    m = IMAGE_MARGIN_PX
    inside = all(uv is not None and m <= uv[0] <= spec.width - m and m <= uv[1] <= spec.height - m
                 for uv in pixels)
    where = [round(v, 3) for v in cell._marker_xy()]
    data = {"marker_world_xy": where,
            "corners_px": [None if uv is None else [round(float(v)) for v in uv] for uv in pixels]}
    if inside:
        return Check("marker_in_image", True, f"the marker at {where} (world) is inside the "
                     "camera image", data=data)
    spot = cell.template.to_base((*MARKER_SPOT, 0.0))
    z = cell.template.marker_to_base[2]
    return Check("marker_in_image", False, f"the marker at {where} (world) falls outside the "
                 f"camera image (corners at pixels {data['corners_px']}, image "
                 f"{spec.width}x{spec.height})",
                 f"marker_to_base: [{spot[0]:.3f}, {spot[1]:.3f}, {z}] puts it at "
                 f"{list(MARKER_SPOT)} in the world, where the other robots' lies", data)


def _segmentation(cell: Any) -> np.ndarray:
    """Which body each pixel of the work camera shows (-1: none)."""
    s = cell.camera.spec
    _, _, _, _, seg = p.getCameraImage(s.width, s.height, cell.camera.view, cell.camera.proj,
                                       renderer=p.ER_TINY_RENDERER, physicsClientId=cell.cid)
    return np.asarray(seg, dtype=np.int64).reshape(s.height, s.width) & ((1 << 24) - 1)


def _check_view(cell: Any) -> Check:
    """At home the arm hides neither the product nor the marker from the work camera."""
    cid, arm = cell.cid, cell.arm
    watched = {"product": set(cell.scene.parts.values()), "marker": {cell.marker}}
    with_arm = _segmentation(cell)
    pos, quat = p.getBasePositionAndOrientation(arm.body, physicsClientId=cid)
    p.resetBasePositionAndOrientation(arm.body, (50.0, 50.0, 0.0), quat, physicsClientId=cid)
    cell.cup.follow()
    try:
        without = _segmentation(cell)
    finally:
        p.resetBasePositionAndOrientation(arm.body, pos, quat, physicsClientId=cid)
        cell.cup.follow()
    hidden = {}
    for what, bodies in watched.items():
        seen = np.isin(without, list(bodies))
        still = np.isin(with_arm, list(bodies)) & seen
        hidden[what] = round(1.0 - still.sum() / max(1, seen.sum()), 3)
    data = {"hidden": hidden}
    if max(hidden.values()) > MAX_HIDDEN:
        worst = ", ".join(f"{v:.0%} of the {k}" for k, v in hidden.items() if v > MAX_HIDDEN)
        return Check("home_out_of_view", False, f"at home the arm hides {worst} from the "
                     "work camera", "turn the first joint of home away from the camera (the "
                     "camera looks from the front, -y, towards the product) or fold the arm "
                     "behind the product", data)
    return Check("home_out_of_view", True, "at home the arm hides "
                 f"{hidden['product']:.0%} of the product and {hidden['marker']:.0%} of the "
                 "marker", data=data)


def _check_deposit(cell: Any) -> Check:
    """The deposit can be reached with the cup down (or tilted, which throws parts)."""
    deposit = np.asarray(cell.deposit_world, float)
    where = np.round(deposit, 3).tolist()
    distance = float(np.linalg.norm(deposit - np.asarray(cell.template.base_pose.xyz)))
    data = {"deposit_world": where, "distance_m": round(distance, 3)}
    try:
        q = cell.motion.release_config(deposit)
    except MotionFailed as exc:
        hint = ("set deposit: to a point within reach in the base frame, or move base_pose "
                "closer to the deposit") if exc.reason == "unreachable" else \
            "a home turned towards the deposit gives IK a better start"
        return Check("deposit_reachable", False, f"{exc} ({distance:.2f} m from the base)",
                     hint, data)
    tilt = cell.motion.release_tilt_deg
    data.update(tilt_deg=tilt, release_q=[round(float(v), 3) for v in q])
    if tilt > 0:
        return Check("deposit_reachable", True, f"the deposit {where} is reached only with the "
                     f"cup tilted {tilt:.0f} degrees", "a tilted release throws the part: set "
                     "deposit: (base frame) where the cup reaches straight down", data)
    return Check("deposit_reachable", True, f"the deposit {where} is reached straight down",
                 data=data)


def _pick_point(product: ProductSpec, part_id: str, placement: dict[str, float],
                template: RobotTemplate, origin: tuple[float, float, float]) -> np.ndarray:
    """Where a perfect perception would put the pick: above the part's top centre (world)."""
    part = product.part(part_id)
    (x, y, z), yaw = _product_frame_at(placement, origin)
    c, s = math.cos(yaw), math.sin(yaw)
    px, py, pz = part.position
    top = z + pz + part.size[2] / 2
    return np.array([x + c * px - s * py, y + s * px + c * py, top + template.marker_to_base[2]])


def _product_frame_at(placement: dict[str, float], origin: tuple[float, float, float]
                     ) -> tuple[tuple[float, float, float], float]:
    """The product frame of a placement in a cell whose product origin is `origin`."""
    built = Placement.from_dict(placement)
    (x, y, z), yaw = product_frame(built)
    shift = np.asarray(origin) - np.asarray(PRODUCT_ORIGIN)
    return (x + shift[0], y + shift[1], z + shift[2]), yaw


def _check_picks(template: RobotTemplate, product: ProductSpec,
                 placement: dict[str, float]) -> Check:
    """Every removal of `product` at `placement` as a real pick-and-place, in order."""
    from app.sim.cell import SimCell

    where = ", ".join(f"{k}={v:+.2f}" for k, v in placement.items())
    name = f"pick_{product.name}_{where.replace(' ', '')}"
    done: list[str] = []
    with SimCell(product, template, placement) as cell:
        deposit = cell.describe().deposit
        for part_id in product.removal_order():
            point = _pick_point(product, part_id, placement, template, cell.product_origin())
            action = Action(type="pick_and_place", object_id=part_id,
                            move_from=tuple(template.to_base(point)), move_to=deposit,
                            description=f"remove the {part_id}")
            result = cell.execute(action)
            data = {"product": product.name, "placement": placement, "part": part_id,
                    "removed": list(done)}
            if not result.ok:
                return Check(name, False, f"{product.name} at {where}: picking the {part_id} "
                             f"failed ({result.reason}): {result.message}",
                             _pick_advice(cell, point, result.reason), data)
            if result.max_penetration_mm > MAX_PENETRATION_MM:
                segment, contact = cell.motion.deepest_contact or ("?", "the scene")
                return Check(name, False, f"{product.name} at {where}: picking the {part_id} "
                             f"pushed the robot {result.max_penetration_mm:.1f} mm deep during "
                             f"the {segment} ({contact})", _penetration_advice(segment), data)
            pos, _ = p.getBasePositionAndOrientation(cell.scene.parts[part_id],
                                                     physicsClientId=cell.cid)
            if not in_deposit(pos, cell.deposit_world):
                return Check(name, False, f"{product.name} at {where}: the {part_id} was "
                             f"released but landed at {np.round(pos, 3).tolist()}, off the "
                             "deposit", "set deposit: where the cup reaches straight down",
                             data)
            done.append(part_id)
    return Check(name, True, f"{product.name} at {where}: {len(done)} parts picked and "
                 "deposited", data={"product": product.name, "placement": placement,
                                    "removed": done})


def _penetration_advice(segment: str) -> str:
    """What to change when the arm went into the scene on a move nobody plans around."""
    if segment in ("descend", "lift", "recover_lift"):
        return ("straight moves follow IK from the posture above the part, unplanned: a home "
                "above and facing the product gives IK postures that keep the arm clear")
    return "check the collision shapes of the links named"


def _pick_advice(cell: Any, point: np.ndarray, reason: str | None) -> str | None:
    """What to change when a pick fails: a home IK starts well from, or more reach."""
    arm = cell.arm
    if reason == "unreachable":
        base = np.asarray(cell.template.base_pose.xyz, float)
        towards = (point - base)[:2] / max(1e-9, float(np.linalg.norm((point - base)[:2])))
        moved = base.copy()
        moved[:2] += towards * 0.05
        return (f"the point is {np.linalg.norm((point - base)[:2]):.2f} m out and "
                f"{point[2] - base[2]:.2f} m up from the base, beyond its reach with the cup "
                "down: move the base towards the product (5 cm: base_pose xyz "
                f"{np.round(moved, 3).tolist()}), or if the arm cannot, the product "
                "(product_origin)")
    if reason != "no_path":
        return None
    above = point + np.array([0.0, 0.0, APPROACH_HEIGHT])
    cell.checker.obstacles = cell.motion._obstacles()
    facing = arm.facing(above)
    with cell.checker.checking():
        q_home, err_home = arm.ik(above, DOWN, seed=arm.home)
        q_face, err_face = arm.ik(above, DOWN, seed=facing)
        home_bad = err_home > IK_TOL or cell.checker.first_contact(q_home) is not None
        face_ok = err_face <= IK_TOL and cell.checker.first_contact(q_face) is None
        facing_clear = cell.checker.first_contact(facing) is None
    if home_bad and face_ok and facing_clear:
        return ("IK starts from home, and from this home it finds a posture that collides; "
                "from a home turned to face the product it finds a clear one: try home: "
                f"{[round(float(v), 3) for v in facing]}")
    return "a home above and facing the product gives IK and the planner a better start"


def _png_uri(rgb: np.ndarray) -> str:
    ok, png = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR))
    assert ok
    return "data:image/png;base64," + base64.b64encode(png.tobytes()).decode()


def _views(cell: Any) -> dict[str, str]:
    """The arm at home as the work camera sees it, and from a corner of the cell."""
    camera = _png_uri(cell.camera.render().rgb)
    w, h = OVERVIEW["size"]
    view = p.computeViewMatrix(OVERVIEW["eye"], OVERVIEW["target"], (0, 0, 1),
                               physicsClientId=cell.cid)
    proj = p.computeProjectionMatrixFOV(50.0, w / h, 0.05, 10.0, physicsClientId=cell.cid)
    _, _, rgba, _, _ = p.getCameraImage(w, h, view, proj, renderer=p.ER_TINY_RENDERER,
                                        flags=p.ER_NO_SEGMENTATION_MASK,
                                        physicsClientId=cell.cid)
    overview = np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3]
    return {"camera": camera, "overview": _png_uri(overview)}
