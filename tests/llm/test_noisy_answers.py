"""A noisy model's answers: lenient parsing with named repairs, keypoints checked against the
image, the cell's action rules, entities from the plan, and a motion failure that looks again."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from app.errors import RuleViolation
from app.llm.answers import parse_answer
from app.llm.base import BaseProvider, ImageInput, ModelOptions, ModuleResponse
from app.llm.images import MARK_RGB, Prepared
from app.llm.recorder import ModuleCaller, Prompt, Rejection
from app.llm.registry import Registry
from app.pipeline.cell import CellInfo
from app.pipeline.keypoint_check import KeypointCheck
from app.pipeline.plan_entities import entity_from_plan
from app.pipeline.rules import action_problem, enforce
from app.pipeline.schemas import Action, Entity, Keypoint, Plan
from app.vision.segment import color_mask

KEYPOINT_SCHEMA = Keypoint.model_json_schema()


# ---- parsing -----------------------------------------------------------------------------


@pytest.mark.parametrize("text, repair", [
    ('{"point_2d": [220, 140], "label": "lid",}', "repaired malformed JSON"),
    ('{"point_2d": [220, 140], "label": "lid"', "cut off"),
    ('[{"point_2d": [220, 140], "label": "lid"}]', "unwrapped a one-element list"),
    ('{"point_2d": ["220", "140"], "label": "lid"}', "converted quoted numbers in point_2d"),
    ('I found it: {"point_2d": [220, 140], "label": "lid"} (the blue one)', "prose"),
])
def test_each_repair_is_made_and_named(text: str, repair: str) -> None:
    value, repairs = parse_answer(text, KEYPOINT_SCHEMA)
    assert value["point_2d"] == [220, 140] and value["label"] == "lid"
    assert any(repair in r for r in repairs), repairs


def test_a_clean_answer_needs_no_repair_and_garbage_is_refused() -> None:
    assert parse_answer('```json\n{"label": "lid"}\n```') == ({"label": "lid"}, [])
    with pytest.raises(ValueError):
        parse_answer("I cannot see any lid in this picture.")


class OneShot(BaseProvider):
    """A provider answering from a list, remembering what it was sent."""

    name = "fake"

    def __init__(self, answers: list[str]):
        self.answers, self.requests = list(answers), []

    def execute(self, request, model):
        self.requests.append(request)
        return ModuleResponse(text=self.answers.pop(0), latency_ms=1.0)


def _frame(width: int = 640, height: int = 480) -> ImageInput:
    rgb = np.full((height, width, 3), 200, np.uint8)
    return ImageInput(png=b"\x89PNG fake", sha256="f" * 64, rgb=rgb)


def test_quoted_numbers_are_mapped_from_the_models_convention() -> None:
    # Before, "500" skipped the 0-1000 mapping and was used as a pixel.
    provider = OneShot(['{"point_2d": ["500", "250"], "label": "lid"}'])
    rows: list[dict] = []
    caller = ModuleCaller(registry=Registry([provider], options={
        "fake": ModelOptions(coords="norm1000").model_dump()}), sink=lambda r: rows.append(r) or 1)
    kp = caller.call(module="perception", model_id="fake:m", schema=Keypoint,
                     prompt=Prompt("p.md", "1", "find it"), images=[_frame()])
    assert kp.point_2d == (320.0, 120.0)
    assert rows[-1]["repairs"] == ["converted quoted numbers in point_2d"]


def test_a_rejected_point_is_re_asked_in_the_models_coordinates_with_the_point_marked() -> None:
    provider = OneShot(['{"point_2d": [900, 900], "label": "lid"}',
                        '{"point_2d": [500, 500], "label": "lid"}'])
    saved: list[bytes] = []
    caller = ModuleCaller(registry=Registry([provider], options={
        "fake": ModelOptions(coords="norm1000").model_dump()}), sink=lambda r: 1,
        save_image=lambda png: saved.append(png) or "sha")

    def check(kp: Keypoint, view: Prepared):
        u, v = kp.point_2d
        if u > 400:
            mu, mv = view.model_point(u, v)
            return Rejection(f"nothing at ({mu:.0f}, {mv:.0f}); coordinates run {view.extent()}",
                             mark=(u, v))
        return None

    kp = caller.call(module="perception", model_id="fake:m", schema=Keypoint,
                     prompt=Prompt("p.md", "1", "find it"), images=[_frame()], check=check)
    assert kp.point_2d == (320.0, 240.0)
    again = provider.requests[1]
    assert "nothing at (900, 900); coordinates run 0-1000 on both axes" in again.prompt
    marked = again.images[0].rgb
    assert (marked == MARK_RGB).all(axis=2).sum() > 50  # the ring and cross are there
    assert (marked[432, 576] == MARK_RGB).all()  # at the refused point, in pixels
    assert saved and not color_mask(marked, "purple").any()  # and gone after cleanup


# ---- keypoints against the image ----------------------------------------------------------


def _scene() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A beige table, a blue lid on a grey case, a green cell and a marker; heights per pixel."""
    rgb = np.full((480, 640, 3), (225, 215, 190), np.uint8)
    heights = np.zeros((480, 640), np.float32)
    rgb[150:330, 180:460] = (110, 110, 115)
    heights[150:330, 180:460] = 0.05
    rgb[170:310, 200:440] = (40, 80, 200)
    heights[170:310, 200:440] = 0.06
    rgb[380:450, 40:150] = (40, 170, 60)
    heights[380:450, 40:150] = 0.02
    rgb[400:460, 520:580] = 20  # the marker
    rgb[415:445, 535:565] = 240
    marker = np.array([[520, 400], [579, 400], [579, 459], [520, 459]], np.float64)
    return rgb, heights, marker


