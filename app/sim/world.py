"""The static work cell: table, deposit tray, product support, the product's parts as boxes,
and a randomised cell's table texture and distractors (drawn in app.sim.appearance and
app.sim.clutter)."""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
import pybullet as p

from app.sim.appearance import TableLook
from app.sim.clutter import ClutterItem
from app.sim.marker import CACHE_DIR, _write_atomic
from app.sim.products import TOUCH_TOL, PartSpec, ProductSpec
from app.vision.colors import COLOR_RGB

# World frame: table top at z = 0, z up, metres.
DEPOSIT_WORLD = (0.0, 0.7, 0.5)  # parts are released here and fall into the tray below
DEPOSIT_RADIUS_M = 0.3  # a part this near the deposit (in x, y) has been taken off the product


def in_deposit(xy: Sequence[float], deposit_world: Sequence[float]) -> bool:
    """Whether a point on the table (x, y) is in the deposit's reach, off the product."""
    return math.dist(xy[:2], deposit_world[:2]) <= DEPOSIT_RADIUS_M
PRODUCT_ORIGIN = (0.0, -0.5, 0.0)  # nominal product frame origin; a placement offsets it
TABLE_SIZE = (2.4, 2.4, 0.05)
TRAY_INNER = 0.40  # square inside, metres: larger than any part so a dropped part stays in
TRAY_WALL = (0.01, 0.04)  # thickness, height

# Neutral colours chosen outside every HSV range of app.vision.colors, so that perception never
# mistakes the table, the support or the tray for a part.
TABLE_RGB = (225, 215, 190)
WOOD_RGB = (170, 150, 120)

FRICTION = 0.8


def rgba(rgb: tuple[int, int, int]) -> list[float]:
    """An 8-bit RGB colour as pybullet's RGBA floats."""
    return [c / 255.0 for c in rgb] + [1.0]


def add_box(cid: int, half: tuple[float, float, float], pos: tuple[float, float, float],
            rgb: tuple[int, int, int], *, mass: float = 0.0,
            quat: tuple[float, float, float, float] = (0, 0, 0, 1)) -> int:
    """A box body (static when mass is 0) with a sensible friction."""
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=rgba(rgb),
                              physicsClientId=cid)
    body = p.createMultiBody(mass, col, vis, basePosition=pos, baseOrientation=quat,
                             physicsClientId=cid)
    p.changeDynamics(body, -1, lateralFriction=FRICTION, restitution=0.0, physicsClientId=cid)
    if mass > 0.0:
        # A part at rest sleeps: stepping a sleeping stack is 3-4x cheaper. Contact with
        # anything moving (the arm, a falling part) wakes it; teleports call wake().
        p.changeDynamics(body, -1, activationState=p.ACTIVATION_STATE_ENABLE_SLEEPING,
                         physicsClientId=cid)
    return body


SKIRT_WALL = 0.004  # m: the thinnest skirt wall
SKIRT_CLEAR = 0.003  # m sideways between a skirt and the parts it hides
SKIRT_GAP = 0.002  # m under a skirt: the part rests on its supports alone, never on the skirt

Wall = tuple[tuple[float, float, float], tuple[float, float, float]]  # half extents, offset


