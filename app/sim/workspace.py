"""Derived, not guessed: the tool-down workspace of an arm in its cell, a suggested home, and
what an unreachable point lies beyond.

The tool-down workspace is where inverse kinematics puts the cup tip with the cup pointing
straight down, on a grid of heights and radii in the robot's base frame along the direction
from the base to the product: per height, the nearest and farthest radius reached. It is what
limits a pick, whatever the reach of the tool point with the cup at any angle. Every function
takes a built cell (app.sim.cell.SimCell), whose arm, checker, camera and product it uses.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pybullet as p

from app.sim.arm import DOWN
from app.sim.collision import CLEARANCE
from app.sim.ik_goals import IK_TOL
from app.sim.world import DEPOSIT_RADIUS_M, TABLE_CENTRE_XY, TABLE_SIZE

STEP = 0.04  # m between the heights and the radii of the workspace's grid
REACH_PAST = 0.1  # m past the template's reach the grid goes
MAX_HIDDEN = 0.02  # fraction of the product (or marker) the arm may hide at home
# A suggested home: the cup this far above the product's top (m) and this fraction of the way
# from the base to the product's centre, tried in turn until one is reached, clear and out of
# the camera's view.
HOME_CLEARANCES = (0.25, 0.2, 0.3, 0.15, 0.35, 0.4, 0.1)
HOME_FRACTIONS = (0.5, 0.4, 0.6, 0.3, 0.7, 0.2)
# A suggested deposit: heights above the table (base frame) tried in turn, and the room kept
# under the largest part held there for the parts released before it.
DEPOSIT_HEIGHTS = (0.3, 0.35, 0.25, 0.4, 0.2, 0.45)
DEPOSIT_DROP = 0.15
HOME_RANDOM_STARTS = 12  # seeded random postures IK starts from, after home and home facing


def fmt(point: Any) -> str:
    """A point as messages write it: (x, y, z) in metres, three decimals."""
    return "(" + ", ".join(f"{float(v):.3f}" for v in point) + ")"


def product_centre(cell: Any) -> tuple[np.ndarray, float]:
    """The product's footprint centre on the table (world) and its top's height (world z)."""
    poses = [p.getBasePositionAndOrientation(b, physicsClientId=cell.cid)[0]
             for b in cell.scene.parts.values()]
    tops = []
    for body in cell.scene.parts.values():
        lo, hi = p.getAABB(body, physicsClientId=cell.cid)
        tops.append(hi[2])
    xy = np.mean([pt[:2] for pt in poses], axis=0)
    return np.array([xy[0], xy[1], 0.0]), float(max(tops))


def _azimuth(cell: Any) -> float:
    """The direction from the base to the product, in the base frame (radians)."""
    centre, _ = product_centre(cell)
    d = cell.template.to_base(centre)
    return math.atan2(float(d[1]), float(d[0]))


def _reached(arm: Any, world: np.ndarray, seed: np.ndarray | None) -> np.ndarray | None:
    """The joints that put the cup tip at `world` pointing down, or None."""
    if seed is not None:
        q, err = arm.ik(world, DOWN, seed=seed)
        if err <= IK_TOL:
            return q
    q, err = arm.ik(world, DOWN)
    return q if err <= IK_TOL else None


def tool_down_workspace(cell: Any, step: float = STEP, turn: float = 0.0) -> dict[str, Any]:
    """Where the cup reaches pointing straight down, along the direction of the product:
    {"frame": "base", "azimuth_deg", "step_m", "profile": [{"z", "r_min", "r_max"}] (one row
    per height reached), "height_band": [lowest, highest z], "radius_band": [nearest, farthest
    r], "table_z", "product": {"r", "top_z"}} in metres, in the robot's base frame; with
    `turn`, of the base turned so much (rad) about its vertical axis."""
    if turn:
        with moved_base(cell, None, turn):
            out = _workspace(cell, step, turn)
        out["turn_deg"] = round(math.degrees(turn), 1)
        return out
    return _workspace(cell, step, 0.0)


def _workspace(cell: Any, step: float, turn: float) -> dict[str, Any]:
    arm, t = cell.arm, cell.template
    azimuth = _azimuth(cell) - turn
    c, s = math.cos(azimuth), math.sin(azimuth)
    turned = t
    if turn:
        r, pitch, yaw = t.base_pose.rpy
        turned = t.model_copy(update={"base_pose": t.base_pose.model_copy(
            update={"rpy": (r, pitch, yaw + turn)})})
    table_z = float(t.to_base(np.append(np.asarray(t.base_pose.xyz[:2]), 0.0))[2])
    top = table_z + t.reach + step
    heights = np.round(np.arange(table_z, top, step), 4)
    # Out to 10 cm past the template's reach, as far as the action module's rules accept.
    radii = np.round(np.arange(step, t.reach + REACH_PAST + step / 2, step), 4)
    below: dict[float, np.ndarray] = {}  # the row below's solutions by radius, as seeds
    profile = []
    with arm.probing():
        for z in heights:  # from the table up; the band is taken as one piece, as is a row
            row: dict[float, np.ndarray] = {}
            seed, misses = None, 0
            for r in radii:
                world = turned.to_world((r * c, r * s, z))
                start = seed if seed is not None else below.get(float(r))
                q = _reached(arm, world, start)
                if q is not None:
                    row[float(r)] = q
                    misses = 0
                elif row:
                    misses += 1
                    if misses == 2:  # past the row's far edge
                        break
                seed = q
            if row:
                profile.append({"z": float(z), "r_min": min(row), "r_max": max(row)})
            elif profile:  # above the band's top
                break
            below = row
    centre, top_world = product_centre(cell)
    pc = t.to_base(centre)
    out: dict[str, Any] = {
        "frame": "base", "tool": "down", "azimuth_deg": round(math.degrees(azimuth), 1),
        "step_m": step, "profile": profile, "table_z": round(table_z, 4),
        "product": {"r": round(math.hypot(pc[0], pc[1]), 3),
                    "top_z": round(float(t.to_base((*centre[:2], top_world))[2]), 3)}}
    if profile:
        out["height_band"] = [profile[0]["z"], profile[-1]["z"]]
        out["radius_band"] = [min(x["r_min"] for x in profile),
                              max(x["r_max"] for x in profile)]
    else:
        out["height_band"] = out["radius_band"] = None
    return out


def radius_at(workspace: dict[str, Any], z: float) -> tuple[float, float] | None:
    """The radii reached at height z (base frame): the rows either side, the narrower of the
    two; None outside the height band."""
    rows = workspace["profile"]
    if not rows:
        return None
    step = workspace["step_m"]
    near = [x for x in rows if abs(x["z"] - z) <= step + 1e-9]
    if not near:
        return None
    return max(x["r_min"] for x in near), min(x["r_max"] for x in near)


def locate(workspace: dict[str, Any], point_base: Any) -> dict[str, Any]:
    """Where a point (base frame) lies against the tool-down workspace: {"cause": "height" |
    "radius" | None, "r", "z", "detail", and for a cause "by" (metres past the edge),
    "direction"}."""
    r = math.hypot(float(point_base[0]), float(point_base[1]))
    z = float(point_base[2])
    out: dict[str, Any] = {"r": round(r, 3), "z": round(z, 3), "cause": None}
    band = workspace.get("height_band")
    step = workspace["step_m"]
    if band is None:
        return {**out, "cause": "height", "by": None, "direction": "none",
                "detail": "the cup reaches no point pointing straight down"}
    lo, hi = band
    if z > hi + step / 2:
        return {**out, "cause": "height", "by": round(z - hi, 3), "direction": "too_high",
                "detail": f"{z:.2f} m up, above the {hi:.2f} m the cup reaches pointing down "
                          f"at any radius (its tool-down heights are {lo:.2f}..{hi:.2f} m)"}
    if z < lo - step / 2:
        return {**out, "cause": "height", "by": round(lo - z, 3), "direction": "too_low",
                "detail": f"{z:.2f} m up, below the {lo:.2f} m the cup reaches pointing down "
                          f"(its tool-down heights are {lo:.2f}..{hi:.2f} m)"}
    radii = radius_at(workspace, z)
    if radii is None:
        return out
    r_min, r_max = radii
    if r > r_max + step / 2:
        return {**out, "cause": "radius", "by": round(r - r_max, 3), "direction": "too_far",
                "detail": f"{r:.2f} m out, beyond the {r_max:.2f} m the cup reaches pointing "
                          f"down at {z:.2f} m up"}
    if r < r_min - step / 2:
        return {**out, "cause": "radius", "by": round(r_min - r, 3), "direction": "too_near",
                "detail": f"{r:.2f} m out, nearer the base than the {r_min:.2f} m the cup "
                          f"reaches pointing down at {z:.2f} m up"}
    return {**out, "detail": f"{r:.2f} m out and {z:.2f} m up, inside the tool-down "
                             f"workspace ({r_min:.2f}..{r_max:.2f} m out at that height)"}


@contextmanager
def moved_base(cell: Any, shift: np.ndarray | None = None, turn: float = 0.0) -> Iterator[None]:
    """The arm's base moved by `shift` (world) and turned by `turn` (rad) about its vertical
    axis inside the block, as a template with that base_pose would stand; put back after."""
    arm, cid = cell.arm, cell.cid
    pos, quat = p.getBasePositionAndOrientation(arm.body, physicsClientId=cid)
    turned = p.multiplyTransforms((0, 0, 0), p.getQuaternionFromEuler((0, 0, turn)),
                                  (0, 0, 0), quat)[1]
    # The base link's inertial frame may sit off its origin: turn that offset with it.
    origin = np.asarray(cell.template.base_pose.xyz, float)
    offset = np.asarray(pos) - origin
    c, s = math.cos(turn), math.sin(turn)
    offset = np.array([c * offset[0] - s * offset[1], s * offset[0] + c * offset[1], offset[2]])
    moved = origin + offset + (np.zeros(3) if shift is None else shift)
    p.resetBasePositionAndOrientation(arm.body, tuple(moved), turned, physicsClientId=cid)
    try:
        yield
    finally:
        p.resetBasePositionAndOrientation(arm.body, pos, quat, physicsClientId=cid)
        cell.cup.follow()


# What a moved base must keep clear of: each product's footprint at each placement, as
# (centre xy, half extents along its axes, yaw, top z) in the world frame.
Footprint = tuple[tuple[float, float], tuple[float, float], float, float]


def base_clear_of(cell: Any, shift: np.ndarray, turn: float,
                  footprints: list[Footprint]) -> bool:
    """Whether the robot's standing part (the base and the links before the first arm joint),
    moved so, keeps CLEARANCE from every product footprint it overlaps in height."""
    arm, cid = cell.arm, cell.cid
    standing = [-1, *range(0, arm.joints[0])]
    with moved_base(cell, shift, turn):
        boxes = [p.getAABB(arm.body, k, physicsClientId=cid) for k in standing]
    for lo, hi in boxes:
        centre = (np.asarray(lo[:2]) + np.asarray(hi[:2])) / 2
        radius = float(np.linalg.norm(np.asarray(hi[:2]) - np.asarray(lo[:2]))) / 2
        for (cx, cy), (hx, hy), yaw, top in footprints:
            if lo[2] > top:
                continue
            c, s = math.cos(-yaw), math.sin(-yaw)
            dx, dy = centre[0] - cx, centre[1] - cy
            lx, ly = abs(c * dx - s * dy), abs(s * dx + c * dy)
            gap = math.hypot(max(0.0, lx - hx), max(0.0, ly - hy))
            if gap < radius + CLEARANCE:
                return False
    return True


def reachable_after(cell: Any, points_world: list[np.ndarray], base_shift: np.ndarray,
                    clear_points: list[np.ndarray] = (), turn: float = 0.0,
                    footprints: list[Footprint] = (),
                    held: tuple[float, float, float] | None = None) -> bool:
    """Whether, with the arm's base moved by `base_shift` (world) and turned by `turn` (rad)
    about its vertical axis, its standing part clear of every product footprint, the cup
    reaches every point pointing down, and reaches each of `clear_points` in a posture clear
    of the cell and of the arm itself (holding a part of size `held` clear of the arm, when
    given): the solver and the collision checker run again on the moved arm."""
    arm, checker = cell.arm, cell.checker
    if (base_shift.any() or turn) and not base_clear_of(cell, base_shift, turn,
                                                        list(footprints)):
        return False
    checker.obstacles = cell.motion._obstacles()
    with moved_base(cell, base_shift, turn), arm.probing():
        for pt in points_world:
            if _reached(arm, np.asarray(pt, float), None) is None:
                return False
        for pt in clear_points:
            q = _reached(arm, np.asarray(pt, float), None)
            if q is None:
                return False
            with checker.checking():
                if checker.first_contact(q) is not None:
                    return False
            if held is not None and held_clear(cell, q, held) is not None:
                return False
    return True


def _segmentation(cell: Any) -> np.ndarray:
    s = cell.camera.spec
    _, _, _, _, seg = p.getCameraImage(s.width, s.height, cell.camera.view, cell.camera.proj,
                                       renderer=p.ER_TINY_RENDERER, physicsClientId=cell.cid)
    return np.asarray(seg, dtype=np.int64).reshape(s.height, s.width) & ((1 << 24) - 1)


def hidden_at(cell: Any, q: np.ndarray, bare: np.ndarray | None = None) -> dict[str, float]:
    """The fraction of the product and of the marker the arm at q hides from the work camera
    (`bare`: the segmentation without the arm, when known)."""
    arm = cell.arm
    watched = {"product": list(cell.scene.parts.values()), "marker": [cell.marker]}
    if bare is None:
        bare = without_arm(cell)
    with arm.probing():
        arm.set(q)
        cell.cup.follow()
        seen_now = _segmentation(cell)
    cell.cup.follow()
    out = {}
    for what, bodies in watched.items():
        seen = np.isin(bare, bodies)
        still = np.isin(seen_now, bodies) & seen
        out[what] = round(1.0 - still.sum() / max(1, seen.sum()), 3)
    return out


def without_arm(cell: Any) -> np.ndarray:
    """What the work camera sees with the arm out of the cell."""
    cid, arm = cell.cid, cell.arm
    pos, quat = p.getBasePositionAndOrientation(arm.body, physicsClientId=cid)
    p.resetBasePositionAndOrientation(arm.body, (50.0, 50.0, 0.0), quat, physicsClientId=cid)
    cell.cup.follow()
    try:
        return _segmentation(cell)
    finally:
        p.resetBasePositionAndOrientation(arm.body, pos, quat, physicsClientId=cid)
        cell.cup.follow()


def _part_tops(cell: Any) -> list[np.ndarray]:
    """Above each part's top centre (world), where a pick's descent ends: 2 cm above whatever
    is highest there (a part under the lid is reached once the lid is gone)."""
    boxes = [p.getAABB(b, physicsClientId=cell.cid) for b in cell.scene.parts.values()]
    out = []
    for lo, hi in boxes:
        x, y = (lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2
        top = max(b[1][2] for b in boxes
                  if b[0][0] <= x <= b[1][0] and b[0][1] <= y <= b[1][1])
        point = np.array([x, y, top + 0.02])
        if not any(np.allclose(point, o) for o in out):
            out.append(point)
    return out


def _works_from(cell: Any, q: np.ndarray, tops: list[np.ndarray]) -> str | None:
    """Whether IK started from q finds clear postures above each part and at the end of its
    descent, as a pick from this home would; what collides, or None."""
    arm, checker = cell.arm, cell.checker
    for top in tops:
        above = top + np.array([0.0, 0.0, 0.1])
        q_above, err = arm.ik(above, DOWN, seed=q)
        if err > IK_TOL:
            return f"IK from it does not reach {fmt(above)} (world)"
        q_low, err = arm.ik(top, DOWN, seed=q_above, nullspace=False)
        if err > IK_TOL:
            return f"IK from it does not reach {fmt(top)} (world)"
        for config, where in ((q_above, above), (q_low, top)):
            with checker.checking():
                contact = checker.first_contact(config)
            if contact is not None:
                return f"the posture IK finds from it for {fmt(where)} (world): {contact}"
    return None


def suggest_home(cell: Any) -> dict[str, Any]:
    """A home with the cup straight down, on the way from the base to the product and above
    it, clear of the cell and of the arm, hiding neither product nor marker from the camera,
    and from which IK finds clear postures above every part and down to it (a straight
    descent follows IK from the posture above, unplanned): {"home", "ok",
    "tool_point_world", "detail"}. Candidates are tried in turn from a few starting postures
    (home, home facing the product, and seeded random ones); the first that passes every
    check wins; without one, the first reached and clear is returned with what it fails."""
    arm, t, checker = cell.arm, cell.template, cell.checker
    base = np.asarray(t.base_pose.xyz, float)
    centre, top = product_centre(cell)
    to = centre[:2] - base[:2]
    distance = float(np.linalg.norm(to))
    checker.obstacles = cell.motion._obstacles()
    bare = without_arm(cell)
    tops = _part_tops(cell)
    rng = np.random.default_rng(0)
    starts = [arm.home, arm.facing(centre),
              *rng.uniform(arm.lower, arm.upper, (HOME_RANDOM_STARTS, len(arm.joints)))]
    fallback = None
    with arm.probing():
        for clearance in HOME_CLEARANCES:
            for fraction in HOME_FRACTIONS:
                xy = base[:2] + to * fraction
                point = np.array([xy[0], xy[1], top + clearance])
                for start in starts:
                    q, err = arm.ik(point, DOWN, seed=start)
                    if err > IK_TOL:
                        continue
                    with checker.checking():
                        contact = checker.first_contact(q)
                    if contact is not None:
                        continue
                    why = _works_from(cell, q, tops)
                    if why is None:
                        hidden = hidden_at(cell, q, bare)
                        if max(hidden.values()) <= MAX_HIDDEN:
                            return {"home": [round(float(v), 3) for v in q], "ok": True,
                                    "tool_point_world": [round(float(v), 3) for v in point],
                                    "detail": _home_text(clearance, fraction, distance, point,
                                                         hidden)}
                        why = (f"the arm hides {hidden['product']:.0%} of the product and "
                               f"{hidden['marker']:.0%} of the marker")
                    fallback = fallback or (q, point, f"at {fmt(point)} (world) {why}")
    if fallback is None:
        return {"home": [round(float(v), 3) for v in arm.home], "ok": False,
                "tool_point_world": None,
                "detail": "no point above the product between it and the base is reached "
                          "clear of the cell with the cup pointing down"}
    q, point, why = fallback
    return {"home": [round(float(v), 3) for v in q], "ok": False,
            "tool_point_world": [round(float(v), 3) for v in point],
            "detail": f"no candidate passed every check; the first reached and clear: {why}"}


def _home_text(clearance: float, fraction: float, distance: float, point: np.ndarray,
               hidden: dict[str, float]) -> str:
    return (f"the cup straight down {clearance:.2f} m above the product's top, {fraction:.0%} "
            f"of the {distance:.2f} m from the base to the product: at {fmt(point)} (world); "
            "clear of the cell and of the arm, IK from it finds clear postures above every "
            f"part and down to it, and it hides {hidden['product']:.0%} of the product and "
            f"{hidden['marker']:.0%} of the marker")


def end_effector(arm: Any) -> set[int]:
    """The links the last arm joint moves rigidly with the cup (the hand): the planner ignores
    what the held part touches of them at the grip, and so does the deposit's check."""
    last = arm.joints[-1]
    out = {last}
    for j in range(last + 1, arm.num_links):
        info = p.getJointInfo(arm.body, j, physicsClientId=arm.cid)
        if info[16] in out:
            out.add(j)
    return out


