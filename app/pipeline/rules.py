"""The cell's rules for an action: what may reach the robot, whatever a model or a document says.

A step removes one part: a `pick_and_place` from the perceived part to the robot's deposit, or,
where the step asks to push, a short `drag` that stays on the table, with a tool the robot
wears (the jaws' grasp within their stroke). `action_problem` is the
action call's world check (a refusal is re-asked with the reason) and `enforce` runs again just
before the cell executes, so no other target can reach the cell by any path.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from app.errors import RuleViolation
from app.llm.symbolic.action import DRAG_VERBS  # the verbs that ask for a push
from app.pipeline.cell import CellInfo
from app.pipeline.grasps import MIN_SIDE_M
from app.pipeline.schemas import Action, Entity, Grasp

PICK_TOLERANCE_M = 0.05  # move_from's distance (xy) from the perceived part
DEPOSIT_TOLERANCE_M = 0.05  # move_to's distance from the robot's deposit, for pick_and_place
MAX_DRAG_M = 0.15  # the longest push a drag may make
TABLE_MARGIN_M = 0.05  # a drag ends at least this far inside the table's edge
ABOVE_PICK_M = 0.15  # move_from may start at most this much above the tool height


def action_problem(action: Action, entity: Entity, point: tuple[float, float, float],
                   info: CellInfo) -> str | None:
    """Why `action` may not run for this step's part seen at `point` (base frame), or None."""
    if action.type not in info.primitives:
        return f"{info.robot} does not support {action.type}"
    problem = tool_problem(action, info)
    if problem:
        return problem
    if not _names(action.object_id, entity):
        return (f"object_id {action.object_id!r} is not this step's part; it must be "
                f"{entity.name!r}")
    if math.dist(action.move_from[:2], point[:2]) > PICK_TOLERANCE_M:
        return (f"move_from {_r(action.move_from)} (base frame) is more than "
                f"{PICK_TOLERANCE_M * 100:g} cm from the perceived part at {_r(point)} (base "
                "frame)")
    lowest, highest = point[2], point[2] + info.marker_to_base[2] + ABOVE_PICK_M
    if not lowest - 0.005 <= action.move_from[2] <= highest:
        return (f"move_from z {action.move_from[2]:.3f} must lie between the part's top "
                f"{lowest:.3f} and {highest:.3f} m")
    for name, p in (("move_from", action.move_from), ("move_to", action.move_to)):
        if math.hypot(*p) > info.reach + 0.1:
            return (f"{name} {_r(p)} (base frame) is outside the robot's reach of "
                    f"{info.reach} m")
        if info.table_z is not None and p[2] <= info.table_z:
            return f"{name} z {p[2]:.3f} is not above the table (z {info.table_z:.3f})"
    wants_drag = (entity.action or "").lower() in DRAG_VERBS
    if action.type == "pick_and_place":
        if math.dist(action.move_to, info.deposit) > DEPOSIT_TOLERANCE_M:
            return (f"move_to {_r(action.move_to)} is not the deposit {_r(info.deposit)} (base "
                    "frame): a removed part goes to the deposit")
        return None
    if not wants_drag:
        return "this step removes the part: use pick_and_place to the deposit"
    push = math.dist(action.move_from[:2], action.move_to[:2])
    if push > MAX_DRAG_M:
        return f"a drag may move at most {MAX_DRAG_M} m; this one moves {push:.3f} m"
    if info.table_xy and not on_table(action.move_to[:2], info.table_xy):
        return f"move_to {_r(action.move_to)} (base frame) is off the table"
    return None


def tool_problem(action: Action, info: CellInfo) -> str | None:
    """Why the action's tool may not be used: the robot does not wear it, or the jaws' grasp
    is missing, wider than their stroke, or not between the table and move_from."""
    if action.tool not in info.tools:
        return (f"{info.robot} wears no {action.tool}; its tools: {', '.join(info.tools)}")
    if action.tool != "parallel_jaw":
        return None
    grasp, jaw = action.grasp, info.jaw
    if action.type != "pick_and_place":
        return "the parallel jaws only pick and place"
    if grasp is None or jaw is None:
        return "a parallel_jaw pick needs its grasp: yaw, width and z"
    if grasp.width + 2 * MIN_SIDE_M > jaw.stroke:
        return (f"too_wide: the grasp is {grasp.width * 100:.1f} cm across; the jaws open "
                f"{jaw.stroke * 100:.1f} cm")
    if info.table_z is not None and grasp.z <= info.table_z:
        return f"the grasp's fingertips z {grasp.z:.3f} are not above the table"
    if grasp.z > action.move_from[2]:
        return f"the grasp's fingertips z {grasp.z:.3f} are above move_from"
    return None


GRASP_YAW_TOL = math.radians(5.0)  # the jaws' line may differ this much from the scored one
GRASP_Z_TOL_M = 0.01  # and the fingertips' height this much
GRASP_WIDTH_TOL_M = 0.005  # a width narrower than the scored one by more would hit the part


def grasp_problem(action: Action, offered: Grasp | None) -> str | None:
    """Why a jaw action's grasp is not the scored grasp it was given (its line, its height,
    a width that would open the jaws too narrow), or None; nothing to check without one."""
    if action.tool != "parallel_jaw" or offered is None or action.grasp is None:
        return None
    grasp = action.grasp
    turn = abs((grasp.yaw - offered.yaw + math.pi / 2) % math.pi - math.pi / 2)
    if turn > GRASP_YAW_TOL:
        return (f"the grasp's yaw {grasp.yaw:.3f} rad is not the scored grasp's "
                f"{offered.yaw:.3f} (the jaws are symmetric: either sense)")
    if abs(grasp.z - offered.z) > GRASP_Z_TOL_M:
        return f"the grasp's z {grasp.z:.3f} is not the scored grasp's {offered.z:.3f}"
    if grasp.width < offered.width - GRASP_WIDTH_TOL_M:
        return (f"the grasp's width {grasp.width:.3f} m is narrower than the part's believed "
                f"{offered.width:.3f} m: the fingers would come down on it")
    return None


def enforce(action: Action, entity: Entity, point: tuple[float, float, float],
            info: CellInfo, offered: Grasp | None = None) -> None:
    """Raise RuleViolation unless `action` keeps the cell's rules (the last gate before motion)
    and, for the jaws, the grasp it was `offered`."""
    problem = action_problem(action, entity, point, info) or grasp_problem(action, offered)
    if problem:
        raise RuleViolation(f"refused to execute {action.type}: {problem}")


def on_table(xy: tuple[float, float] | list[float], corners: list[tuple[float, float]]) -> bool:
    """Whether a base-frame point lies on the table top, `TABLE_MARGIN_M` inside its edge."""
    polygon = np.asarray(corners, np.float32)
    inside = cv2.pointPolygonTest(polygon, (float(xy[0]), float(xy[1])), True)
    return inside >= TABLE_MARGIN_M


def _names(object_id: str, entity: Entity) -> bool:
    """Whether an object id names the entity ('cell', 'green cell', 'the green cell', 'Cell')."""
    said = " ".join(object_id.lower().replace("_", " ").split()).removeprefix("the ")
    name = entity.name.lower()
    return said in {name, f"{(entity.color or '').lower()} {name}".strip()}


def _r(p: tuple[float, ...] | list[float]) -> tuple[float, ...]:
    return tuple(round(float(c), 3) for c in p)
