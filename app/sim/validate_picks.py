"""Dry-run checks of the work itself: the deposit reachable with the cup down, and every removal
of a product as a real pick-and-place from where a perfect perception would put the pick, with
what to change in the template when one fails."""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pybullet as p

from app.errors import MotionFailed
from app.pipeline.schemas import Action
from app.sim.arm import DOWN
from app.sim.cell import SimCell, suggested_origin
from app.sim.cell_suggestions import suggest_deposit, suggest_home
from app.sim.ik_goals import IK_TOL
from app.sim.primitives import APPROACH_HEIGHT
from app.sim.products import ProductSpec
from app.sim.reach_checks import held_clear, largest_part, reachable_after
from app.sim.robot import RobotTemplate
from app.sim.robot_fields import Envelope
from app.sim.validate_advice import advise, deposit_hint
from app.sim.validate_grasps import jaw_action, jaw_plan
from app.sim.validate_report import Check
from app.sim.work_points import footprints_of, pick_point, product_frame_at, work_points
from app.sim.workspace import fmt, locate, tool_down_workspace
from app.sim.world import in_deposit

MAX_PENETRATION_MM = 5.0  # deeper than this into the scene and a pick is not clean


def check_deposit(cell: SimCell, workspace: dict[str, Any] | None = None,
                  products: tuple[ProductSpec, ...] = ()) -> Check:
    """The deposit can be reached with the cup down (or tilted, which throws parts), and held
    there the largest part keeps clear of the arm; when not, a deposit that is (checked)."""
    deposit = np.asarray(cell.deposit_world, float)
    where = np.round(deposit, 3).tolist()
    distance = float(np.linalg.norm(deposit - np.asarray(cell.template.base_pose.xyz)))
    data = {"deposit_world": where, "distance_m": round(distance, 3)}
    largest = largest_part(products or (cell.product,))
    refused: list[str] = []
    better = suggest_deposit(cell, workspace, largest, refused) if workspace is not None \
        else None
    if better is not None:
        data["deposit_suggested"] = better
    hint = f"set deposit: {better['deposit']} ({better['detail']})" if better else \
        deposit_hint(refused, largest)
    try:
        q = cell.motion.release_config(deposit)
    except MotionFailed as exc:
        hint = hint or (("set deposit: to a point within reach in the base frame, or move "
                         "base_pose closer to the deposit") if exc.reason == "unreachable" else
                        "a home turned towards the deposit gives IK a better start")
        return Check("deposit_reachable", False, f"{exc} ({distance:.2f} m from the base)",
                     hint, data)
    tilt = cell.motion.release_tilt_deg
    data.update(tilt_deg=tilt, release_q=[round(float(v), 3) for v in q])
    if tilt > 0:
        return Check("deposit_reachable", True, f"the deposit {where} (world frame) is reached "
                     f"only with the cup tilted {tilt:.0f} degrees", hint or "a tilted release "
                     "throws the part: set deposit: (base frame) where the cup reaches straight "
                     "down", data)
    held = held_clear(cell, q, largest)
    if held is not None:  # a note: the motion looks for another release posture then
        return Check("deposit_reachable", True, f"the deposit {where} (world frame) is reached "
                     f"straight down, but in the first release posture IK finds there {held} (a "
                     f"{largest[0]:.2f} x {largest[1]:.2f} m part, the largest the robot is "
                     "offered; the motion then looks for another)", hint or "set deposit: "
                     "farther from the base (base frame)", data)
    return Check("deposit_reachable", True, f"the deposit {where} (world frame) is reached "
                 "straight down, the largest part held clear of the arm", data=data)