def skirt_walls(product: ProductSpec, part_id: str) -> list[Wall]:
    """Four walls hanging from a part, in its own frame, that hide what lies under it.

    What it hides: every other non-base part under its footprint. Each wall's inner face
    stands SKIRT_CLEAR outside those parts' outline; its outer face is flush with the part's
    edge where the overhang leaves room for SKIRT_WALL, else SKIRT_WALL further out (beyond the
    edge; its top then at the part's top). The walls reach down to SKIRT_GAP above the top of
    what the hidden parts stand on (the case's top), so a lid as wide as the case hangs its
    skirt over the case's rim, never into it. Empty when nothing lies under the part.
    ValueError when a wall would cut into another part.
    """
    extent = {q.id: _extent(q) for q in product.parts}
    plo, phi = extent[part_id]
    hidden = [extent[q.id] for q in product.parts if q.id != part_id and q.rests_on
              and extent[q.id][1][2] <= plo[2] + TOUCH_TOL
              and all(min(phi[k], extent[q.id][1][k]) > max(plo[k], extent[q.id][0][k])
                      for k in (0, 1))]
    if not hidden:
        return []
    lo = np.min([e[0] for e in hidden], axis=0)[:2] - SKIRT_CLEAR
    hi = np.max([e[1] for e in hidden], axis=0)[:2] + SKIRT_CLEAR
    bottom = min(e[0][2] for e in hidden) + SKIRT_GAP  # the hidden parts' floor, plus a gap
    outer_lo = np.minimum(plo[:2], lo - SKIRT_WALL)  # flush with the edge, or out if it must
    outer_hi = np.maximum(phi[:2], hi + SKIRT_WALL)
    boxes = []
    for k in (0, 1):
        for inner, outer in ((lo[k], outer_lo[k]), (hi[k], outer_hi[k])):
            beyond = outer < plo[k] - 1e-9 or outer > phi[k] + 1e-9
            top = phi[2] if beyond else plo[2]
            box_lo, box_hi = outer_lo.copy(), outer_hi.copy()  # spans the whole other side
            box_lo[k], box_hi[k] = min(inner, outer), max(inner, outer)
            boxes.append(((*box_lo, bottom), (*box_hi, top)))
    for other in product.parts:
        if other.id == part_id:
            continue
        olo, ohi = extent[other.id]
        for blo, bhi in boxes:
            if all(min(bhi[k], ohi[k]) - max(blo[k], olo[k]) > 1e-6 for k in range(3)):
                raise ValueError(f"a skirt on {part_id} would cut into {other.id}")
    centre = np.asarray(product.part(part_id).position)
    return [(tuple(float(v) for v in (np.subtract(bhi, blo) / 2)),
             tuple(float(v) for v in (np.add(bhi, blo) / 2 - centre))) for blo, bhi in boxes]


def _extent(part: PartSpec) -> tuple[np.ndarray, np.ndarray]:
    """A part's corners (lowest, highest) in the product frame."""
    half = np.divide(part.size, 2)
    return np.subtract(part.position, half), np.add(part.position, half)


def add_skirted_box(cid: int, half: tuple[float, float, float], walls: list[Wall],
                    pos: Sequence[float], rgb: tuple[int, int, int], *, mass: float,
                    quat: Sequence[float] = (0, 0, 0, 1)) -> int:
    """A box and its skirt walls (skirt_walls) as one rigid body of one colour, its frame and
    centre of mass at the box's centre, as add_box's part would have."""
    body = _boxes_body(cid, [half, *(h for h, _ in walls)],
                       [(0.0, 0.0, 0.0), *(o for _, o in walls)], rgb, pos, mass=mass, quat=quat)
    p.changeDynamics(body, -1, activationState=p.ACTIVATION_STATE_ENABLE_SLEEPING,
                     physicsClientId=cid)  # sleeps at rest, as add_box's parts do
    return body


def _boxes_body(cid: int, halves: list, offsets: list, rgb: tuple[int, int, int],
                pos: Sequence[float], *, mass: float = 0.0,
                quat: Sequence[float] = (0, 0, 0, 1)) -> int:
    """Boxes at offsets from one frame as one rigid body of one colour."""
    n = len(halves)
    col = p.createCollisionShapeArray([p.GEOM_BOX] * n, halfExtents=halves,
                                      collisionFramePositions=offsets, physicsClientId=cid)
    vis = p.createVisualShapeArray([p.GEOM_BOX] * n, halfExtents=halves,
                                   visualFramePositions=offsets, rgbaColors=[rgba(rgb)] * n,
                                   physicsClientId=cid)
    body = p.createMultiBody(mass, col, vis, basePosition=pos, baseOrientation=quat,
                             physicsClientId=cid)
    p.changeDynamics(body, -1, lateralFriction=FRICTION, restitution=0.0, physicsClientId=cid)
    return body


def wake(cid: int, bodies: list[int]) -> None:
    """Wake sleeping parts that were moved by hand (a reset pose does not wake a body)."""
    for body in bodies:
        p.changeDynamics(body, -1, activationState=p.ACTIVATION_STATE_WAKE_UP,
                         physicsClientId=cid)


@dataclass
class Placement:
    """Where the product stands: offset from PRODUCT_ORIGIN, support height z, yaw (rad)."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    yaw: float = 0.0

    @classmethod
    def from_dict(cls, data: dict | None) -> Placement:
        """From the job's placement JSON {x, y, z, yaw}; missing keys are 0."""
        data = data or {}
        return cls(**{k: float(data.get(k, 0.0)) for k in ("x", "y", "z", "yaw")})


