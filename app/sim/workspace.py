"""Derived, not guessed: the tool-down workspace of an arm in its cell, and where a point lies
against it.

The tool-down workspace is where inverse kinematics puts the cup tip with the cup pointing
straight down, on a grid of heights and radii in the robot's base frame along the direction
from the base to the product: per height, the nearest and farthest radius reached. It is what
limits a pick, whatever the reach of the tool point with the cup at any angle. Every function
takes a built cell (app.sim.cell.SimCell), whose arm, checker, camera and product it uses.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pybullet as p

from app.sim.arm import DOWN
from app.sim.ik_goals import IK_TOL

STEP = 0.04  # m between the heights and the radii of the workspace's grid
REACH_PAST = 0.1  # m past the template's reach the grid goes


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


def reached(arm: Any, world: np.ndarray, seed: np.ndarray | None,
            search: bool = True) -> np.ndarray | None:
    """The joints that put the cup tip at `world` pointing down, or None: from `seed` first,
    then (with `search`) from every start IK knows; a point beyond the arm's span is not tried."""
    if arm.beyond_span(world):
        return None
    if seed is not None:
        q, err = arm.ik(world, DOWN, seed=seed)
        if err <= IK_TOL or not search:
            return q if err <= IK_TOL else None
    q, err = arm.ik(world, DOWN)
    return q if err <= IK_TOL else None


def tool_down_workspace(cell: Any, step: float = STEP, turn: float = 0.0) -> dict[str, Any]:
    """Where the cup reaches pointing straight down, along the direction of the product:
    {"frame": "base", "azimuth_deg", "step_m", "profile": [{"z", "r_min", "r_max"}] (one row
    per height reached), "height_band": [lowest, highest z], "radius_band": [nearest, farthest
    r], "table_z", "product": {"r", "top_z"}, "deposit": {"r", "z", "azimuth_deg"}} in metres,
    in the robot's base frame; with `turn`, of the base turned so much (rad) about its
    vertical axis."""
    if turn:
        with moved_base(cell, None, turn):
            out = _workspace(cell, step, turn)
        out["turn_deg"] = round(math.degrees(turn), 1)
        return out
    return _workspace(cell, step, 0.0)


def turned_workspace(cell: Any, degrees: float) -> dict[str, Any]:
    """The tool-down workspace of the base turned so far, kept on the cell (one per turn)."""
    kept = cell.__dict__.setdefault("_turned_workspaces", {})
    if degrees not in kept:
        kept[degrees] = tool_down_workspace(cell, turn=math.radians(degrees))
    return kept[degrees]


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
    profile = []
    below: dict[int, np.ndarray] = {}  # the row below's solutions by radius index
    with arm.probing():
        for z in heights:  # from the table up; the band is taken as one piece, as is a row
            def probe(i: int, seed: np.ndarray | None, search: bool, z: float = z):
                return reached(arm, turned.to_world((radii[i] * c, radii[i] * s, z)), seed,
                               search)
            row = _grown_row(probe, len(radii), below) if below else _scanned_row(
                probe, len(radii))
            if row:
                profile.append({"z": float(z), "r_min": float(radii[min(row)]),
                                "r_max": float(radii[max(row)])})
            elif profile:  # above the band's top
                break
            below = row
    centre, top_world = product_centre(cell)
    pc = t.to_base(centre)
    deposit = t.to_base(cell.deposit_world)
    out: dict[str, Any] = {
        "frame": "base", "tool": "down", "azimuth_deg": round(math.degrees(azimuth), 1),
        "step_m": step, "profile": profile, "table_z": round(table_z, 4),
        "product": {"r": round(math.hypot(pc[0], pc[1]), 3),
                    "top_z": round(float(t.to_base((*centre[:2], top_world))[2]), 3)},
        # The deposit as the side view draws it: its radius and height, and its own azimuth
        # (the profile is measured towards the product, not towards the deposit).
        "deposit": {"r": round(math.hypot(deposit[0], deposit[1]), 3),
                    "z": round(float(deposit[2]), 3),
                    "azimuth_deg": round(math.degrees(math.atan2(deposit[1], deposit[0])), 1)}}
    if profile:
        out["height_band"] = [profile[0]["z"], profile[-1]["z"]]
        out["radius_band"] = [min(x["r_min"] for x in profile),
                              max(x["r_max"] for x in profile)]
    else:
        out["height_band"] = out["radius_band"] = None
    return out