def check_workspace(cell: SimCell, workspace: dict[str, Any],
                    placements: list[dict[str, float]],
                    products: tuple[ProductSpec, ...]) -> Check:
    """Every pick and approach point of the work (each product at each corner of the
    envelope) lies in the tool-down workspace; when some do not, whether height or radius is
    the cause, and one change that reaches them all, checked by the solver."""
    template = cell.template
    points = work_points(template, products, placements)
    outside = []
    with cell.arm.probing():
        for point in points:
            for which in ("above", "pick"):
                found = locate(workspace, template.to_base(point[which]))
                # The grid is 4 cm: a point near its edge is asked of the solver itself.
                if found["cause"] and cell.arm.ik(point[which], DOWN)[1] > IK_TOL:
                    outside.append((point, which, found))
    data: dict[str, Any] = {"points": 2 * len(points), "outside": len(outside),
                            "height_band": workspace.get("height_band"),
                            "radius_band": workspace.get("radius_band")}
    band, radii = workspace.get("height_band"), workspace.get("radius_band")
    if not outside:
        return Check("workspace", True, f"all {2 * len(points)} pick and approach points lie in "
                     "the tool-down workspace (heights "
                     f"{_band(band)} m, radii {_band(radii)} m, base frame)", data=data)
    # The same failure twice is one: by product, the placement, part and point that is worst.
    keep = [pt["above"] for pt in points] + [pt["pick"] for pt in points]
    failing = [pt[which] for pt, which, _ in outside]
    advice = advise(cell, workspace, failing, _extremes(keep),
                    _extremes([pt["above"] for pt in points]),
                    footprints=footprints_of(template, products, placements),
                    held=largest_part(products))
    # A template that lists what the dry run may adjust gets a cell of its own advised only
    # when it lists that: a narrower envelope it lists comes first then.
    if not advice["verified"] and template.product_origin is None and (
            not template.adjust or "product_origin" in template.adjust):
        advice = _own_cell(cell, advice)
    if not advice["verified"] and advice["cause"] == "height" \
            and advice["worst"].get("direction") == "too_high":
        advice = _lower_envelope(cell, products, placements, advice)
    if not advice["verified"]:
        advice = _narrow_envelope(cell, workspace, products, placements, advice)
    point, which, found = max(outside, key=lambda x: x[2].get("by") or 0.0)
    data.update(cause=advice["cause"], verified=advice["verified"], worst=advice["worst"],
                change=advice.get("change") if advice["verified"] else None)
    what = "approach point" if which == "above" else "pick point"
    where = ", ".join(f"{k}={v:+.2f}" for k, v in point["placement"].items())
    return Check("workspace", False, f"{len(outside)} of {2 * len(points)} pick and approach "
                 f"points lie outside the tool-down workspace; the worst, the {what} of the "
                 f"{point['part']} of {point['product']} at {where}: {advice['detail']}",
                 advice["suggestion"], data)


def _own_cell(cell: SimCell, advice: dict[str, Any]) -> dict[str, Any]:
    """When no base move reaches the standard cell's product, a cell of its own: the product
    origin `product_origin: suggested` would derive (app.sim.cell_origin, in the reference
    cell a job's cell gets it from, checked by the solver there), and the deposit."""
    found = suggested_origin(cell.template)
    if found is None:
        return advice
    change = {"product_origin": "suggested",
              **({} if cell.template.deposit is not None else {"deposit": "suggested"})}
    own = cell.template.model_copy(update={"product_origin": "suggested"})
    env = own.proved_envelope()
    offered = (f"; it is then offered {', '.join(own.offered_products())} at x {list(env.x)}, "
               f"y {list(env.y)}, z {list(env.z)} unless products and envelope say otherwise")
    return {**advice, "verified": True, "change": change, "suggestion": (
        "no move of the base reaches the standard cell's product: give the robot a cell of its "
        f"own, {', '.join(f'{k}: suggested' for k in change)} (the dry run derives "
        f"{found['detail']}{offered})")}


