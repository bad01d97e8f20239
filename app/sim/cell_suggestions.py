"""Derived, not guessed: a suggested home and a suggested deposit for an arm in its cell
(app.sim.cell.SimCell), each checked as a job would use it (IK, collisions, the camera's view,
the largest part held)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pybullet as p

from app.sim.arm import DOWN
from app.sim.ik_goals import IK_TOL
from app.sim.reach_checks import held_clear
from app.sim.workspace import fmt, product_centre, radius_at, reached
from app.sim.world import DEPOSIT_RADIUS_M, TABLE_CENTRE_XY, TABLE_SIZE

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
# Points in a row the cup does not reach down to before a direction is given up: an arm beside
# its base's axis (on a torso) reaches nothing behind it, and each miss costs a full IK search
# (the PR2 and the TIAGo Pro missed 217 and 161 in a row there, every other run under 3).
DEPOSIT_MISSES = 24
# The directions a deposit is sought in, from the product's (radians about the base's axis):
# behind the base first, then beside it.
DEPOSIT_TURNS = (math.pi, math.pi / 2, -math.pi / 2, 3 * math.pi / 4, -3 * math.pi / 4)
HOME_RANDOM_STARTS = 12  # seeded random postures IK starts from, after home and home facing
SEGMENTATION_SHRINK = 2  # the camera's width and height over the segmentation's


def segmentation(cell: Any) -> np.ndarray:
    """Which body each pixel of the work camera shows (-1: none), at half its resolution: what
    the arm hides is a fraction of a region, and a home search renders it a hundred times."""
    s = cell.camera.spec
    w, h = s.width // SEGMENTATION_SHRINK, s.height // SEGMENTATION_SHRINK
    _, _, _, _, seg = p.getCameraImage(w, h, cell.camera.view, cell.camera.proj,
                                       renderer=p.ER_TINY_RENDERER, physicsClientId=cell.cid)
    return np.asarray(seg, dtype=np.int64).reshape(h, w) & ((1 << 24) - 1)


def hidden_at(cell: Any, q: np.ndarray, bare: np.ndarray | None = None) -> dict[str, float]:
    """The fraction of the product and of the marker the arm at q hides from the work camera
    (`bare`: the segmentation without the arm, when known); what the camera does not see
    without the arm either cannot be hidden (a marker outside the image is its own check)."""
    arm = cell.arm
    watched = {"product": list(cell.scene.parts.values()), "marker": [cell.marker]}
    if bare is None:
        bare = without_arm(cell)
    with arm.probing():
        arm.set(q)
        cell.cup.follow()
        seen_now = segmentation(cell)
    cell.cup.follow()
    out = {}
    for what, bodies in watched.items():
        seen = np.isin(bare, bodies)
        still = np.isin(seen_now, bodies) & seen
        out[what] = round(1.0 - still.sum() / seen.sum(), 3) if seen.any() else 0.0
    return out


def without_arm(cell: Any) -> np.ndarray:
    """What the work camera sees with the arm out of the cell."""
    cid, arm = cell.cid, cell.arm
    pos, quat = p.getBasePositionAndOrientation(arm.body, physicsClientId=cid)
    p.resetBasePositionAndOrientation(arm.body, (50.0, 50.0, 0.0), quat, physicsClientId=cid)
    cell.cup.follow()
    try:
        return segmentation(cell)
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
    """A home with the cup straight down, on the way from the shoulder to the product and above
    it, clear of the cell and of the arm, hiding neither product nor marker from the camera,
    and from which IK finds clear postures above every part and down to it (a straight
    descent follows IK from the posture above, unplanned): {"home", "ok",
    "tool_point_world", "detail"}. Candidates are tried in turn from a few starting postures
    (home, home facing the product, and seeded random ones); the first that passes every
    check wins; without one, the first reached and clear is returned with what it fails."""
    arm, checker = cell.arm, cell.checker
    with arm.probing():  # the line to the product starts at the shoulder (beside a torso)
        arm.set(arm.home)
        base = arm.shoulder()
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
            f"of the {distance:.2f} m from the shoulder to the product: at {fmt(point)} (world); "
            "clear of the cell and of the arm, IK from it finds clear postures above every "
            f"part and down to it, and it hides {hidden['product']:.0%} of the product and "
            f"{hidden['marker']:.0%} of the marker")


def _corners_xy(cell: Any, body: int) -> list[tuple[float, float]]:
    lo, hi = p.getAABB(body, physicsClientId=cell.cid)
    return [(lo[0], lo[1]), (lo[0], hi[1]), (hi[0], lo[1]), (hi[0], hi[1])]


def on_table(world: Any, margin: float) -> bool:
    """Whether a point lies over the table, `margin` m inside its edge."""
    (cx, cy), hx, hy = TABLE_CENTRE_XY, TABLE_SIZE[0] / 2 - margin, TABLE_SIZE[1] / 2 - margin
    return abs(world[0] - cx) <= hx and abs(world[1] - cy) <= hy


def suggest_deposit(cell: Any, workspace: dict[str, Any],
                    largest: tuple[float, float, float],
                    refused: list[str] | None = None) -> dict[str, Any] | None:
    """A deposit (base frame) the cup reaches straight down holding the largest part clear of
    the arm and the table, behind or beside the base, far enough from the product that a part
    there counts as removed, and with its tray clear of the base: {"deposit", "world",
    "detail"}, or None. What ruled out each point the cup reached goes to `refused`."""
    arm, checker = cell.arm, cell.checker
    checker.obstacles = [*cell.motion._obstacles(), cell.scene.tray]
    azimuth = math.radians(workspace["azimuth_deg"])
    with arm.probing(), _tray_kept(cell):
        for turn in DEPOSIT_TURNS:
            misses = 0
            for point_base, world in _deposit_points(cell, workspace, largest, azimuth + turn):
                q = reached(arm, world, None)
                if q is None:
                    misses += 1
                    if misses >= DEPOSIT_MISSES:  # a direction the cup does not reach down
                        break
                    continue
                misses = 0
                _move_tray(cell, world)  # its walls clear of the robot too (a pedestal's feet)
                with checker.checking():
                    contact = checker.first_contact(q)
                held = held_clear(cell, q, largest) if contact is None else None
                if contact is not None or held is not None:
                    if refused is not None:
                        refused.append(held or f"the arm: {contact}")
                    continue
                deposit = [round(float(v), 3) for v in point_base]
                return {"deposit": deposit, "world": [round(float(v), 3) for v in world],
                        "detail": f"reached straight down at {deposit} (base frame), "
                                  f"{fmt(world)} in the world frame, holding a "
                                  f"{largest[0]:.2f} x {largest[1]:.2f} m part clear of the "
                                  "arm"}
    return None


@contextmanager
def _tray_kept(cell: Any) -> Iterator[None]:
    """Put the cell's tray back where it was after the deposit search moved it."""
    pos, orn = p.getBasePositionAndOrientation(cell.scene.tray, physicsClientId=cell.cid)
    try:
        yield
    finally:
        p.resetBasePositionAndOrientation(cell.scene.tray, pos, orn, physicsClientId=cell.cid)


