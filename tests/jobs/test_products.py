"""Products as data: the shipped specs, validation of uploaded ones, and whole jobs on them."""

from __future__ import annotations

import itertools
import json
import math

import pytest

from app.bench.inprocess import run_one
from app.config import Settings
from app.llm.registry import build_registry
from app.sim.products import PRODUCTS, SB, PartSpec, ProductSpec, validate_product
from app.store.db import open_database

GAP = 0.015  # the camera must see side-by-side cells apart


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    """A throwaway store and the default registry for in-process jobs."""
    path = tmp_path_factory.mktemp("products") / "jobs.db"
    settings = Settings(database_url=f"sqlite:///{path}", workers=0)
    return open_database(settings.database_url), settings, build_registry(settings)


def test_the_products_are_valid_and_their_cells_stand_apart():
    assert set(PRODUCTS) == {"SB", "DB", "SBDS", "DBDS", "FB", "DEVICE", "DBP"}
    for product in PRODUCTS.values():
        validate_product(product)
        if product.name == "DBP":
            continue  # packed 5 mm apart on purpose: no room for a finger between its cells
        cells = [p for p in product.parts if p.type == "cell"]
        for a, b in itertools.combinations(cells, 2):
            if abs(a.position[2] - b.position[2]) > 1e-6:
                continue  # stacked, not side by side
            gaps = [abs(a.position[k] - b.position[k]) - (a.size[k] + b.size[k]) / 2
                    for k in (0, 1)]
            assert max(gaps) >= GAP, (product.name, a.id, b.id)
    assert PRODUCTS["DBDS"].removal_order()[0] == "lid"
    assert len([p for p in PRODUCTS["FB"].parts if p.type == "cell"]) == 4
    assert PRODUCTS["DEVICE"].removal_order() == ["lid", "battery", "board"]


def _with(part_id: str, **changes) -> ProductSpec:
    parts = [p.model_copy(update=changes) if p.id == part_id else p for p in SB.parts]
    return SB.model_copy(update={"parts": parts})


@pytest.mark.parametrize(("spec", "message"), [
    (_with("lid", position=(0.0, 0.0, 0.2)), "floats"),
    (_with("cell", position=(0.0, 0.0, 0.07)), "floats"),
    (_with("lid", position=(0.5, 0.0, 0.1175)), "overlap"),
    (_with("cell", size=(0.20, 0.12, 0.08)), "floats"),
    (_with("lid", rests_on=["nothing"]), "unknown part"),
    (_with("lid", color="mauve"), "unknown colour"),
    (_with("lid", rests_on=[]), "exactly one part"),
], ids=["lid-in-the-air", "cell-sunk-in-case", "lid-beside", "cell-too-tall", "unknown-support",
        "unknown-colour", "two-bases"])
def test_validation_refuses_specs_that_cannot_be_built(spec, message):
    with pytest.raises(ValueError, match=message):
        validate_product(spec)


def test_two_parts_in_the_same_place_do_not_fit():
    twin = PartSpec(**{**SB.part("cell").model_dump(), "id": "cell_b"})
    with pytest.raises(ValueError, match="overlap"):
        validate_product(SB.model_copy(update={"parts": [*SB.parts, twin]}))


@pytest.mark.parametrize("product", ["SBDS", "DBDS", "FB", "DEVICE"])
def test_stacked_four_cell_and_device_jobs_succeed_on_the_panda(bench, product):
    row = run_one(*bench, product, {"x": 0.0, "y": 0.0, "z": 0.0})
    assert row["status"] == "succeeded", (row["reason"], row["error"])
    assert row["metrics"]["all"] >= 0.9, row["metrics"]
    spec = PRODUCTS[product]
    assert row["components"] == [spec.part(i).name for i in spec.removal_order()]
    assert len(row["errors_mm"]) == len(spec.parts) - 1 and max(row["errors_mm"]) <= 10.0, row