# A probe of the grid: the joints reaching radius index i of the row, from a seed and (with
# search) from every start IK knows; None when not reached.
Probe = Callable[[int, np.ndarray | None, bool], np.ndarray | None]


def _scanned_row(probe: Probe, n: int) -> dict[int, np.ndarray]:
    """A row with nothing below it, scanned outwards from the base with a full search at each
    radius (each seeded by the last reached), until two misses past its far edge."""
    row: dict[int, np.ndarray] = {}
    seed, misses = None, 0
    for i in range(n):
        q = probe(i, seed, True)
        if q is not None:
            row[i], misses = q, 0
        elif row:
            misses += 1
            if misses == 2:
                break
        seed = q
    return row


def _grown_row(probe: Probe, n: int, below: dict[int, np.ndarray]) -> dict[int, np.ndarray]:
    """A row grown from the row below: each of its radii seeded by the posture found there,
    one full search in its middle before the row is given up, then outwards both ways to two
    misses. A full search at every miss cost 15 times as much (0.13 s a miss: 16 starts) and
    widened 4 of the 101 rows of the five built-in arms by one step."""
    row = {i: q for i, q in ((i, probe(i, seed, False)) for i, seed in below.items())
           if q is not None}
    if not row:
        middle = sorted(below)[len(below) // 2]
        q = probe(middle, None, True)
        if q is None:
            return row
        row[middle] = q
    for direction in (-1, 1):
        i, misses = (min(row) if direction < 0 else max(row)), 0
        seed = row[i]
        while 0 <= i + direction < n and misses < 2:
            i += direction
            q = probe(i, seed, False)
            if q is not None:
                row[i], seed, misses = q, q, 0
            else:
                misses += 1
    return row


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
    heights = f"its tool-down heights are {lo:.2f}..{hi:.2f} m"
    past = _past_edge(out, "height", step, (
        (z - hi, "too_high", f"{z:.2f} m up, above the {hi:.2f} m the cup reaches pointing "
                             f"down at any radius ({heights})"),
        (lo - z, "too_low", f"{z:.2f} m up, below the {lo:.2f} m the cup reaches pointing "
                            f"down ({heights})")))
    radii = radius_at(workspace, z)
    if past is not None or radii is None:
        return past or out
    r_min, r_max = radii
    past = _past_edge(out, "radius", step, (
        (r - r_max, "too_far", f"{r:.2f} m out, beyond the {r_max:.2f} m the cup reaches "
                               f"pointing down at {z:.2f} m up"),
        (r_min - r, "too_near", f"{r:.2f} m out, nearer the base than the {r_min:.2f} m the "
                                f"cup reaches pointing down at {z:.2f} m up")))
    return past or {**out, "detail": f"{r:.2f} m out and {z:.2f} m up, inside the tool-down "
                                     f"workspace ({r_min:.2f}..{r_max:.2f} m out at that height)"}


def _past_edge(out: dict[str, Any], cause: str, step: float,
               edges: tuple[tuple[float, str, str], ...]) -> dict[str, Any] | None:
    """The first edge the point lies more than half a grid step beyond, as `locate` says it;
    None inside them all."""
    for by, direction, detail in edges:
        if by > step / 2:
            return {**out, "cause": cause, "by": round(by, 3), "direction": direction,
                    "detail": detail}
    return None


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



__all__ = ["STEP", "fmt", "locate", "moved_base", "product_centre", "radius_at", "reached",
           "tool_down_workspace", "turned_workspace"]