def _move_tray(cell: Any, world: np.ndarray) -> None:
    """The tray around a deposit candidate (world frame), on the table as the cell lays it."""
    pos, orn = p.getBasePositionAndOrientation(cell.scene.tray, physicsClientId=cell.cid)
    p.resetBasePositionAndOrientation(cell.scene.tray, (float(world[0]), float(world[1]),
                                                        pos[2]), orn, physicsClientId=cell.cid)


def _deposit_points(cell: Any, workspace: dict[str, Any], largest: tuple[float, float, float],
                    a: float) -> Iterator[tuple[tuple[float, float, float], np.ndarray]]:
    """The deposit candidates in the direction `a` (base frame, radians), in the order they
    are tried: (base-frame point, world point), each over the table, clear of the base and
    far enough from the product."""
    t = cell.template
    base = np.asarray(t.base_pose.xyz, float)
    centre, _ = product_centre(cell)
    tray = t.tray_size / 2 * math.sqrt(2)
    # A part within DEPOSIT_RADIUS_M of the deposit counts as removed: the product's farthest
    # corner must lie beyond it.
    reach_out = max(math.dist(centre[:2], (x, y)) for b in cell.scene.parts.values()
                    for x, y in _corners_xy(cell, b))
    # Then the workspace's own rows, top down: a small arm, or one hung above the table,
    # reaches none of the fixed heights.
    heights = [*DEPOSIT_HEIGHTS, *sorted({row["z"] for row in workspace["profile"]},
                                         reverse=True)]
    for z in heights:
        if z - workspace["table_z"] - largest[2] < DEPOSIT_DROP:  # room for a pile
            continue
        radii = radius_at(workspace, z)
        if radii is None:
            continue
        # And half a grid step inside the far edge, tried last: a small arm's deposit far
        # enough from the product lies near the edge of its reach.
        span = [*np.arange(radii[1] - 0.04, max(radii[0], tray + 0.1), -0.04),
                radii[1] - 0.02]
        for r in sorted(span, key=lambda v: abs(v - 0.7 * radii[1])):  # mid-reach first
            point_base = (r * math.cos(a), r * math.sin(a), z)
            world = t.to_world(point_base)
            if not on_table(world, t.tray_size / 2 + 0.05):
                continue
            if (math.dist(world[:2], centre[:2]) < DEPOSIT_RADIUS_M + reach_out + 0.02
                    or math.dist(world[:2], base[:2]) < tray + 0.1):
                continue
            yield point_base, world


__all__ = ["HOME_CLEARANCES", "hidden_at", "suggest_deposit", "suggest_home"]