def _lower_envelope(cell: SimCell, products: tuple[ProductSpec, ...],
                    placements: list[dict[str, float]], advice: dict[str, Any]) -> dict[str, Any]:
    """When no base move reaches the work, the highest placement the cup does reach pointing
    down: the envelope's top lowered until the solver reaches every point of the work."""
    template = cell.template
    top = max(pl.get("z", 0.0) for pl in placements)
    low = min(pl.get("z", 0.0) for pl in placements)
    by = float(advice["worst"].get("by") or 0.0)
    for extra in (0.0, 0.02, 0.04, 0.06, 0.1):
        new_top = round(top - by - 0.02 - extra, 3)
        if new_top < low:
            break
        lowered = [{**pl, "z": min(pl.get("z", 0.0), new_top)} for pl in placements]
        points = work_points(template, products, lowered)
        with cell.arm.probing():
            if all(cell.arm.ik(pt[w], DOWN)[1] <= IK_TOL for pt in points
                   for w in ("above", "pick")):
                env = template.proved_envelope()
                box = {"x": list(env.x), "y": list(env.y), "z": [low, new_top],
                       "yaw": list(env.yaw)}
                return {**advice, "verified": True, "change": {"envelope": box},
                        "suggestion": (
                    f"offer the product no higher: envelope z: [{low:g}, {new_top:g}] "
                    "(placement z, world frame); checked: there the solver reaches every "
                    "pick and approach point with the cup down. No move of the base does: the "
                    "work spans more height than the cup reaches pointing down")}
    return advice


def _narrow_envelope(cell: SimCell, workspace: dict[str, Any], products: tuple[ProductSpec, ...],
                     placements: list[dict[str, float]], advice: dict[str, Any]
                     ) -> dict[str, Any]:
    """When no change reaches the whole envelope, the largest part of it (shrunk about its
    middle, z from its bottom) that is reached as the template stands or after one checked
    change of the base."""
    template = cell.template
    axes = ("x", "y", "z", "yaw")
    lo = {a: min(pl.get(a, 0.0) for pl in placements) for a in axes}
    hi = {a: max(pl.get(a, 0.0) for pl in placements) for a in axes}
    for factor in (0.5, 0.25, 0.0):
        box = {}
        for a in axes:
            mid = lo[a] if a == "z" else (lo[a] + hi[a]) / 2
            box[a] = (round(mid - (mid - lo[a]) * factor, 3),
                      round(mid + (hi[a] - mid) * factor, 3))
        corners = Envelope(**box).corners()
        points = work_points(template, products, corners)
        above = [pt["above"] for pt in points]
        every = above + [pt["pick"] for pt in points]
        text = ", ".join(f"{a} [{box[a][0]:g}, {box[a][1]:g}]" for a in axes if a != "yaw")
        change = {"envelope": {a: list(box[a]) for a in axes}}
        if reachable_after(cell, every, np.zeros(3), _extremes(above)):
            return {**advice, "verified": True, "change": change, "suggestion": (
                f"no change of the base reaches the whole envelope: narrow it to {text} "
                "(placement offsets, world frame); checked: there the solver reaches every pick "
                "and approach point with the cup down as the template stands")}
        found = advise(cell, workspace, every, [], _extremes(above),
                       footprints=footprints_of(template, products, corners),
                       held=largest_part(products))
        if found["verified"]:
            return {**advice, "verified": True, "cause": found["cause"] or advice["cause"],
                    "change": {**change, **(found.get("change") or {})},
                    "suggestion": f"no change of the base reaches the whole envelope: narrow "
                                  f"it to {text} (placement offsets, world frame), and "
                                  f"{found['suggestion']}"}
    return advice


def _band(band: list[float] | None) -> str:
    return "none" if not band else f"{band[0]:.2f}..{band[1]:.2f}"


def _extremes(points: list[np.ndarray]) -> list[np.ndarray]:
    """The points a change must keep reached, thinned to the extremes of each axis."""
    if len(points) <= 12:
        return points
    arr = np.asarray(points)
    picks = {int(np.argmin(arr[:, k])) for k in range(3)} | \
        {int(np.argmax(arr[:, k])) for k in range(3)}
    return [points[k] for k in sorted(picks)]


