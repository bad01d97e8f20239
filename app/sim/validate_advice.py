"""Advice from the cause: when points of the work are out of the arm's reach with the cup down,
whether height or radius is the cause (against the tool-down workspace of app.sim.workspace),
and which change of the template fixes every one of them, checked by running the solver again
with the change before it is suggested. Points in every sentence name their frame."""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

from app.sim.reach_checks import reachable_after
from app.sim.robot_urdf import derived
from app.sim.workspace import fmt, locate, turned_workspace

MARGIN = 0.03  # m beyond the workspace's edge a suggested move adds (the grid is 4 cm)
TRIES = (0.0, 0.03, 0.06, 0.1, 0.15)  # more margin, tried in turn until the solver agrees
TURNS = (180.0, 90.0, -90.0)  # degrees the base may turn about its vertical axis


def _base_change(cell: Any, shift: np.ndarray) -> str:
    """The template lines that move the base by `shift` (world), the marker kept in place."""
    t = cell.template
    moved = np.asarray(t.base_pose.xyz, float) + shift
    text = f"base_pose xyz {[round(float(v), 3) for v in moved]}"
    if "marker_to_base" not in derived(t):  # given by hand: it moves with the base
        moved_t = t.model_copy(update={"base_pose": t.base_pose.model_copy(
            update={"xyz": tuple(float(v) for v in moved)})})
        marker = moved_t.to_base(t.to_world((*t.marker_to_base[:2], 0.0)))
        text += (f" and marker_to_base [{marker[0]:.3f}, {marker[1]:.3f}, "
                 f"{t.marker_to_base[2]}] (the marker stays where it lies)")
    return text


def base_change(t: Any, shift: np.ndarray, turn: float = 0.0) -> dict[str, Any]:
    """The advised move of the base as template fields (the adjust loop applies it,
    app/sim/validate.py): base_pose, and marker_to_base when it was given by hand (it keeps the
    marker where it lies; a derived one follows the base by itself)."""
    r, pitch, yaw = t.base_pose.rpy
    pose = {"xyz": [round(float(v), 4) for v in np.asarray(t.base_pose.xyz, float) + shift],
            "rpy": [round(r, 4), round(pitch, 4), round(yaw + turn, 4)]}
    change: dict[str, Any] = {"base_pose": pose}
    if "marker_to_base" not in derived(t):
        moved = t.model_copy(update={"base_pose": t.base_pose.model_copy(update={
            "xyz": tuple(pose["xyz"]), "rpy": tuple(pose["rpy"])})})
        x, y, _ = moved.to_base(t.to_world((*t.marker_to_base[:2], 0.0)))
        change["marker_to_base"] = [round(float(x), 4), round(float(y), 4),
                                    t.marker_to_base[2]]
    return change


def _marker_after(cell: Any, rpy: list[float]) -> str:
    """The marker_to_base that keeps a hand-given marker where it lies once the base turns."""
    t = cell.template
    if "marker_to_base" in derived(t):
        return ""
    turned = t.model_copy(update={"base_pose": t.base_pose.model_copy(
        update={"rpy": tuple(rpy)})})
    marker = turned.to_base(t.to_world((*t.marker_to_base[:2], 0.0)))
    return (f" and marker_to_base [{marker[0]:.3f}, {marker[1]:.3f}, {t.marker_to_base[2]}] "
            "(the marker stays where it lies)")


