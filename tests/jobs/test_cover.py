"""scene_options.cover: a part with a skirt hides what lies under it from the work camera
until it is lifted; the option, the simulated cell, and SB jobs in both orders."""

from __future__ import annotations

import pybullet as p
import pytest

from app.bench.inprocess import run_one
from app.bench.rehearsal import WRONG_ORDER
from app.errors import BadInput
from app.jobs.options import SceneOptions, parse_form_json
from app.sim.cell import SimCell
from app.sim.products import PRODUCTS, SB, validate_product
from app.sim.robot import load_template
from app.sim.world import skirt_walls
from app.store import queries as q
from app.store.questions import list_prompts
from app.vision.segment import color_mask


def test_the_option_names_a_part_and_refuses_a_blank_one():
    options = parse_form_json('{"cover": {"part": "lid"}}', "scene_options", SceneOptions)
    assert options.cover.part == "lid"
    with pytest.raises(BadInput, match=r"scene_options\.cover\.part: .*blank"):
        parse_form_json('{"cover": {"part": " "}}', "scene_options", SceneOptions)
    with pytest.raises(BadInput, match=r"scene_options\.cover"):
        parse_form_json('{"cover": {"part": "lid", "depth": 1}}', "scene_options", SceneOptions)


def test_every_built_in_lid_gets_a_skirt_that_cuts_into_nothing():
    for product in PRODUCTS.values():
        validate_product(product)
        assert len(skirt_walls(product, "lid")) == 4  # ValueError on any overlap
    assert skirt_walls(SB, "cell") == []  # nothing but the case under it


def green_pixels(cover: bool) -> tuple[int, list[str]]:
    cell = SimCell(SB, load_template("panda"))
    try:
        covered = cell.cover(["lid"]) if cover else []
        return int(color_mask(cell.sense().rgb, "green").astype(bool).sum()), covered
    finally:
        cell.close()


def test_the_skirted_lid_hides_the_cell_from_the_work_camera():
    seen, _ = green_pixels(cover=False)
    hidden, covered = green_pixels(cover=True)
    assert seen > 200
    assert covered == ["lid"] and hidden == 0


def test_the_skirt_survives_a_restore_and_a_withheld_lid_comes_back_with_it():
    cell = SimCell(SB, load_template("panda"))
    try:
        cell.cover(["lid"])
        state = cell.snapshot()
        cell.restore(state)
        assert color_mask(cell.sense().rgb, "green").astype(bool).sum() == 0
        assert len(p.getVisualShapeData(cell.scene.parts["lid"], physicsClientId=cell.cid)) == 5
    finally:
        cell.close()
    cell = SimCell(SB, load_template("panda"))
    try:
        cell.withhold(["lid"])
        assert cell.cover(["lid"]) == ["lid"]
        cell.place_missing(["lid"])
        assert len(p.getVisualShapeData(cell.scene.parts["lid"], physicsClientId=cell.cid)) == 5
        assert color_mask(cell.sense().rgb, "green").astype(bool).sum() == 0
    finally:
        cell.close()


COVER = {"cover": {"part": "lid"}}


def test_a_right_order_job_with_a_covered_lid_succeeds(store):
    db, settings, registry = store
    run = run_one(db, settings, registry, "SB", {}, scene_options=COVER,
                  pipeline={"memory": False})
    assert run["status"] == "succeeded", (run["reason"], run["error"])
    assert run["components"] == ["lid", "cell"]


def wrong_order_job(store, rehearse: bool) -> tuple[dict, list]:
    db, settings, registry = store
    run = run_one(db, settings, registry, "SB", {}, scene_options=COVER, models=WRONG_ORDER,
                  pipeline={"rehearse": rehearse, "memory": False})
    return run, q.events_after(db, run["id"], 0, 10_000)


def test_a_wrong_order_job_with_rehearsal_lifts_the_covering_lid_first(store):
    run, events = wrong_order_job(store, rehearse=True)
    assert run["status"] == "succeeded", (run["reason"], run["error"])
    assert list_prompts(store[0], run["id"]) == []
    assert [(e.data["from_step"], e.data["steps"]) for e in events
            if e.type == "plan.reordered"] == [
        (0, ["Remove the blue lid", "Remove the green cell"])]
    assert run["components"] == ["lid", "cell"]


def test_without_rehearsal_a_wrong_order_job_asks_a_person(store):
    run, _ = wrong_order_job(store, rehearse=False)
    # The cell is not in view at the first step, so it asks at once.
    assert (run["status"], run["reason"]) == ("paused", "missing_part"), run["error"]
    assert len(list_prompts(store[0], run["id"])) == 1