@dataclass
class Scene:
    """Body ids of everything in the cell except the robot."""

    table: int
    tray: int
    support: int | None
    parts: dict[str, int] = field(default_factory=dict)  # part id -> body id
    clutter: list[int] = field(default_factory=list)  # distractors: obstacles, never parts
    # part id -> metres around its top-face centre where the cup cannot seal (PartSpec's
    # no_seal_radius, or scene_options.no_seal)
    no_seal: dict[str, float] = field(default_factory=dict)
    # A tool changer's stand and the tools parked in it (app.sim.tool_changer), if any.
    tooling: list[int] = field(default_factory=list)

    @property
    def fixtures(self) -> list[int]:
        """Static obstacles: table, tray walls, support, clutter, a tool stand and its tools."""
        return ([self.table, self.tray] + ([self.support] if self.support is not None else [])
                + self.clutter + self.tooling)


TABLE_CENTRE_XY = (0.0, -0.2)


def add_table(cid: int) -> int:
    """A large static box whose top face is z = 0."""
    hx, hy, hz = (s / 2 for s in TABLE_SIZE)
    return add_box(cid, (hx, hy, hz), (*TABLE_CENTRE_XY, -hz), TABLE_RGB)


def table_corners() -> list[tuple[float, float, float]]:
    """The four corners of the table top in the world frame, counter-clockwise."""
    (cx, cy), hx, hy = TABLE_CENTRE_XY, TABLE_SIZE[0] / 2, TABLE_SIZE[1] / 2
    return [(cx - hx, cy - hy, 0.0), (cx + hx, cy - hy, 0.0), (cx + hx, cy + hy, 0.0),
            (cx - hx, cy + hy, 0.0)]


def add_tray(cid: int, xy: tuple[float, float], inner: float = TRAY_INNER) -> int:
    """Four low walls around the deposit, as one static body; the table is its floor."""
    t, h = TRAY_WALL
    half_len = inner / 2 + t
    off = inner / 2 + t / 2
    halves = [(t / 2, half_len, h / 2)] * 2 + [(half_len, t / 2, h / 2)] * 2
    offsets = [(-off, 0.0, h / 2), (off, 0.0, h / 2), (0.0, -off, h / 2), (0.0, off, h / 2)]
    return _boxes_body(cid, halves, offsets, WOOD_RGB, (xy[0], xy[1], 0.0))


def product_frame(placement: Placement) -> tuple[tuple[float, float, float], float]:
    """The product frame origin in the world (on top of the support) and its yaw."""
    ox, oy, oz = PRODUCT_ORIGIN
    return (ox + placement.x, oy + placement.y, oz + placement.z), placement.yaw


def add_support(cid: int, product: ProductSpec, placement: Placement) -> int | None:
    """A wooden block under the base part when the placement raises the product."""
    if placement.z <= 0.0:
        return None
    base = product.base
    (x, y, _), yaw = product_frame(placement)
    margin = 0.02
    c, s = math.cos(yaw), math.sin(yaw)
    cx = x + c * base.position[0] - s * base.position[1]
    cy = y + s * base.position[0] + c * base.position[1]
    half = (base.size[0] / 2 + margin, base.size[1] / 2 + margin, placement.z / 2)
    quat = p.getQuaternionFromEuler((0, 0, yaw))
    return add_box(cid, half, (cx, cy, placement.z / 2), WOOD_RGB, quat=quat)


def add_parts(cid: int, product: ProductSpec, placement: Placement,
              colours: dict[str, tuple[int, int, int]] | None = None) -> dict[str, int]:
    """Every part as a dynamic box at its nominal pose, painted with its named colour (or the
    colour `colours` gives its id)."""
    colours = colours or {}
    (x, y, z), yaw = product_frame(placement)
    c, s = math.cos(yaw), math.sin(yaw)
    quat = p.getQuaternionFromEuler((0, 0, yaw))
    bodies: dict[str, int] = {}
    for part in product.parts:
        px, py, pz = part.position
        pos = (x + c * px - s * py, y + s * px + c * py, z + pz)
        half = tuple(d / 2 for d in part.size)
        rgb = colours.get(part.id, COLOR_RGB[part.color])
        bodies[part.id] = add_box(cid, half, pos, rgb, mass=part.mass, quat=quat)
    return bodies


