"""Symbolic action generation (module 7): a template from entity and 3D point to one primitive."""

from __future__ import annotations

from app.errors import BadInput

DRAG_VERBS = {"drag", "push", "slide", "shove"}


def _choose(action: str | None, primitives: list[str]) -> str:
    """pick_and_place unless the step asks to drag and the robot can; else whichever exists."""
    wanted = "drag" if (action or "").lower() in DRAG_VERBS else "pick_and_place"
    if wanted in primitives:
        return wanted
    for other in ("pick_and_place", "drag"):
        if other in primitives:
            return other
    raise BadInput(f"robot offers none of the primitives pick_and_place, drag: {primitives}")


def choose_tool(tools: list[str], grasp: dict | None, kind: str) -> str:
    """The jaws when the robot has them and a scored grasp fits the part (it fits the stroke
    and the fingers have room), else the cup; BadInput when neither is possible."""
    if "parallel_jaw" in tools and grasp is not None and kind == "pick_and_place":
        return "parallel_jaw"
    if "suction" in tools:
        return "suction"
    raise BadInput(f"no tool of the robot ({', '.join(tools)}) can take this part: the jaws "
                   "have no grasp that fits it")


def _fmt(p: tuple[float, float, float]) -> str:
    return "(" + ", ".join(f"{c:.3f}" for c in p) + ")"


def generate_action(
    entity: dict,
    point_base: tuple[float, float, float],
    deposit: tuple[float, float, float],
    tool_height: float,
    primitives: list[str],
    tools: list[str] | None = None,
    grasp: dict | None = None,
) -> dict:
    """{type, object_id, move_from, move_to, description, tool, grasp}: from above the part
    to the deposit, with the tool `choose_tool` picks (the cup when `tools` is not given)."""
    kind = _choose(entity.get("action"), primitives)
    tool = choose_tool(tools or ["suction"], grasp, kind)
    x, y, z = (float(c) for c in point_base)
    move_from = (x, y, z + float(tool_height))
    move_to = tuple(float(c) for c in deposit)
    name = str(entity["name"])
    what = f"{entity['color']} {name}" if entity.get("color") else name
    if kind == "drag":
        text = f"Drag the {what} from {_fmt(move_from)} to {_fmt(move_to)} m."
    elif tool == "parallel_jaw":
        text = (f"Grasp the {what} with the jaws at {_fmt(move_from)} m, "
                f"{grasp['width'] * 100:.1f} cm across them, and put it down at the deposit "
                f"{_fmt(move_to)} m.")
    else:
        text = (f"Pick up the {what} with the suction cup at {_fmt(move_from)} m "
                f"and put it down at the deposit {_fmt(move_to)} m.")
    return {"type": kind, "object_id": name, "move_from": move_from, "move_to": move_to,
            "description": text, "tool": tool,
            "grasp": grasp if tool == "parallel_jaw" else None}
