"""Drawing decoding evaluated with the paper's rubric: our renderer's drawings of all seven
products, and a second set from a separate generator in another style (tests/cad_style2)."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

from app.cli import main
from app.jobs.cad_eval import evaluate_dir
from app.sim.cad import write_drawing
from app.sim.products import PRODUCTS

STYLE2 = Path(__file__).resolve().parents[1] / "cad_style2"


def test_the_products_decode_in_every_view_and_background(tmp_path):
    for name, product in PRODUCTS.items():
        for view, bg in (("isometric", "white"), ("front", "gradient"),
                         ("perspective", "#eef3e8")):
            write_drawing(product, tmp_path, stem=f"{name}_{view}", view=view, background=bg)
    rows = evaluate_dir(tmp_path)
    assert len(rows) == 3 * len(PRODUCTS) == 21
    assert all(r["score"] == 1.0 for r in rows), [(r["image"], r["score"], r["components"])
                                                   for r in rows if r["score"] < 1.0]


def test_the_second_style_set_decodes_every_drawing():
    rows = evaluate_dir(STYLE2)
    assert len(rows) >= 9
    assert len({json.loads((STYLE2 / r["image"]).with_suffix(".json").read_text())["title"]
                for r in rows}) >= 5  # several products, not one drawn nine times
    # bank_cabinet.png's white plate in cabinet oblique was read as a boxy cell while any part
    # filling 85 % of its box counted as a front view.
    assert all(r["score"] == 1.0 for r in rows), [(r["image"], r["score"], r["components"])
                                                   for r in rows if r["score"] < 1.0]


def test_the_committed_second_set_is_what_its_generator_makes():
    spec = importlib.util.spec_from_file_location("style2", STYLE2 / "generate.py")
    gen = importlib.util.module_from_spec(spec)
    sys.modules["style2"] = gen  # dataclasses look their module up while being built
    spec.loader.exec_module(gen)
    for sheet in gen.sheets():
        stored = json.loads((STYLE2 / f"{sheet.stem}.json").read_text())
        assert stored == gen.truth(sheet)
        assert (STYLE2 / f"{sheet.stem}.png").exists()


def test_eval_cad_prints_a_row_per_drawing_and_the_mean(tmp_path, capsys):
    write_drawing(PRODUCTS["DB"], tmp_path)
    main(["eval-cad", str(tmp_path)])
    out = capsys.readouterr().out
    assert "DB.png" in out and "1.000" in out and "mean of 1" in out
    with pytest.raises(SystemExit):
        main(["eval-cad", str(tmp_path / "empty")])


def test_render_cad_writes_drawing_and_truth_per_view(tmp_path, capsys):
    main(["render-cad", "DEVICE", "--out", str(tmp_path), "--view", "front"])
    truth = json.loads((tmp_path / "DEVICE_front.json").read_text())
    assert truth["components"] == ["lid", "battery", "board", "case"]
    assert truth["colors"] == ["orange", "silver", "green", "black"]
    assert truth["task"] == "Disassemble the electronic device"
    assert (tmp_path / "DEVICE_front.png").read_bytes()[:4] == b"\x89PNG"


@pytest.fixture(scope="module")
def server(server_factory):
    return server_factory(ACTFLEX_WORKERS="0")


def test_cad_decode_endpoint_returns_the_goal_modules_plan(server):
    drawing = (STYLE2 / "stool_cabinet.png").read_bytes()
    with server.client() as c:
        ok = c.post("/api/cad/decode", data={"task": "Disassemble the stool"},
                    files={"image": ("stool.png", drawing, "image/png")})
        blank = c.post("/api/cad/decode", data={"task": "x"},
                       files={"image": ("b.png", _blank(), "image/png")})
        text = c.post("/api/cad/decode", files={"image": ("a.txt", b"hello", "text/plain")})
    assert ok.status_code == 200, ok.text
    plan = ok.json()
    assert plan["components"] == ["seat", "leg", "leg", "leg", "leg", "base"]
    assert plan["disassembly_steps"][0] == "Remove the red seat"
    assert blank.status_code == 422 and blank.json()["reason"] == "decode_failed"
    assert text.status_code == 415


def _blank() -> bytes:
    import io

    from PIL import Image

    out = io.BytesIO()
    Image.new("RGB", (200, 150), "white").save(out, "PNG")
    return out.getvalue()