def advise(cell: Any, workspace: dict[str, Any], failing: list[np.ndarray],
           keep: list[np.ndarray] | None = None,
           clear: list[np.ndarray] | None = None, turn: float = 0.0,
           footprints: list | None = None, held: tuple | None = None) -> dict[str, Any]:
    """What lies beyond the tool-down workspace among `failing` (world points) and one change
    that reaches all of them and every point of `keep` too, and each of `clear` (approach
    points) in a posture clear of the cell: {"cause": "height" | "radius" |
    "height and radius" | None, "detail", "suggestion", "verified", "worst": the point most
    out, in both frames}."""
    keep = keep or []
    found, causes, worst, where, out = _located(cell, workspace, failing)
    reach = (failing + keep, clear or [], turn, footprints or [], held)
    if not causes:
        return _inside(cell, out, where, worst, reach)
    up, down, far, near = (max((f["by"] for _, f in found if f.get("direction") == d),
                               default=0.0)
                           for d in ("too_high", "too_low", "too_far", "too_near"))
    base = np.asarray(cell.template.base_pose.xyz, float)
    mean = np.mean([pt for pt, f in found if f["cause"]], axis=0)
    towards = (mean - base)[:2]
    towards = towards / max(1e-9, float(np.linalg.norm(towards)))
    # One cause at a time, the worst point's first (a point too far only up high is reached
    # once the base rises), then both together; the first change the solver agrees with wins.
    first = worst["cause"]
    tries = [[first], [c for c in causes if c != first], causes] if len(causes) > 1 \
        else [causes]
    for chosen in tries:
        moved = _first_move(cell, chosen, (up, down, far, near), towards, base, reach)
        if moved is not None:
            dz = moved[1]
            return _verified(cell, out, chosen, moved, (up if dz else 0.0, down if dz else 0.0),
                             turn, f"the point {where} is {worst['detail']}")
    # Both at once: the smallest move of the base, out or in and up or down, that puts every
    # point inside the workspace, checked by the solver.
    searched = _search(cell, workspace, failing + keep, clear or [], turn, towards,
                       footprints or [], held)
    if searched is not None:
        dr, dz, shift = searched
        chosen = [c for c, d in (("height", dz), ("radius", dr)) if d]
        return _verified(cell, out, chosen, (shift, dz, dr),
                         (up if dz > 0 else 0.0, down if dz < 0 else 0.0), turn,
                         f"the point {where} is {worst['detail']}")
    # The arm may reach down on another side of its base (a shoulder offset to one side, a
    # joint that turns one way only): the base turned about its vertical axis, and then moved
    # as that side's workspace says.
    if not turn:
        found = _turned_advice(cell, failing, keep, clear, footprints, held)
        if found is not None:
            found["detail"] = (f"the point {where} is {worst['detail']}: the cup reaches down "
                               "on another side of the base; the cause is the direction the "
                               "base faces")
            return found
    # Nothing verified: the worst point's cause leads, and the product's side is advised.
    out.update(cause=first, causes=causes,
               detail=f"the point {where} is {worst['detail']}: the cause is {first}, with "
                      "the cup pointing down",
               suggestion=f"no move of the base up to {TRIES[-1] + MARGIN:.2f} m past the "
                          "workspace's edge reaches every point with the cup down: "
                          + _product_side(cell, up, down, far, near))
    return out


SEARCH_STEPS = np.round(np.arange(-0.2, 0.2001, 0.05), 3)  # m of base move searched
MAX_VERIFIED = 6  # candidate moves the solver checks, smallest first


def _located(cell: Any, workspace: dict[str, Any], failing: list[np.ndarray]) -> tuple:
    """Each failing point against the workspace, the causes, the worst point's place (in words,
    both frames) and the advice's first fields: (found, causes, worst, where, out)."""
    t = cell.template
    found = [(pt, locate(workspace, t.to_base(pt))) for pt in failing]
    causes = sorted({f["cause"] for _, f in found if f["cause"]})
    worst_pt, worst = max(found, key=lambda x: x[1].get("by") or 0.0)
    where = (f"{fmt(worst_pt)} in the world frame ({fmt(t.to_base(worst_pt))} in the base "
             "frame)")
    out: dict[str, Any] = {"cause": " and ".join(causes) or None, "verified": False,
                           "worst": {"world": [round(float(v), 3) for v in worst_pt],
                                     "base": [round(float(v), 3) for v in t.to_base(worst_pt)],
                                     **worst}}
    return found, causes, worst, where, out


