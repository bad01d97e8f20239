"""Requests sent ahead (app/llm/ahead.py): a call that makes the same request takes the answer
already asked for; one that makes another asks again and the early answer is recorded as not
used; every early answer still passes the call's checks."""

from __future__ import annotations

import threading

from app.llm.ahead import NOT_USED
from app.llm.base import BaseProvider, ModuleRequest, ModuleResponse
from app.llm.recorder import ModuleCaller, Prompt
from app.llm.registry import Registry
from app.pipeline.schemas import Entity


class GatedProvider(BaseProvider):
    """Answers with the prompt's last word as the entity's name once `gate` is set."""

    name = "gated"

    def __init__(self) -> None:
        self.gate = threading.Event()
        self.requests: list[ModuleRequest] = []
        self.answered = threading.Semaphore(0)  # released once per answer given

    def execute(self, request: ModuleRequest, model: str) -> ModuleResponse:
        self.requests.append(request)
        self.gate.wait(5)
        word = request.prompt.split()[-1]
        self.answered.release()
        return ModuleResponse(text=f'{{"name": "{word}"}}', latency_ms=7.0)


def caller() -> tuple[ModuleCaller, GatedProvider, list[dict]]:
    provider, rows = GatedProvider(), []
    made = ModuleCaller(registry=Registry([provider]), sink=lambda r: rows.append(r) or len(rows))
    return made, provider, rows


def ask(made: ModuleCaller, word: str, ahead: bool = False, check=None):
    request = {"module": "entity", "model_id": "gated:m", "schema": Entity, "step_index": 0,
               "prompt": Prompt("entity.md", "1", f"name the object: {word}")}
    if ahead:
        return made.ask_ahead(**request)
    return made.call(check=check, **request)


def test_a_call_making_the_request_sent_ahead_takes_its_answer():
    made, provider, rows = caller()
    ask(made, "lid", ahead=True)
    assert len(provider.requests) == 1  # sent at once, on its own thread
    provider.gate.set()
    assert ask(made, "lid").name == "lid"
    assert len(provider.requests) == 1  # not asked twice
    assert [(r["ok"], r["latency_ms"]) for r in rows] == [(True, 7.0)]
    made.settle_ahead()
    assert len(rows) == 1  # nothing left over


def test_another_request_asks_again_and_records_the_early_one_as_not_used():
    made, provider, rows = caller()
    ask(made, "lid", ahead=True)
    provider.gate.set()
    assert ask(made, "cell").name == "cell"
    assert [r.prompt.split()[-1] for r in provider.requests] == ["lid", "cell"]
    assert [r["ok"] for r in rows] == [True]  # the early one waits for the step's end
    assert provider.answered.acquire(timeout=5) and provider.answered.acquire(timeout=5)
    made.settle_ahead()
    used, unused = rows
    assert not unused["ok"] and unused["validation_errors"] == [NOT_USED]
    assert unused["prompt"].endswith("lid") and '"lid"' in unused["raw_response"]
    assert used["ok"] and used["prompt"].endswith("cell")


def test_an_early_answer_is_checked_like_any_other():
    made, provider, rows = caller()
    ask(made, "lid", ahead=True)
    provider.gate.set()
    refuse_lid = lambda entity, _view: "not a lid" if entity.name == "lid" else None  # noqa: E731
    answer = ask(made, "lid", check=refuse_lid)  # the re-ask's last word is "schema."
    assert answer.name == "schema." and len(provider.requests) == 2
    assert [r["ok"] for r in rows] == [False, True]
    assert "not a lid" in rows[0]["validation_errors"][0] and '"lid"' in rows[0]["raw_response"]


def test_a_request_nobody_took_is_recorded_when_the_step_settles():
    made, provider, rows = caller()
    ask(made, "lid", ahead=True)
    made.settle_ahead()  # the step ended before its action (the part was missing, say)
    assert len(rows) == 1 and rows[0]["validation_errors"] == [NOT_USED]
    assert rows[0]["raw_response"] is None  # no answer had come yet
    provider.gate.set()
