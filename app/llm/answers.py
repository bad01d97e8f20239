"""Reading a model's answer leniently and honestly: every repair is named so the trace shows it.

Small vision models wrap their JSON in prose or code fences, leave trailing commas, stop before
the closing brackets, answer a one-element list instead of the object, or quote numbers. Each
of these is repaired here before a re-ask is spent (malformed JSON with the maintained
`json-repair` library), and each repair is returned as a sentence for the trace row. Anything
that cannot be read as JSON at all is a ValueError, which the recorder turns into a re-ask.
"""

from __future__ import annotations

import json
import re
from typing import Any

import json_repair

_FENCE = re.compile(r"```(?:json)?\s*(.*?)```", re.DOTALL)


def parse_answer(text: str, schema: dict[str, Any] | None = None) -> tuple[Any, list[str]]:
    """The JSON value in an answer and the repairs it needed, in the order they were made."""
    repairs: list[str] = []
    fenced = _FENCE.search(text)
    body = (fenced.group(1) if fenced else text).strip()
    value = _strict(body)
    if value is _MISSING:
        value = _outermost(body)
        if value is not _MISSING:
            repairs.append("took the JSON out of the prose around it")
    if value is _MISSING:
        value = _repaired(body)
        repairs.append("repaired malformed JSON (json-repair): "
                       f"{_describe_breakage(body)}")
    if isinstance(value, list) and len(value) == 1 and isinstance(value[0], dict):
        value = value[0]
        repairs.append("unwrapped a one-element list around the answer")
    if schema is not None and isinstance(value, dict):
        converted = coerce_numbers(value, schema)
        if converted:
            repairs.append(f"converted quoted numbers in {', '.join(converted)}")
    return value, repairs


_MISSING = object()


def _strict(text: str) -> Any:
    try:
        return json.loads(text)
    except (json.JSONDecodeError, RecursionError):
        return _MISSING


def _outermost(text: str) -> Any:
    """The outermost object (or array) in surrounding prose, if it parses as it is."""
    start = _first_bracket(text)
    if start < 0:
        return _MISSING
    end = text.rfind("}" if text[start] == "{" else "]")
    return _strict(text[start:end + 1]) if end > start else _MISSING


def _first_bracket(text: str) -> int:
    """Where the first object or array opens; -1 if none does."""
    return min((i for i in (text.find("{"), text.find("[")) if i >= 0), default=-1)


def _repaired(text: str) -> Any:
    """What json-repair makes of broken JSON; ValueError when nothing JSON-like is there."""
    start = _first_bracket(text)
    if start < 0:
        raise ValueError("no JSON object found in the answer")
    value = json_repair.loads(text[start:])
    if value in ("", None, {}, []):
        raise ValueError("no JSON object found in the answer")
    return value


def _describe_breakage(text: str) -> str:
    """What was wrong with the JSON, in words (the parser's own first complaint)."""
    start = max(0, _first_bracket(text))
    try:
        json.loads(text[start:])
    except json.JSONDecodeError as exc:
        where = "at the end (cut off)" if exc.pos >= len(text[start:].rstrip()) else \
            f"at character {exc.pos}"
        return f"{exc.msg} {where}"
    except RecursionError:
        return "nested too deeply"
    return "extra text after the JSON"


def coerce_numbers(value: dict[str, Any], schema: dict[str, Any]) -> list[str]:
    """Turn numeric strings into numbers where the schema wants numbers; the fields changed."""
    changed = []
    for key, prop in (schema.get("properties") or {}).items():
        if key not in value:
            continue
        fixed, did = _coerce(value[key], _resolve(prop, schema))
        if did:
            value[key] = fixed
            changed.append(key)
    return changed


def _resolve(prop: dict[str, Any], schema: dict[str, Any]) -> dict[str, Any]:
    """A property's schema with `anyOf: [X, null]` (optional fields) reduced to X."""
    for option in prop.get("anyOf", []):
        if option.get("type") != "null":
            return option
    return prop


def _coerce(item: Any, prop: dict[str, Any]) -> tuple[Any, bool]:
    kind = prop.get("type")
    if kind in ("number", "integer") and isinstance(item, str):
        try:
            number = float(item.strip())
        except ValueError:
            return item, False
        return (int(number) if kind == "integer" and number.is_integer() else number), True
    if kind == "array" and isinstance(item, list):
        fixed_items = prop.get("prefixItems") or []  # tuples: one schema per position
        out = [_coerce(element, fixed_items[i] if i < len(fixed_items) else
                       prop.get("items") or {}) for i, element in enumerate(item)]
        return [v for v, _ in out], any(did for _, did in out)
    return item, False