def _check(color: str = "blue", name: str = "lid") -> KeypointCheck:
    rgb, heights, marker = _scene()
    return KeypointCheck(rgb=rgb, heights=heights, color=color, name=name, marker=marker)


PIXELS = Prepared(images=[], sent_size=(640, 480), original_size=(640, 480))
NORM = Prepared(images=[], coords="norm1000", sent_size=(640, 480), original_size=(640, 480))


def kp(u: float, v: float, box=None) -> Keypoint:
    return Keypoint(point_2d=(u, v), label="lid", bbox_2d=box)


def test_a_point_near_the_part_is_accepted_and_refined_to_its_centre() -> None:
    check = _check()
    assert check(kp(215, 300), PIXELS) is None  # 25 px inside a corner, 20 px of noise
    assert np.hypot(check.refined[0] - 319.5, check.refined[1] - 239.5) < 3


@pytest.mark.parametrize("point, words", [
    ((550, 430), "ArUco marker"),  # a confused model's favourite
    ((95, 415), "no blue"),  # the green cell
    ((600, 60), "no blue"),  # bare table, far from everything
])
def test_points_on_the_wrong_object_are_rejected_with_a_mark(point, words) -> None:
    problem = _check()(kp(*point), PIXELS)
    assert isinstance(problem, Rejection) and words in problem.message
    assert problem.mark == point


def test_out_of_image_is_told_in_the_models_convention() -> None:
    problem = _check()(kp(700, 100), NORM)
    assert "(1094, 208)" in problem and "0-1000 on both axes" in problem
    elsewhere = _check()(kp(600, 60), NORM)  # a pixel answer read as 0-1000 lands off the lid
    assert "(938, 125)" in elsewhere.message and "0-1000 on both axes" in elsewhere.message


def test_a_grey_point_on_the_bare_table_is_rejected_by_depth() -> None:
    rgb, heights, marker = _scene()
    rgb[20:80, 20:120] = (110, 110, 115)  # a grey patch printed on the table: no height
    check = KeypointCheck(rgb=rgb, heights=heights, color="gray", name="case", marker=marker)
    problem = check(kp(70, 50), PIXELS)
    assert isinstance(problem, Rejection) and "bare table" in problem.message


def test_boxes_are_bounds_checked_and_clipped() -> None:
    check = _check()
    assert "not a box" in str(check(kp(300, 240, (400, 100, 200, 300)), PIXELS))
    assert "wholly outside" in str(check(kp(300, 240, (700, 500, 900, 700)), PIXELS))
    assert check(kp(300, 240, (-200, -50, 900, 700)), PIXELS) is None
    assert check.clipped_bbox == (0.0, 0.0, 639.0, 479.0)


# ---- the cell's rules ---------------------------------------------------------------------

INFO = CellInfo(robot="panda", robot_card="", primitives=["pick_and_place", "drag"],
                marker_dictionary="DICT_4X4_50", marker_id=0, marker_length=0.05,
                marker_to_base=(-0.4, -0.8, 0.05), deposit=(0.0, 0.6, 0.4), reach=0.855,
                table_z=0.0, table_xy=[(-1.2, -1.0), (1.2, -1.0), (1.2, 1.4), (-1.2, 1.4)])
LID = Entity(name="lid", color="blue", type="lid", action="remove")
POINT = (0.3, -0.2, 0.06)


def action(kind="pick_and_place", move_from=(0.3, -0.2, 0.11), move_to=(0.0, 0.6, 0.4),
           object_id="lid") -> Action:
    return Action(type=kind, object_id=object_id, move_from=move_from, move_to=move_to,
                  description="")


