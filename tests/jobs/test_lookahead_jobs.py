"""Calls asked ahead (job option pipeline.lookahead, app/pipeline/lookahead.py), in whole
in-process jobs against a fake OpenAI-compatible server that takes `SLOW_S` to answer: each
step's action request reaches the server while perception's is still being answered, the
answers are those asked for (one action row a step, no duplicate), with the option off the two
calls go one after the other, and in the paper's layout the next step's entity call goes out
while a step runs."""

from __future__ import annotations

import pytest
from fake_model_servers import FakeModelServer, Faults, infer_module

from app.bench.inprocess import run_one
from app.config import Settings
from app.llm.ahead import NOT_USED
from app.llm.registry import build_registry
from app.pipeline.loop import MODULES
from app.store import queries as q

SLOW_S = 0.6
MODELS = dict.fromkeys(MODULES, "openai:fake-vlm-7b")


@pytest.fixture(scope="module")
def slow():
    server = FakeModelServer("openai", faults=Faults(slow_s=SLOW_S)).start()
    yield server
    server.stop()


def arrivals(server: FakeModelServer, since: int) -> list[tuple[str, float]]:
    """(module, arrival time) of each chat request after the first `since`."""
    return [(infer_module(schema, prompt), r["at"])
            for r in server.chat_requests()[since:]
            for prompt, _images, schema in [server._unpack(r["body"])]]


def run(store, slow, lookahead: str, **layout: str):
    db, settings, _ = store
    settings = Settings(**{**settings.model_dump(), "openai_base_url": slow.url})
    since = len(slow.chat_requests())
    done = run_one(db, settings, build_registry(settings), "SB", {}, models=MODELS,
                   pipeline={"lookahead": lookahead, **layout})
    assert done["status"] == "succeeded", (done["reason"], done["error"])
    return done, arrivals(slow, since), q.job_trace(db, done["id"])


def test_each_steps_action_is_asked_while_perception_is(store, slow):
    done, asked, trace = run(store, slow, "auto")  # auto: the action model is remote
    # Each step's two requests reach the server together (in either order: the action is
    # sent from a side thread just before perception), not one answer's time apart.
    assert [m for m, _ in asked][0] == "goal" and len(asked) == 5, asked
    for pair in (asked[1:3], asked[3:5]):
        assert sorted(m for m, _ in pair) == ["action", "perception"], asked
        assert abs(pair[0][1] - pair[1][1]) < SLOW_S, asked
    steps = [[(c.module, c.ok) for c in trace if c.step_index == i and c.module in MODULES]
             for i in (0, 1)]
    assert steps == [[("perception", True), ("action", True)]] * 2  # taken, not asked twice
    assert done["metrics"]["all"] >= 0.95


def test_off_asks_one_call_after_the_other(store, slow):
    _done, asked, trace = run(store, slow, "off")
    assert [m for m, _ in asked] == ["goal", "perception", "action", "perception", "action"]
    for (_p, p_at), (_a, a_at) in (asked[1:3], asked[3:5]):
        assert a_at - p_at >= SLOW_S
    assert not any(NOT_USED in (c.validation_errors or []) for c in trace)


def test_the_papers_layout_asks_the_next_steps_entity_while_this_step_runs(store, slow):
    done, asked, trace = run(store, slow, "auto", entities="per_step", presence="matching")
    modules = [m for m, _ in asked]
    assert modules.count("entity") == 2 and modules.count("matching") == 2, asked
    # The second step's entity call goes out before the first step has asked for its
    # presence: it reads the step's text alone.
    second_entity = [i for i, m in enumerate(modules) if m == "entity"][1]
    assert second_entity < modules.index("matching"), asked
    entity_rows = [(c.step_index, c.ok) for c in trace if c.module == "entity"]
    assert entity_rows == [(0, True), (1, True)]  # each taken once, none unused
    assert done["metrics"]["all"] >= 0.95
