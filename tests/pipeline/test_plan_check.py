"""A goal model's plan against the drawing (app/pipeline/plan_check.py): the symbolic decoder's
counts of the same drawing are evidence, a disagreement is re-asked once with the evidence, and
an answer that still disagrees is kept with a warning. The goal model is a fake OpenAI-
compatible server on 127.0.0.1 (real HTTP), the drawings the built-in products' renders."""

from __future__ import annotations

import hashlib
import io
import json

import pytest
from PIL import Image

from app.bench.fake_models import FakeModelServer
from app.config import Settings
from app.llm.base import ImageInput
from app.llm.recorder import ModuleCaller
from app.llm.registry import build_registry
from app.pipeline.job import JobInput
from app.pipeline.plan_check import (
    Evidence,
    colour_counts,
    colour_group,
    decode_checked,
    disagreements,
)
from app.pipeline.schemas import Plan
from app.sim.cad import render_exploded
from app.sim.products import DB

ONE_CELL = Plan(title="Battery pack", components=["lid", "cell", "case"],
                colors=["blue", "green", "gray"],
                disassembly_steps=["Remove the blue lid", "Remove the green cell"])


def png(image: Image.Image) -> ImageInput:
    out = io.BytesIO()
    image.save(out, "PNG")
    data = out.getvalue()
    return ImageInput(png=data, sha256=hashlib.sha256(data).hexdigest())


DB_DRAWING = ImageInput(png=render_exploded(DB), sha256="db")


@pytest.fixture(scope="module")
def fake():
    server = FakeModelServer("openai").start()
    yield server
    server.stop()


@pytest.fixture
def ask(fake):
    """ask(script, **job) -> (plan, check record, trace rows, chat requests made)."""
    registry = build_registry(Settings(openai_base_url=fake.url, model_backoff_s=0.05,
                                       model_http_retries=0))

    def run(script, cad=DB_DRAWING, **job):
        fake.script = [{"text": text} for text in script]
        before = len(fake.chat_requests())
        rows: list[dict] = []
        caller = ModuleCaller(registry=registry, sink=lambda r: rows.append(r) or len(rows))
        job = JobInput(task=DB.task, cad=cad, models={"goal": "openai:fake"}, **job)
        plan, check = decode_checked(job, caller)
        return plan, check, rows, len(fake.chat_requests()) - before

    return run


def test_the_comparison_tolerates_naming_and_says_what_differs():
    evidence = Evidence(parts=4, colours=colour_counts(["blue", "green", "green", "gray"]),
                        names=["blue lid", "green cell", "green cell", "gray case"])
    same = Plan(title="t", components=["cover", "battery", "battery", "housing"],
                colors=["Blue", "dark green", "green", "silver"], disassembly_steps=["x"])
    assert disagreements(same, evidence) == []  # other names, shades and greys agree
    assert disagreements(ONE_CELL, evidence) == ["the drawing shows 2 green parts, the plan "
                                                 "lists 1"]
    extra = same.model_copy(update={"components": [*same.components, "screw"],
                                    "colors": [*same.colors, "red"]})
    assert disagreements(extra, evidence) == ["the plan lists a red part the drawing does not "
                                              "show"]
    odd = same.model_copy(update={"components": [*same.components, "x"],
                                  "colors": [*same.colors, "mauve"]})
    assert disagreements(odd, evidence) == ["the drawing shows 4 parts, the plan lists 5"]
    assert colour_group("light grey") == colour_group("black") == "neutral"
    assert colour_group("mauve") is None


def test_an_undercounting_plan_is_reasked_with_the_evidence_and_the_correction_used(ask):
    # The fake answers one cell first; asked again it reads the drawing (both cells).
    plan, check, rows, asked = ask([ONE_CELL.model_dump_json()])
    assert asked == 2 and plan.components.count("cell") == 2
    assert check["decision"] == "re-asked" and "warnings" not in check
    assert check["disagreements"] == ["the drawing shows 2 green parts, the plan lists 1"]
    assert check["evidence"]["parts"] == 4 and check["evidence"]["colours"]["green"] == 2
    assert [a["components"].count("cell") for a in check["answers"]] == [1, 2]
    first, second = rows
    assert first["ok"] and second["ok"] and second["template"] == "goal_check.md"
    assert "the drawing shows 2 green parts, the plan lists 1" in second["prompt"]
    assert "4 parts: blue lid, green cell (2), gray case." in second["prompt"]
    assert json.dumps(ONE_CELL.components) in second["prompt"]  # its previous answer
    assert second["prompt"].startswith(first["prompt"])  # the goal prompt, then the evidence


def test_a_plan_that_keeps_disagreeing_is_kept_with_a_warning(ask):
    plan, check, rows, asked = ask([ONE_CELL.model_dump_json()] * 2)
    assert asked == 2 and len(rows) == 2  # re-asked once, never more
    assert plan == ONE_CELL and check["decision"] == "kept"
    assert check["after_reask"] == check["disagreements"]
    assert check["warnings"] == ["the drawing evidence disagrees: the drawing shows 2 green "
                                 "parts, the plan lists 1"]


def test_a_re_ask_without_a_valid_answer_keeps_the_first_plan(ask):
    plan, check, rows, asked = ask([ONE_CELL.model_dump_json()] + ["no plan, sorry"] * 3)
    assert plan == ONE_CELL and check["decision"] == "kept" and asked == 4
    assert check["reask_error"].startswith("invalid_model_output")
    assert check["kept_answer"] == "first" and check["warnings"]


def test_an_agreeing_plan_is_asked_once(ask):
    plan, check, rows, asked = ask([])
    assert asked == 1 and check["decision"] == "agreed" and check["disagreements"] == []


def test_a_drawing_the_decoder_cannot_read_leaves_the_model_plan_standing(ask):
    blank = png(Image.new("RGB", (400, 300), "white"))
    plan, check, rows, asked = ask([ONE_CELL.model_dump_json()], cad=blank)
    assert plan == ONE_CELL and asked == 1 and len(rows) == 1
    assert check["decision"] == "no_evidence" and "cannot read the drawing" in check["why"]


def test_symbolic_goals_and_the_setting_off_check_nothing(ask, fake):
    plan, check, rows, asked = ask([ONE_CELL.model_dump_json()], goal_check=False)
    assert plan == ONE_CELL and check is None and asked == 1
    rows: list[dict] = []
    caller = ModuleCaller(registry=build_registry(Settings()),
                          sink=lambda r: rows.append(r) or len(rows))
    job = JobInput(task=DB.task, cad=DB_DRAWING, models={"goal": "symbolic"})
    plan, check = decode_checked(job, caller)
    assert check is None and len(rows) == 1 and plan.components.count("cell") == 2
