"""One missing copy of several identical parts (scene_options.missing = ["cell_2"]) makes the
job ask a person when it reaches the copy it cannot find; scoring never trips over the copy
that has no body. Every numbered part of the two- and four-cell packs (the packs with
distractors share their code path), in-process (SQLite file, pybullet DIRECT)."""

from __future__ import annotations

import re

import pytest

from app.bench.inprocess import run_one
from app.sim.products import PRODUCTS
from app.store import questions

NUMBERED = [(name, part.id) for name in ("DB", "FB")
            for part in PRODUCTS[name].parts if re.search(r"_\d+$", part.id)]


def test_every_copy_of_both_packs_is_covered():
    assert [part for name, part in NUMBERED if name == "FB"] == [f"cell_{i}" for i in (1, 2, 3, 4)]


@pytest.mark.parametrize(("product", "part_id"), NUMBERED)
def test_a_missing_copy_asks_instead_of_crashing(store, product, part_id):
    db, settings, registry = store
    run = run_one(db, settings, registry, product, {}, scene_options={"missing": [part_id]})
    assert (run["status"], run["reason"]) == ("paused", "missing_part"), run
    [prompt] = questions.list_prompts(db, run["id"])
    assert prompt.status == "open" and prompt.part["name"] == "cell", prompt
    copies = sum(1 for p in PRODUCTS[product].parts if p.name == "cell")
    # The copies still in the cell were found and measured before the one that is missing.
    assert len(run["errors_mm"]) >= copies - 1, run
    assert all(error < 20.0 for error in run["errors_mm"]), run
