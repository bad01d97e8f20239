"""The trace recorder with a registered fake provider that answers from a queue."""

from __future__ import annotations

import pytest

from app.errors import InvalidModelOutput, PartNotFound
from app.llm.base import BaseProvider, ModuleRequest, ModuleResponse
from app.llm.recorder import ModuleCaller, Prompt, extract_json
from app.llm.registry import Registry
from app.pipeline.schemas import Entity


class QueueProvider(BaseProvider):
    """Answers each request with the next queued text (or raises a queued exception)."""

    name = "queue"

    def __init__(self, answers):
        self.answers = list(answers)
        self.requests: list[ModuleRequest] = []

    def execute(self, request: ModuleRequest, model: str) -> ModuleResponse:
        self.requests.append(request)
        answer = self.answers.pop(0)
        if isinstance(answer, Exception):
            raise answer
        return ModuleResponse(text=answer, latency_ms=1.0, tokens_in=10, tokens_out=5)


def caller_with(answers, retries=2):
    provider = QueueProvider(answers)
    rows: list[dict] = []
    caller = ModuleCaller(registry=Registry([provider]), sink=lambda r: rows.append(r) or len(rows),
                          retries=retries)
    return caller, provider, rows


def call(caller, check=None):
    return caller.call(module="entity", model_id="queue:m1", schema=Entity, check=check,
                       prompt=Prompt("entity.md", "1", "name the object"), step_index=0)


def test_extract_json_ignores_fences_and_prose():
    assert extract_json('Sure!\n```json\n{"name": "lid"}\n```') == {"name": "lid"}
    assert extract_json('The answer is {"name": "lid"} as asked.') == {"name": "lid"}
    with pytest.raises(ValueError):
        extract_json("no json here")


def test_invalid_answer_is_re_asked_with_the_error_and_every_attempt_recorded():
    caller, provider, rows = caller_with(['{"colour": "blue"}', '```{"name": "lid"}```'])
    entity = call(caller)
    assert entity.name == "lid"
    assert [r["ok"] for r in rows] == [False, True]
    assert "name" in rows[0]["validation_errors"][0]
    assert "rejected" in provider.requests[1].prompt and "name" in provider.requests[1].prompt
    assert rows[1]["provider"] == "queue" and rows[1]["model"] == "m1"
    assert rows[1]["tokens_in"] == 10 and rows[1]["template_version"] == "1"


def test_world_check_failures_count_as_invalid_and_end_in_invalid_model_output():
    caller, _, rows = caller_with(['{"name": "robot"}'] * 3)
    with pytest.raises(InvalidModelOutput):
        call(caller, check=lambda e, _view: "that is the robot" if e.name == "robot" else None)
    assert len(rows) == 3 and all(r["parsed"] == {"name": "robot", "color": None, "type": None,
                                                  "action": None} for r in rows)
    assert rows[-1]["raw_response"] == '{"name": "robot"}'


def test_a_refusal_is_recorded_once_and_raised():
    caller, _, rows = caller_with([PartNotFound("no blue pixels")])
    with pytest.raises(PartNotFound):
        call(caller)
    assert len(rows) == 1 and rows[0]["validation_errors"] == ["part_not_found: no blue pixels"]