def _verified(cell: Any, out: dict[str, Any], chosen: list[str], moved: tuple,
              up_down: tuple[float, float], turn: float, what: str) -> dict[str, Any]:
    """The advice for a move of the base the solver agreed with: (shift, dz, dr) for the
    `chosen` causes; `what` says where the worst point lies."""
    shift, dz, dr = moved
    out.update(cause=" and ".join(chosen) or None, verified=True,
               suggestion=_suggestion(cell, shift, *up_down, dz, dr, turn),
               change=base_change(cell.template, shift, turn))
    out["detail"] = f"{what}: the cause is {out['cause']}, with the cup pointing down"
    return out


def _inside(cell: Any, out: dict[str, Any], where: str, worst: dict[str, Any],
            reach: tuple) -> dict[str, Any]:
    """Advice when every failing point lies inside the workspace: with the base turned, the
    turn itself if the solver agrees; else that IK from home missed a point it could reach."""
    points, clear, turn, footprints, held = reach
    if turn:
        if reachable_after(cell, points, np.zeros(3), clear, turn, footprints, held):
            out.update(cause=None, verified=True, detail="",
                       suggestion=_suggestion(cell, np.zeros(3), 0.0, 0.0, 0.0, 0.0, turn))
        else:
            out.update(suggestion=None, detail="")
        return out
    out["detail"] = (f"the point {where} lies inside the tool-down workspace "
                     f"({worst['detail']}): IK from home did not find it")
    out["suggestion"] = None
    return out


def _first_move(cell: Any, chosen: list[str], edges: tuple[float, float, float, float],
                towards: np.ndarray, base: np.ndarray,
                reach: tuple) -> tuple[np.ndarray, float, float] | None:
    """The smallest move of the base for the `chosen` causes, MARGIN plus each of TRIES past
    the edges (up, down, far, near: metres past them), that the solver agrees with: (shift,
    dz, dr) or None. `reach`: the points, clear points, turn, footprints and held part."""
    up, down, far, near = edges
    points, clear, turn, footprints, held = reach
    for extra in TRIES:
        dz = dr = 0.0
        if "height" in chosen:
            dz = (up + MARGIN + extra if up else 0.0) - (down + MARGIN + extra if down else 0.0)
        if "radius" in chosen:
            dr = (far + MARGIN + extra if far else 0.0) - (near + MARGIN + extra if near
                                                          else 0.0)
        shift = np.array([towards[0] * dr, towards[1] * dr, dz])
        if base[2] + dz < -1e-9:  # the base cannot go below the table
            continue
        if reachable_after(cell, points, shift, clear, turn, footprints, held):
            return shift, dz, dr
    return None


def _turned_advice(cell: Any, failing: list[np.ndarray], keep: list[np.ndarray],
                   clear: list[np.ndarray] | None, footprints: list | None,
                   held: tuple | None) -> dict[str, Any] | None:
    """Advice for the base turned about its vertical axis (an arm that reaches down on one
    side only), the first turn of TURNS the solver agrees with; None when none does."""
    for degrees in TURNS:
        turned_ws = turned_workspace(cell, degrees)
        if not turned_ws["profile"]:
            continue
        found = advise(cell, turned_ws, failing, keep, clear, turn=math.radians(degrees),
                       footprints=footprints, held=held)
        if found["verified"]:
            found["cause"] = "direction" + (f" and {found['cause']}" if found["cause"] else "")
            return found
    return None


def _search(cell: Any, workspace: dict[str, Any], points: list[np.ndarray],
            clear: list[np.ndarray], turn: float, towards: np.ndarray,
            footprints: list, held: tuple | None) -> tuple[float, float, np.ndarray] | None:
    """The smallest move of the base (along `towards` by dr, up by dz) that puts every point
    inside the tool-down workspace and that the solver and collision checker agree with."""
    t = cell.template
    base = np.asarray(t.base_pose.xyz, float)
    found = []
    for dr in SEARCH_STEPS:
        for dz in SEARCH_STEPS:
            if (dr == 0 and dz == 0) or base[2] + dz < -1e-9:
                continue
            shift = np.array([towards[0] * dr, towards[1] * dr, dz])
            moved = t.model_copy(update={"base_pose": t.base_pose.model_copy(
                update={"xyz": tuple(float(v) for v in base + shift)})})
            if all(locate(workspace, moved.to_base(pt))["cause"] is None for pt in points):
                found.append((abs(dr) + abs(dz), float(dr), float(dz), shift))
    for _, dr, dz, shift in sorted(found, key=lambda x: x[0])[:MAX_VERIFIED]:
        if reachable_after(cell, points, shift, clear, turn, footprints, held):
            return dr, dz, shift
    return None