@pytest.mark.parametrize("bad, words", [
    (action(move_to=(0.4, 0.1, 0.3)), "not the deposit"),
    (action(object_id="case"), "not this step's part"),
    (action(move_from=(0.4, -0.2, 0.11)), "from the perceived part"),
    (action(move_from=(0.3, -0.2, -0.05)), "must lie between"),
    (action(move_to=(0.0, 0.6, -0.02)), "not above the table"),
    (action("drag", move_to=(0.35, -0.2, 0.11)), "use pick_and_place"),
])
def test_actions_outside_the_rules_are_refused(bad: Action, words: str) -> None:
    problem = action_problem(bad, LID, POINT, INFO)
    assert problem and words in problem
    with pytest.raises(RuleViolation):
        enforce(bad, LID, POINT, INFO)


def test_a_drag_is_bounded_and_stays_on_the_table() -> None:
    push = Entity(name="lid", color="blue", type="lid", action="push")
    assert action_problem(action("drag", move_to=(0.4, -0.2, 0.11)), push, POINT, INFO) is None
    assert "at most" in action_problem(action("drag", move_to=(0.6, -0.2, 0.11)), push, POINT,
                                       INFO)
    small = replace(INFO, table_xy=[(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)])
    edge = (0.4, -0.2, 0.06)
    off = action("drag", move_from=(0.4, -0.2, 0.11), move_to=(0.5, -0.2, 0.11))
    assert "off the table" in action_problem(off, push, edge, small)


def test_good_actions_pass() -> None:
    assert action_problem(action(), LID, POINT, INFO) is None
    assert action_problem(action(object_id="The Blue lid"), LID, POINT, INFO) is None


# ---- entities from the plan ------------------------------------------------------------


def test_entities_come_from_the_plan_components() -> None:
    plan = Plan(title="t", components=["lid", "cell", "cell", "case"],
                colors=["blue", "green", "green", "gray"],
                disassembly_steps=["Remove the blue lid", "Remove the green cells", "Lift x"])
    assert entity_from_plan(plan, "Remove the blue lid") == Entity(
        name="lid", color="blue", type="lid", action="remove")
    assert entity_from_plan(plan, "Remove the green cells").name == "cell"
    assert entity_from_plan(plan, "Take out the screws") is None


def test_a_re_ask_lists_every_rejection_so_far() -> None:
    # A deterministic model asked the same question twice answers the same; the history
    # makes each re-ask a new question.
    provider = OneShot(['{"name": "robot"}', '{"name": "table"}', '{"name": "lid"}'])
    caller = ModuleCaller(registry=Registry([provider]), sink=lambda r: 1)
    entity = caller.call(module="entity", model_id="fake:m", schema=Entity,
                         prompt=Prompt("e.md", "1", "name it"),
                         check=lambda e, _view: None if e.name == "lid" else f"not {e.name}")
    assert entity.name == "lid"
    third = provider.requests[2].prompt
    assert "1. not robot\n2. not table" in third


# ---- the fake servers' faults ----------------------------------------------------------


def test_fault_modes_are_seeded_and_do_what_they_say() -> None:
    import json

    from app.bench.fake_models import Faults, garble, perturb_keypoint

    rgb, _, _ = _scene()
    good = {"point_2d": [320.0, 240.0], "label": "lid", "bbox_2d": [200.0, 170.0, 440.0, 310.0]}
    wrong = Faults(seed=1, wrong_object=1.0)
    first = perturb_keypoint(good, rgb, "blue", wrong, wrong.rng("p", []))
    again = perturb_keypoint(good, rgb, "blue", wrong, wrong.rng("p", []))
    assert first == again  # seeded by the request
    u, v = (int(c) for c in first["point_2d"])
    assert not (200 <= u < 440 and 170 <= v < 310)  # off the lid: another colour or the edge
    noisy = Faults(seed=1, keypoint_noise_px=20)
    moved = [perturb_keypoint(good, rgb, "blue", noisy, noisy.rng(f"p{i}", []))["point_2d"]
             for i in range(200)]
    spread = np.std(np.array(moved) - good["point_2d"], axis=0)
    assert np.all((spread > 16) & (spread < 24))  # sigma 20 px per axis
    broken = garble("perception", good, Faults(broken_json=1.0), Faults().rng("b", []))
    with pytest.raises(json.JSONDecodeError):
        json.loads(broken)
    assert parse_answer(broken, KEYPOINT_SCHEMA)[0] == good
    quoted = garble("perception", good, Faults(quoted_numbers=1.0, list_wrapped=1.0),
                    Faults().rng("q", []))
    assert json.loads(quoted)[0]["point_2d"] == ["320.0", "240.0"]
