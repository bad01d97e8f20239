"""Requests sent ahead: a module call the loop expects to make next, sent to its provider on a
side thread so that a remote model answers it while another call is under way.

A later `ModuleCaller.call` whose first request is the same, field for field (module, step,
occurrence, prompt, images, inputs, options), takes the answer instead of asking again; the
answer then goes through the same reading, checks and re-asks as any other. A request sent
ahead that no call took is recorded in the trace as not used (the model was asked, and the
user pays for it), never acted on.
"""

from __future__ import annotations

import json
import threading
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any

from app.llm.base import ModuleRequest, ModuleResponse, Provider

NOT_USED = ("asked ahead of its call (the action at the point the symbolic locator predicted, "
            "or the next step's entity); not used: the loop's request came out different (another "
            "point, or the step's text changed), so it was asked again or not at all")


def asked(provider: Provider, request: ModuleRequest, model: str) -> Future[ModuleResponse]:
    """The provider's answer to `request`, computed on a daemon thread."""
    answer: Future[ModuleResponse] = Future()

    def ask() -> None:
        try:
            answer.set_result(provider.execute(request, model))
        except BaseException as exc:  # handed to whoever takes the answer, re-raised there
            answer.set_exception(exc)

    threading.Thread(target=ask, name=f"model-{request.module}", daemon=True).start()
    return answer


def request_key(request: ModuleRequest) -> str:
    """Everything a provider reads of a request, as one string: equal keys, equal answers."""
    return json.dumps([request.module, request.step_index, request.occurrence, request.prompt,
                       [i.sha256 for i in request.images], request.context,
                       request.options.model_dump(mode="json")], sort_keys=True, default=str)


@dataclass
class _Sent:
    key: str
    step_index: int | None
    answer: Future[ModuleResponse]
    row: dict[str, Any]  # the trace row the call would have written, before its outcome


@dataclass
class SentAhead:
    """The requests sent ahead and not taken yet."""

    _sent: list[_Sent] = field(default_factory=list)

    def send(self, provider: Provider, request: ModuleRequest, model: str,
             row: dict[str, Any]) -> None:
        """Send `request` now; `row` is its trace row should nobody take the answer."""
        self._sent.append(_Sent(request_key(request), request.step_index,
                                asked(provider, request, model), row))

    def take(self, request: ModuleRequest) -> Future[ModuleResponse] | None:
        """The answer sent ahead for `request`, or None when none was; the others wait for
        `settle` (their answers may still be on the way)."""
        key = request_key(request)
        taken = next((s for s in self._sent if s.key == key), None)
        if taken is None:
            return None
        self._sent.remove(taken)
        return taken.answer

    def settle(self, step_index: int | None = None) -> list[dict[str, Any]]:
        """The trace rows of the requests of step `step_index` (None: of every step) still
        waiting to be taken; forgets them."""
        done = [s for s in self._sent if step_index is None or s.step_index == step_index]
        self._sent = [s for s in self._sent if s not in done]
        return [unused_row(s) for s in done]


def unused_row(sent: _Sent) -> dict[str, Any]:
    """The trace row of a request sent ahead that no call took, with its answer if it came."""
    row = {**sent.row, "attempt": 1, "ok": False, "validation_errors": [NOT_USED],
           "raw_response": None, "latency_ms": 0.0}
    if sent.answer.done() and sent.answer.exception() is None:
        response = sent.answer.result()
        row.update(raw_response=response.text, latency_ms=response.latency_ms,
                   tokens_in=response.tokens_in, tokens_out=response.tokens_out)
    return row