def _suggestion(cell: Any, shift: np.ndarray, up: float, down: float, dz: float,
                dr: float, turn: float = 0.0) -> str:
    """The change in words: the base move (and turn), and the same change on the product's
    side."""
    t = cell.template
    parts = []
    if turn:
        parts.append(f"turned {math.degrees(turn):+.0f} degrees about its vertical axis")
    if dr > 0:
        parts.append(f"{dr:.2f} m towards the product")
    elif dr < 0:
        parts.append(f"{-dr:.2f} m away from the product")
    if dz > 0:
        parts.append(f"{dz:.2f} m up (a pedestal)")
    elif dz < 0:
        parts.append(f"{-dz:.2f} m down")
    change = _base_change(cell, shift) if shift.any() else ""
    if turn:
        r, pitch, yaw = t.base_pose.rpy
        rpy = [round(r, 4), round(pitch, 4), round(yaw + turn, 4)]
        change = (f"{change} and " if change else "") + f"base_pose rpy {rpy}" + \
            _marker_after(cell, rpy)
    text = (f"move the base {', '.join(parts)}: {change}; checked: with it the solver "
            "reaches every pick point with the cup down, and the approach points in postures "
            "clear of the cell")
    env = t.proved_envelope()
    if up and not turn:
        text += (f"; or offer the product no higher: envelope z up to "
                 f"{max(0.0, env.z[1] - dz):.2f} m (placement z, world frame)")
    elif down and not turn:
        text += (f"; or raise the product: envelope z from {env.z[0] - dz:.2f} m "
                 "(placement z, world frame)")
    return text


def _product_side(cell: Any, up: float, down: float, far: float, near: float) -> str:
    env = cell.template.proved_envelope()
    out = []
    if up:
        out.append(f"offer the product {up + MARGIN:.2f} m lower (envelope z up to "
                   f"{max(0.0, env.z[1] - up - MARGIN):.2f} m, world frame)")
    if down:
        out.append(f"raise the product {down + MARGIN:.2f} m (envelope z, world frame)")
    if far or near:
        out.append("narrow the envelope's x and y (placement offsets, world frame), or bring "
                   "the product nearer (product_origin, world frame)")
    return "; ".join(out) or "choose an arm whose cup reaches there pointing down"


SELF_CONTACT = re.compile(r"link '([^']+)' is [\d.]+ cm (?:into|from) link '([^']+)'")


def deposit_hint(refused: list[str],
                 largest: tuple[float, float, float]) -> str | None:
    """When no deposit was found, the cause that ruled out most points the cup reached, named:
    the held part touching the arm, or two of the robot's own links."""
    if not refused:
        return None
    held = [r for r in refused if r.startswith("the held part")]
    pairs = [m.groups() for r in refused if (m := SELF_CONTACT.search(r))]
    if len(held) * 2 >= len(refused):
        worst = max(set(held), key=held.count)
        return (f"no deposit was found: at {len(held)} of the {len(refused)} points the cup "
                f"reached straight down, {worst} (a {largest[0]:.2f} x {largest[1]:.2f} m part, "
                "the largest offered): a longer cup (tool.length) or a mount farther out along "
                "the tool axis holds it clear (not checked: the tool frame changes the URDF)")
    if len(pairs) * 2 >= len(refused):
        a, b = max(set(pairs), key=pairs.count)
        return (f"no deposit was found: at {len(pairs)} of the {len(refused)} points the cup "
                f"reached straight down, two of the robot's own links overlap (most often "
                f"{a!r} and {b!r}). If they never collide on the real robot (pybullet collides "
                "the convex hull of each mesh), name the package's SRDF (srdf:) or add the "
                f"pair to allowed_contacts: [[{a}, {b}]]")
    return None
