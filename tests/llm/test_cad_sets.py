"""Drawing sets from generators written apart from the decoder and from each other:
tests/cad_tune (the decoder was tuned on its seeds), tests/cad_style4, tests/cad_style5,
tests/cad_style6 and tests/cad_style7 (held out: measured, never looked at while tuning; the
decoder was tuned on other seeds of the fourth and sixth generators). The floors guard against
regressions and sit under today's means (docs/RESULTS.md, "Drawing decoder: general mechanisms"
and the rounds after it); they are not the goal, which is 0.9 on styles the decoder was never
tuned on."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.jobs.cad_eval import evaluate_dir
from app.vision.colors import COLOR_RGB

TESTS = Path(__file__).resolve().parents[1]
FLOORS = {"cad_tune": 0.8, "cad_style4": 0.45, "cad_style5": 0.7, "cad_style6": 0.55,
          "cad_style7": 0.45}
SHEETS = {"cad_tune": 30, "cad_style4": 26, "cad_style5": 12, "cad_style6": 16,
          "cad_style7": 16}  # as committed


@pytest.mark.parametrize("name", sorted(FLOORS))
def test_the_set_holds_its_floor_and_its_truth_is_well_formed(name):
    folder = TESTS / name
    truths = [json.loads(p.read_text()) for p in sorted(folder.glob("*.json"))]
    assert len(truths) == SHEETS[name]
    for t in truths:
        assert len(t["components"]) == len(t["colors"]) >= 2 and t["task"]
        assert set(t["colors"]) <= set(COLOR_RGB)
    rows = evaluate_dir(folder)
    assert len(rows) == len(truths)
    mean = sum(r["score"] for r in rows) / len(rows)
    assert mean >= FLOORS[name], f"{name}: mean {mean:.3f} under its floor {FLOORS[name]}"