_TOP_LIFT = 0.0002  # the textured table top above the table box, below the marker (0.5 mm)
_TOP_GRID = 24  # cells per side: TinyRenderer's affine UVs stay true on 10 cm cells


def _plane_obj(sx: float, sy: float, cells: int) -> str:
    """A rectangle sx x sy metres facing +z as cells x cells quads, UVs 0..1 over it."""
    n = cells + 1
    lines = [f"# table top {sx} x {sy} m, {cells}x{cells} cells"]
    lines += [f"v {sx * (i / cells - 0.5):.6f} {sy * (j / cells - 0.5):.6f} 0"
              for j in range(n) for i in range(n)]
    lines += [f"vt {i / cells:.6f} {j / cells:.6f}" for j in range(n) for i in range(n)]
    lines.append("vn 0 0 1")
    for j in range(cells):
        for i in range(cells):
            a, b = j * n + i + 1, j * n + i + 2
            c, d = a + n, b + n
            lines += [f"f {a}/{a}/1 {b}/{b}/1 {d}/{d}/1", f"f {a}/{a}/1 {d}/{d}/1 {c}/{c}/1"]
    return "\n".join(lines) + "\n"


def dress_table(cid: int, table: int, look: TableLook | None) -> int | None:
    """Lay a tinted (and maybe textured) top on the table, visual only; returns its body id.

    The top replaces the box's top face, so the box is no longer drawn (alpha 0; it keeps
    the tint's colour, which the 3D view reads): the table fills most of the image and is
    about two thirds of a frame's render time, which drawing both would double.
    """
    if look is None:
        return None
    p.changeVisualShape(table, -1, rgbaColor=[*rgba(look.rgb)[:3], 0.0], physicsClientId=cid)
    obj = CACHE_DIR / f"table_top_{TABLE_SIZE[0]:.2f}x{TABLE_SIZE[1]:.2f}_{_TOP_GRID}.obj"
    if not obj.is_file():
        CACHE_DIR.mkdir(parents=True, exist_ok=True)
        _write_atomic(obj, _plane_obj(TABLE_SIZE[0], TABLE_SIZE[1], _TOP_GRID).encode())
    vis = p.createVisualShape(p.GEOM_MESH, fileName=str(obj), physicsClientId=cid)
    top = p.createMultiBody(0.0, -1, vis, basePosition=(*TABLE_CENTRE_XY, _TOP_LIFT),
                            physicsClientId=cid)
    if look.texture is None:
        p.changeVisualShape(top, -1, rgbaColor=rgba(look.rgb), physicsClientId=cid)
        return top
    ok, png = cv2.imencode(".png", cv2.cvtColor(look.texture, cv2.COLOR_RGB2BGR))
    assert ok, "PNG encoding of the table texture failed"
    data = png.tobytes()
    tex_path = CACHE_DIR / f"table_{hashlib.sha256(data).hexdigest()[:16]}.png"
    if not tex_path.is_file():  # one file per distinct texture, shared by the workers
        _write_atomic(tex_path, data)
    texture = p.loadTexture(str(tex_path), physicsClientId=cid)
    p.changeVisualShape(top, -1, textureUniqueId=texture, rgbaColor=(1, 1, 1, 1),
                        physicsClientId=cid)
    return top


def add_clutter(cid: int, items: list[ClutterItem]) -> list[int]:
    """The distractors as static boxes (obstacles for the planner, never parts)."""
    return [add_box(cid, tuple(d / 2 for d in item.size), item.position, item.rgb,
                    quat=p.getQuaternionFromEuler((0.0, 0.0, item.yaw)))
            for item in items]


def footprint(product: ProductSpec, placement: Placement) -> tuple[np.ndarray, np.ndarray]:
    """The product's plan-view footprint: centre (x, y) in the world and half extents along
    its own axes (every part's outline, and the support's margin when raised)."""
    lo = np.min([np.subtract(pt.position[:2], np.divide(pt.size[:2], 2)) for pt in product.parts],
                axis=0)
    hi = np.max([np.add(pt.position[:2], np.divide(pt.size[:2], 2)) for pt in product.parts],
                axis=0)
    (x, y, _), yaw = product_frame(placement)
    c, s = math.cos(yaw), math.sin(yaw)
    mx, my = (lo + hi) / 2
    centre = np.array([x + c * mx - s * my, y + s * mx + c * my])
    return centre, (hi - lo) / 2 + (0.02 if placement.z > 0 else 0.0)
