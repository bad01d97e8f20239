"""What a trace row says of a model's answer beyond the text, read from real HTTP replies of
Ollama and OpenAI-compatible servers on 127.0.0.1: why the model stopped (a max_tokens cut is
"length", not just broken JSON), the model the server ran, cached prompt tokens, and the cost
the configured prices give."""

from __future__ import annotations

import numpy as np
import pytest
from fake_model_servers import FakeModelServer
from test_providers import entity, make_caller, perceive

from app.errors import InvalidModelOutput
from app.llm.base import ModelPrice
from app.llm.registry import Registry
from app.pipeline.job import image_input

PRICES = {"openai:vl-test": {"input": 2.0, "output": 8.0, "cached_input": 0.5}}


@pytest.fixture
def openai():
    server = FakeModelServer("openai", served=("vl-test",), reports_model="vl-test-0613",
                             cached_tokens=30).start()
    yield server
    server.stop()


@pytest.fixture
def ollama():
    server = FakeModelServer("ollama", reports_model="qwen2.5vl:7b-q4_K_M").start()
    yield server
    server.stop()


def test_an_openai_answer_records_its_finish_reason_model_cached_tokens_and_cost(openai):
    caller, rows = make_caller(openai.url, model_prices=PRICES)
    entity(caller)
    [row] = rows
    assert row["finish_reason"] == "stop" and row["response_model"] == "vl-test-0613"
    assert row["tokens_cached"] == 30 and row["tokens_in"] > 30 and row["tokens_out"] > 0
    expected = ((row["tokens_in"] - 30) * 2.0 + 30 * 0.5 + row["tokens_out"] * 8.0) / 1e6
    assert row["cost"] == pytest.approx(expected)


def test_a_provider_wide_price_applies_and_no_price_leaves_the_cost_unknown(openai):
    caller, rows = make_caller(openai.url, model_prices={"openai": {"input": 1, "output": 1}})
    entity(caller)
    # Without cached_input, cached tokens cost what input tokens cost.
    assert rows[-1]["cost"] == pytest.approx((rows[-1]["tokens_in"] + rows[-1]["tokens_out"])
                                             / 1e6)
    caller, rows = make_caller(openai.url)
    entity(caller)
    assert rows[-1]["cost"] is None and rows[-1]["tokens_in"] > 0


def test_an_ollama_answer_cut_at_max_tokens_says_length_on_every_attempt(ollama):
    model = "ollama:qwen2.5vl:7b"
    caller, rows = make_caller(ollama_url=ollama.url, options={model: {"max_tokens": 4}})
    rgb = np.full((480, 640, 3), 180, np.uint8)
    rgb[250:350, 340:460] = (40, 70, 210)
    with pytest.raises(InvalidModelOutput):
        perceive(caller, image_input(rgb), model)  # '{"point_2d": [39' has no point
    assert len(rows) == 3 and not any(r["ok"] for r in rows)
    assert {r["finish_reason"] for r in rows} == {"length"}
    assert {r["tokens_out"] for r in rows} == {4}
    assert {len(r["raw_response"]) for r in rows} == {16}  # cut where the tokens ran out
    assert {r["num_predict"] for r in (q["body"]["options"] for q in ollama.chat_requests())} \
        == {4}
    assert {r["response_model"] for r in rows} == {"qwen2.5vl:7b-q4_K_M"}
    assert {r["tokens_cached"] for r in rows} == {None}  # Ollama reports none


def test_a_cut_the_lenient_reader_mended_is_accepted_but_says_length(ollama):
    """The entity's one required field fits in four tokens: json-repair closes the object,
    the answer passes, and only the finish reason tells it was cut."""
    model = "ollama:qwen2.5vl:7b"
    caller, rows = make_caller(ollama_url=ollama.url, options={model: {"max_tokens": 4}})
    assert entity(caller, model).name == "lid"
    [row] = rows
    assert row["ok"] and row["finish_reason"] == "length" and row["repairs"]


def test_an_uncut_ollama_answer_says_stop(ollama):
    caller, rows = make_caller(ollama_url=ollama.url)
    entity(caller, "ollama:qwen2.5vl:7b")
    assert rows[0]["ok"] and rows[0]["finish_reason"] == "stop"


def test_prices_are_checked_when_the_registry_is_built():
    with pytest.raises(ValueError, match="the price of 'openai:x'"):
        Registry(prices={"openai:x": {"input": -1, "output": 2}})
    with pytest.raises(ValueError, match="the price of 'openai:y'"):
        Registry(prices={"openai:y": {"input": 1, "output": 2, "per_call": 3}})
    price = ModelPrice(input=1.0, output=3.0, cached_input=0.25)
    assert price.cost(None, None) is None  # the server counted nothing
    assert price.cost(100, None, 400) == pytest.approx(100 * 0.25 / 1e6)  # at most tokens_in