def test_a_product_moved_5cm_between_steps_is_found_again(bench):
    """Continuous sensing (paper R4): a bump after the lid comes off; the cells are still found."""
    db, settings, registry = bench
    row = run_one(db, settings, registry, "DB", {"x": 0.0, "y": 0.0, "z": 0.0},
                  scene_options={"disturb": {"after_step": 0, "dx": 0.05, "dy": 0.0}})
    assert row["status"] == "succeeded", (row["reason"], row["error"])
    assert row["metrics"]["all"] >= 0.9, row["metrics"]
    from app.store import queries as q

    job = q.list_jobs(db, limit=1)[0]
    steps = q.job_steps(db, job.id)
    assert job.scene_options == {"disturb": {"after_step": 0, "dx": 0.05, "dy": 0.0}}
    # The cells were perceived where they are now, 5 cm along x from where they started.
    nominal = {p.id: p.position[0] for p in PRODUCTS["DB"].parts}
    for step in steps[1:]:
        kp = step.keypoint
        assert kp["error_mm"] <= 10.0, kp
        assert math.isclose(kp["truth_world"][0], nominal[kp["truth_part"]] + 0.05, abs_tol=0.01)
        assert math.isclose(kp["point_world"][0], kp["truth_world"][0], abs_tol=0.01)


# ---- over HTTP ---------------------------------------------------------------------------

BOX = {"name": "BOX", "title": "A lid on a case", "task": "Disassemble the box",
       "parts": [{"id": "case", "name": "case", "type": "case", "color": "gray",
                  "size": [0.3, 0.2, 0.06], "position": [0, 0, 0.03]},
                 {"id": "lid", "name": "lid", "type": "lid", "color": "blue",
                  "size": [0.26, 0.16, 0.015], "position": [0, 0, 0.0675],
                  "rests_on": ["case"]}]}


@pytest.fixture(scope="module")
def server(server_factory):
    return server_factory(ACTFLEX_WORKERS="0")


def test_scenes_serve_spec_parts_and_ground_truth_order(server):
    with server.client() as c:
        names = [s["name"] for s in c.get("/api/scenes").json()]
        dbds = c.get("/api/scenes/DBDS").json()
        assert c.get("/api/scenes/NOPE").status_code == 404
    assert names[:6] == ["SB", "DB", "SBDS", "DBDS", "FB", "DEVICE"]
    assert dbds["order"] == ["lid", "cell_3", "cell_4", "cell_1", "cell_2"]
    assert dbds["ground_truth"]["components"] == ["lid", "cell", "cell", "cell", "cell", "case"]
    assert len(dbds["parts"]) == 6 and dbds["base"] == "case"


def test_an_uploaded_scene_is_validated_stored_and_usable(server, sb_drawing):
    floating = json.loads(json.dumps(BOX))
    floating["name"] = "FLOAT"
    floating["parts"][1]["position"] = [0, 0, 0.2]
    with server.client() as c:
        bad = c.post("/api/scenes", json=floating)
        assert bad.status_code == 422 and "floats" in bad.json()["detail"]
        assert c.post("/api/scenes", json={"name": "X"}).status_code == 422
        made = c.post("/api/scenes", json=BOX)
        assert made.status_code == 201, made.text
        assert made.json()["order"] == ["lid"]
        assert c.post("/api/scenes", json=BOX).status_code == 409
        assert c.get("/api/scenes/BOX/cad").headers["content-type"] == "image/png"
        job = c.post("/api/jobs", data={"task": "Disassemble the box", "scene": "BOX",
                                        "scene_options": '{"disturb": {"after_step": 0, '
                                                         '"dx": 0.05}}'},
                     files={"cad_image": ("box.png", sb_drawing, "image/png")})
        assert job.status_code == 202, job.text
        assert c.get(f"/api/jobs/{job.json()['id']}").json()["scene_options"]["disturb"][
            "dx"] == 0.05
        refused = c.post("/api/jobs", data={"task": "t", "scene": "SB",
                                            "scene_options": '{"shake": 1}'},
                         files={"cad_image": ("sb.png", sb_drawing, "image/png")})
        assert refused.status_code == 422
