"""The shapes grounding models answer a point in, read as the schema's `point_2d` and `bbox_2d`.

Vision models trained for grounding answer where a thing is in their own habits: a box and no
point, `point` or `center` or `coordinates` instead of `point_2d`, `{"x": .., "y": ..}`, a list
of points, `box_2d` with y before x. Each of these is understood here rather than re-asked,
and each change is named for the trace like any other repair (app/llm/answers.py). A model
that puts y first says so in its options (`point_order: "yx"`); nothing is guessed from values.
"""

from __future__ import annotations

from typing import Any

POINT_KEYS = ("point_2d", "point", "points", "keypoint", "point2d", "center", "centre",
              "coordinates", "coords", "position", "xy", "click", "location")
BOX_KEYS = ("bbox_2d", "bbox", "box_2d", "box", "bounding_box", "boundingbox", "bbox2d", "rect")
LABEL_KEYS = ("label", "name", "object", "part", "class", "category", "target")
# A box written as named corners or as a corner and a size.
CORNER_NAMES = (("x1", "y1", "x2", "y2"), ("xmin", "ymin", "xmax", "ymax"),
                ("left", "top", "right", "bottom"))


def wants_point(schema: dict[str, Any] | None) -> bool:
    """Whether the answer's schema asks for a point (perception's Keypoint does)."""
    return bool(schema) and "point_2d" in (schema.get("properties") or {})


def understood(value: Any, order: str = "xy") -> tuple[Any, list[str]]:
    """The answer with its point, box and label where the schema wants them, and the changes
    made, in words. Anything it cannot read is left for schema validation to refuse."""
    if not isinstance(value, dict):
        return value, []
    repairs: list[str] = []
    fields = {str(k).lower().replace(" ", "_"): v for k, v in value.items()}
    out = dict(value)
    point = _first(fields, POINT_KEYS, _pair, repairs, "point_2d")
    if point is None and _is_number(fields.get("x")) and _is_number(fields.get("y")):
        point = [fields["x"], fields["y"]]
        repairs.append("read point_2d from top-level x and y")
    box = _first(fields, BOX_KEYS, _quad, repairs, "bbox_2d")
    if order == "yx" and (point is not None or box is not None):
        point = None if point is None else [point[1], point[0]]
        box = None if box is None else [box[1], box[0], box[3], box[2]]
        repairs.append("put x before y (the model's options say it answers y first)")
    if point is None and box is not None:
        point = [(box[0] + box[2]) / 2, (box[1] + box[3]) / 2]
        repairs.append("took point_2d as the centre of the box (no point was given)")
    if point is not None:
        out["point_2d"] = point
    if box is not None:
        out["bbox_2d"] = box
    if "label" not in out:
        label = next((fields[k] for k in LABEL_KEYS if isinstance(fields.get(k), str)), None)
        if label is not None:
            out["label"] = label
            repairs.append("read label from another key")
        elif point is not None:
            out["label"] = ""
            repairs.append("no label was given")
    return out, repairs


def _first(fields: dict[str, Any], keys: tuple[str, ...], read: Any, repairs: list[str],
           field: str) -> list[float] | None:
    """The first of `keys` whose value `read` understands; a repair unless it was `field`
    as the schema writes it."""
    for key in keys:
        if key in fields:
            found, how = read(fields[key])
            if found is not None:
                if key != field or how:
                    repairs.append(f"read {field} from {key!r}{how}")
                return found
    return None


def _pair(item: Any) -> tuple[list[float] | None, str]:
    """[x, y] from [x, y], [[x, y], ...], {"x", "y"} or [{"x", "y"}]."""
    if isinstance(item, dict) and _is_number(item.get("x")) and _is_number(item.get("y")):
        return [item["x"], item["y"]], " (an x/y object)"
    if isinstance(item, list | tuple):
        if len(item) == 2 and all(map(_is_number, item)):
            return list(item), ""
        if item and isinstance(item[0], list | tuple | dict):
            found, _ = _pair(item[0])
            return found, " (the first of a list of points)" if found else ""
    return None, ""


def _quad(item: Any) -> tuple[list[float] | None, str]:
    """[x1, y1, x2, y2] from a 4-list, named corners, or a corner with width and height."""
    if isinstance(item, list | tuple):
        if len(item) == 4 and all(map(_is_number, item)):
            return list(item), ""
        if len(item) == 2 and all(isinstance(c, list | tuple) and len(c) == 2 for c in item):
            (x1, y1), (x2, y2) = item
            if all(map(_is_number, (x1, y1, x2, y2))):
                return [x1, y1, x2, y2], " (two corner points)"
        if item and isinstance(item[0], list | tuple | dict):
            found, _ = _quad(item[0])
            return found, " (the first of a list of boxes)" if found else ""
        return None, ""
    if not isinstance(item, dict):
        return None, ""
    low = {str(k).lower(): v for k, v in item.items()}
    for names in CORNER_NAMES:
        if all(_is_number(low.get(n)) for n in names):
            return [low[n] for n in names], " (named corners)"
    x, y = low.get("x"), low.get("y")
    w, h = low.get("w", low.get("width")), low.get("h", low.get("height"))
    if all(map(_is_number, (x, y, w, h))):
        return [x, y, x + w, y + h], " (a corner, a width and a height)"
    return None, ""


def _is_number(item: Any) -> bool:
    return isinstance(item, int | float) and not isinstance(item, bool)
