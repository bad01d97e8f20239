"""Entities read off the decoded plan instead of asking the entity module once per step.

The plan's components already carry a name and a colour; a step such as "Remove the blue lid"
names one of them. This is the `entities: "plan"` job option: it saves one model call a step,
and a step that names no component falls back to the entity module.
"""

from __future__ import annotations

import re

from app.llm.symbolic.entity import shape_type, singular
from app.pipeline.schemas import Entity, Plan

_WORD = re.compile(r"[a-z]+")


def entity_from_plan(plan: Plan, step: str) -> Entity | None:
    """The plan component the step names (the longest name, its colour if the step says one)."""
    words = [singular(w) for w in _WORD.findall(step.lower())]
    text = " ".join(words)
    best: tuple[int, int, int] | None = None  # (name length, colour named, -index)
    for index, component in enumerate(plan.components):
        name = " ".join(singular(w) for w in _WORD.findall(component.lower()))
        if not name or not re.search(rf"\b{re.escape(name)}\b", text):
            continue
        color = plan.colors[index].lower() if index < len(plan.colors) else ""
        key = (len(name), int(bool(color) and color in words), -index)
        if best is None or key > best:
            best = key
    if best is None:
        return None
    index = -best[2]
    name = plan.components[index]
    color = plan.colors[index] if index < len(plan.colors) else None
    verb = words[0] if words else None
    return Entity(name=name, color=color or None, type=shape_type(singular(name.lower())),
                  action=verb)