def check_picks(template: RobotTemplate, product: ProductSpec,
                placement: dict[str, float], workspace: dict[str, Any] | None = None,
                known: Check | None = None, deposit_check: Check | None = None) -> Check:
    """Every removal of `product` at `placement` as a real pick-and-place, in order. A pick
    out of reach takes the advice of the failed workspace check `known`, when there is one:
    the change that reaches the whole work, said once, not a change for this pick alone; a
    release that collides takes the failed deposit check's."""
    where = ", ".join(f"{k}={v:+.2f}" for k, v in placement.items())
    name = f"pick_{product.name}_{where.replace(' ', '')}"
    done: list[str] = []
    jaws = template.tool_kind() == "parallel_jaw"  # the parts they hold (app.sim.validate_grasps)
    order, left_out, refused = jaw_plan(product, template) if jaws else (
        product.removal_order(), [], {})
    with SimCell(product, template, placement) as cell:
        cell.withhold(left_out)
        deposit, yaw = cell.describe().deposit, product_frame_at(placement,
                                                                 cell.product_origin())[1]
        for part_id in order:
            point = pick_point(product, part_id, placement, cell.template,
                                cell.product_origin())
            action = jaw_action(product, part_id, point, yaw, cell.template, deposit) if jaws \
                else Action(type="pick_and_place", object_id=part_id,
                            move_from=tuple(cell.template.to_base(point)), move_to=deposit,
                            description=f"remove the {part_id}")
            result = cell.execute(action)
            data = {"product": product.name, "placement": placement, "part": part_id,
                    "removed": list(done), "pick_world": np.round(point, 3).tolist(),
                    "pick_base": np.round(cell.template.to_base(point), 3).tolist()}
            if not result.ok:
                advice, cause = _failed_pick_advice(cell, point, result, workspace, known,
                                                    deposit_check)
                data["cause"] = cause or result.reason
                return Check(name, False, f"{product.name} at {where}: picking the {part_id} "
                             f"(pick point {_world_base(cell, point)}) failed ({result.reason}): "
                             f"{result.message}", advice, data)
            if result.max_penetration_mm > MAX_PENETRATION_MM:
                segment, contact = cell.motion.deepest_contact or ("?", "the scene")
                data["cause"] = "penetration"
                return Check(name, False, f"{product.name} at {where}: picking the {part_id} "
                             f"pushed the robot {result.max_penetration_mm:.1f} mm deep during "
                             f"the {segment} ({contact})", _penetration_advice(segment), data)
            pos, _ = p.getBasePositionAndOrientation(cell.scene.parts[part_id],
                                                     physicsClientId=cell.cid)
            if not in_deposit(pos, cell.deposit_world):
                data["cause"] = "off_deposit"
                return Check(name, False, f"{product.name} at {where}: the {part_id} was "
                             f"released but landed at {np.round(pos, 3).tolist()} (world "
                             "frame), off the deposit", "set deposit: where the cup reaches "
                             "straight down (base frame)", data)
            done.append(part_id)
    cannot = "".join(f"; the jaws cannot hold the {pid} ({why})" for pid, why in refused.items())
    return Check(name, True, f"{product.name} at {where}: {len(done)} parts picked and "
                 f"deposited{cannot}", data={"product": product.name, "placement": placement,
                                             "removed": done, "refused": refused,
                                             "left_out": left_out})


def _failed_pick_advice(cell: SimCell, point: np.ndarray, result: Any,
                        workspace: dict[str, Any] | None, known: Check | None,
                        deposit_check: Check | None) -> tuple[str | None, str | None]:
    """What to change for a failed pick, and its cause: the failed workspace check's advice for
    a point out of reach, the deposit check's for a release that collides, else this pick's."""
    if result.reason == "unreachable" and known is not None and not known.ok:
        return known.suggestion, known.data.get("cause")
    if ("release point" in (result.message or "") and deposit_check is not None
            and deposit_check.suggestion):
        return deposit_check.suggestion, "deposit"
    return _pick_advice(cell, point, result.reason, workspace, result.message)