def held_clear(cell: Any, q: np.ndarray, size: tuple[float, float, float]) -> str | None:
    """Whether a part of `size` held under the cup at q keeps clear of the arm and the table;
    what it touches, or None."""
    arm, cid = cell.arm, cell.cid
    half = [v / 2 for v in size]
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
    box = p.createMultiBody(0.0, shape, physicsClientId=cid)
    try:
        with arm.probing():
            arm.set(q)
            tip = arm.tool_point()
            p.resetBasePositionAndOrientation(box, (tip[0], tip[1], tip[2] - half[2] - 0.002),
                                              (0, 0, 0, 1), physicsClientId=cid)
            hand = end_effector(arm)
            for body, what in ((arm.body, "the arm"), (cell.scene.table, "the table")):
                near = p.getClosestPoints(box, body, 0.01, physicsClientId=cid)
                if body == arm.body:  # the hand holds the part as at the grip: not a contact
                    near = [pt for pt in near if pt[4] not in hand]
                if near:
                    name = (cell.checker.links.get(near[0][4], near[0][4])
                            if body == arm.body else "")
                    return f"the held part touches {what}{f' (link {name!r})' if name else ''}"
    finally:
        p.removeBody(box, physicsClientId=cid)
    return None


def largest_part(products: Any) -> tuple[float, float, float]:
    """The largest removable part's size among `products` (by footprint)."""
    parts = [pt for product in products for pt in product.parts if pt.rests_on]
    if not parts:
        return (0.05, 0.05, 0.02)
    best = max(parts, key=lambda pt: pt.size[0] * pt.size[1])
    return tuple(float(v) for v in best.size)  # type: ignore[return-value]


