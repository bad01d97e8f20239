"""The symbolic provider: deterministic algorithms that answer module requests offline.

Each module's solver reads the request's structured `context` and images (never simulator
ground truth) and answers JSON text, exactly as a model would, so the recorder traces and
validates both the same way.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from typing import Any

import cv2
import numpy as np

from app.errors import BadInput
from app.llm.base import BaseProvider, ModuleRequest, ModuleResponse, ProviderContext


def _rgb(request: ModuleRequest) -> np.ndarray:
    """The first image's pixels, decoding the PNG if the caller did not pass them."""
    if not request.images:
        raise BadInput(f"module {request.module} needs an image")
    image = request.images[0]
    if image.rgb is not None:
        return image.rgb
    bgr = cv2.imdecode(np.frombuffer(image.png, np.uint8), cv2.IMREAD_COLOR)
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def _goal(request: ModuleRequest) -> dict[str, Any]:
    from app.llm.symbolic.goal import decode_drawing

    if not request.images:
        raise BadInput("module goal needs the drawing")
    return decode_drawing(request.images[0].png, request.context["task"])


def _entity(request: ModuleRequest) -> dict[str, Any]:
    from app.llm.symbolic.entity import extract_entity

    return extract_entity(request.context["step"])


def _perception(request: ModuleRequest) -> dict[str, Any]:
    from app.llm.symbolic.perception import locate

    return locate(_rgb(request), request.context["target"],
                  heights=request.images[0].heights if request.images else None)


def _matching(request: ModuleRequest) -> dict[str, Any]:
    from app.llm.symbolic.matching import match

    return match(_rgb(request), request.context["components"],
                 heights=request.images[0].heights if request.images else None)


def _action(request: ModuleRequest) -> dict[str, Any]:
    from app.llm.symbolic.action import generate_action

    c = request.context
    return generate_action(c["entity"], tuple(c["point_base"]), tuple(c["deposit"]),
                           c["tool_height"], c["primitives"], c.get("tools"), c.get("grasp"))


SOLVERS: dict[str, Callable[[ModuleRequest], dict[str, Any]]] = {
    "goal": _goal, "entity": _entity, "perception": _perception, "matching": _matching,
    "action": _action,
}


# A goal model that lists the removable parts bottom-first ("symbolic:bottom-first"): the
# wrong-order plan of issue 19 (a cell before the lid resting on it), for tests and benches.
BOTTOM_FIRST = "bottom-first"


def bottom_first(plan: dict[str, Any]) -> dict[str, Any]:
    """The plan with its disassembly steps in reverse order (the base stays out of them)."""
    return {**plan, "disassembly_steps": list(reversed(plan["disassembly_steps"]))}


class SymbolicProvider(BaseProvider):
    """Answers every module with its deterministic algorithm; the model name is ignored but
    for the goal module's "bottom-first", which reverses the plan's steps."""

    name = "symbolic"

    def execute(self, request: ModuleRequest, model: str) -> ModuleResponse:
        """Run the module's solver and return its answer as JSON text."""
        solver = SOLVERS.get(request.module)
        if solver is None:
            raise BadInput(f"the symbolic provider has no solver for module {request.module!r}")
        start = time.perf_counter()
        answer = solver(request)
        if request.module == "goal" and model == BOTTOM_FIRST:
            answer = bottom_first(answer)
        return ModuleResponse(text=json.dumps(answer),
                              latency_ms=(time.perf_counter() - start) * 1000)


def create(context: ProviderContext) -> SymbolicProvider:
    """The `actflex.providers` entry point."""
    return SymbolicProvider()