def _world_base(cell: SimCell, point: np.ndarray) -> str:
    return (f"{fmt(point)} in the world frame, {fmt(cell.template.to_base(point))} in the base "
            "frame")


def _penetration_advice(segment: str) -> str:
    """What to change when the arm went into the scene on a move nobody plans around."""
    if segment in ("descend", "lift", "recover_lift"):
        return ("straight moves follow IK from the posture above the part, unplanned: a home "
                "above and facing the product gives IK postures that keep the arm clear")
    return "check the collision shapes of the links named"


CROWDED = re.compile(r"(the held part '[^']+'|link '[^']+') is [0-9.]+ cm (?:into|from) "
                     r"(link '[^']+'|the product's support block|part '[^']+')")


def _crowded(cell: SimCell, point: np.ndarray, above: np.ndarray,
             message: str | None) -> str | None:
    """When the part held up over the product meets the arm, or the arm's base meets the
    product: the base too near the product. The smallest move away the solver and the
    collision checker agree with (holding the part), or None."""
    found = CROWDED.search(message or "")
    if found is None:
        return None
    first, second = found.group(1), found.group(2)
    base_links = {cell.checker.links[k] for k in [-1, *range(0, cell.arm.joints[0])]}
    held = first.startswith("the held part") and second.startswith("link")
    base_hit = first.startswith("link") and first[6:-1] in base_links
    if not held and not base_hit:
        return None
    t = cell.template
    base = np.asarray(t.base_pose.xyz, float)
    away = (base - point)[:2] / max(1e-9, float(np.linalg.norm((base - point)[:2])))
    size = largest_part((cell.product,))
    prints = footprints_of(t, (cell.product,), [cell.placement.__dict__])
    for d in (0.05, 0.1, 0.15, 0.2):
        shift = np.array([away[0] * d, away[1] * d, 0.0])
        if reachable_after(cell, [point], shift, [above], 0.0, prints, size):
            moved = [round(float(v), 3) for v in base + shift]
            return (f"{first} meets {second}: the base stands too near the product for the "
                    f"work: move it {d:.2f} m away from the product: base_pose xyz {moved} "
                    "(world frame); checked: there the solver reaches the pick point with the "
                    f"cup down, and holding a {size[0]:.2f} x {size[1]:.2f} m part over it the "
                    "arm and the part keep clear, the base clear of the product")
    return None


def _pick_advice(cell: SimCell, point: np.ndarray, reason: str | None,
                 workspace: dict[str, Any] | None,
                 message: str | None = None) -> tuple[str | None, str | None]:
    """What to change when a pick fails, and the cause: for an unreachable point, height or
    radius against the tool-down workspace (the change checked by the solver); for a path
    that collides, a home IK starts well from."""
    arm = cell.arm
    if reason == "unreachable":
        above = point + np.array([0.0, 0.0, APPROACH_HEIGHT])
        if workspace is None:
            workspace = tool_down_workspace(cell)
        with arm.probing():
            failing = [pt for pt in (above, point) if arm.ik(pt, DOWN)[1] > IK_TOL]
        advice = advise(cell, workspace, failing or [above], [above, point], [above])
        if advice["suggestion"] is None:
            home = suggest_home(cell)
            return (f"{advice['detail']}; a home IK starts well from: home: {home['home']}"
                    if home["ok"] else advice["detail"]), None
        return advice["suggestion"], advice["cause"]
    if reason != "no_path":
        return None, None
    above = point + np.array([0.0, 0.0, APPROACH_HEIGHT])
    crowded = _crowded(cell, point, above, message)
    if crowded is not None:
        return crowded, "collision"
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
                f"{[round(float(v), 3) for v in facing]}"), "collision"
    return "a home above and facing the product gives IK and the planner a better start", \
        "collision"