def _corners_xy(cell: Any, body: int) -> list[tuple[float, float]]:
    lo, hi = p.getAABB(body, physicsClientId=cell.cid)
    return [(lo[0], lo[1]), (lo[0], hi[1]), (hi[0], lo[1]), (hi[0], hi[1])]


def on_table(world: Any, margin: float) -> bool:
    """Whether a point lies over the table, `margin` m inside its edge."""
    (cx, cy), hx, hy = TABLE_CENTRE_XY, TABLE_SIZE[0] / 2 - margin, TABLE_SIZE[1] / 2 - margin
    return abs(world[0] - cx) <= hx and abs(world[1] - cy) <= hy


def suggest_deposit(cell: Any, workspace: dict[str, Any],
                    largest: tuple[float, float, float]) -> dict[str, Any] | None:
    """A deposit (base frame) the cup reaches straight down holding the largest part clear of
    the arm and the table, behind or beside the base, far enough from the product that a part
    there counts as removed, and with its tray clear of the base: {"deposit", "world",
    "detail"}, or None."""
    arm, t, checker = cell.arm, cell.template, cell.checker
    base = np.asarray(t.base_pose.xyz, float)
    centre, _ = product_centre(cell)
    azimuth = math.radians(workspace["azimuth_deg"])
    tray = t.tray_size / 2 * math.sqrt(2)
    # A part within DEPOSIT_RADIUS_M of the deposit counts as removed: the product's farthest
    # corner must lie beyond it.
    reach_out = max(math.dist(centre[:2], (x, y)) for b in cell.scene.parts.values()
                    for x, y in _corners_xy(cell, b))
    checker.obstacles = [b for b in cell.motion._obstacles() if b != cell.scene.tray]
    with arm.probing():
        for turn in (math.pi, math.pi / 2, -math.pi / 2, 3 * math.pi / 4, -3 * math.pi / 4):
            a = azimuth + turn
            for z in DEPOSIT_HEIGHTS:
                if z - largest[2] < DEPOSIT_DROP:  # room under the held part for a pile
                    continue
                radii = radius_at(workspace, z)
                if radii is None:
                    continue
                span = np.arange(radii[1] - 0.04, max(radii[0], tray + 0.1), -0.04)
                for r in sorted(span, key=lambda v: abs(v - 0.7 * radii[1])):  # mid-reach first
                    point_base = (r * math.cos(a), r * math.sin(a), z)
                    world = t.to_world(point_base)
                    if not on_table(world, t.tray_size / 2 + 0.05):
                        continue
                    if (math.dist(world[:2], centre[:2]) < DEPOSIT_RADIUS_M + reach_out
                            + 0.02
                            or math.dist(world[:2], base[:2]) < tray + 0.1):
                        continue
                    q = _reached(arm, world, None)
                    if q is None:
                        continue
                    with checker.checking():
                        contact = checker.first_contact(q)
                    if contact is not None or held_clear(cell, q, largest) is not None:
                        continue
                    deposit = [round(float(v), 3) for v in point_base]
                    return {"deposit": deposit, "world": [round(float(v), 3) for v in world],
                            "detail": f"reached straight down at {deposit} (base frame), "
                                      f"{fmt(world)} in the world frame, holding a "
                                      f"{largest[0]:.2f} x {largest[1]:.2f} m part clear of the "
                                      "arm"}
    return None


__all__ = ["HOME_CLEARANCES", "STEP", "end_effector", "fmt", "hidden_at", "largest_part", "locate",
           "reachable_after", "suggest_deposit", "suggest_home", "tool_down_workspace"]
