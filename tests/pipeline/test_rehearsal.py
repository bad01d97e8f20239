"""Rehearsal before a pick (issue 19, item 1, its first slice): the belief of what rests on
what from a real frame, the rule on boxes, the wrong-order plan (the goal model
"symbolic:bottom-first"), and a wrong-order SB job with rehearsal on and off."""

from __future__ import annotations

import math

import pytest

from app.bench.inprocess import run_one
from app.bench.rehearsal import WRONG_ORDER, failed_motions
from app.llm.symbolic.provider import bottom_first
from app.pipeline.belief import Belief, Box, Rehearsal, move_ahead, plan_colours
from app.pipeline.schemas import Entity, PipelineOptions, Plan
from app.pipeline.sensing import prepare
from app.sim.cell import SimCell
from app.sim.products import PRODUCTS, SB, PartSpec, ProductSpec, validate_product
from app.sim.robot import load_template
from app.store import queries as q
from app.store.questions import list_prompts

SB_PLAN = Plan(title="SB", components=["lid", "cell", "case"], colors=["blue", "green", "gray"],
               disassembly_steps=["Remove the blue lid", "Remove the green cell"])


def box(color: str, lo: tuple[float, float], hi: tuple[float, float], top: float) -> Box:
    return Box(color=color, names=[color], lo=lo, hi=hi, top_m=top, pixels=1000)


def test_the_rule_needs_overlap_and_a_higher_top():
    lid = box("blue", (0.0, 0.0), (0.3, 0.2), 0.125)
    cell = box("green", (0.05, 0.05), (0.25, 0.15), 0.11)
    beside = box("green", (0.4, 0.0), (0.6, 0.2), 0.125)
    assert lid.rests_on(cell) and not cell.rests_on(lid)
    assert not beside.rests_on(cell)  # higher, but elsewhere
    level = box("green", (0.1, 0.05), (0.3, 0.15), 0.112)
    assert not level.rests_on(cell) and not cell.rests_on(level)  # neighbours at one height


def test_a_later_step_moves_ahead():
    assert move_ahead(["a", "b", "c", "d"], 1, 3) == ["a", "d", "b", "c"]


def test_the_bottom_first_goal_model_reverses_the_steps():
    plan = SB_PLAN.model_dump()
    assert bottom_first(plan)["disassembly_steps"] == ["Remove the green cell",
                                                       "Remove the blue lid"]
    assert plan["disassembly_steps"][0] == "Remove the blue lid"  # the original is untouched


def test_rehearsal_is_off_by_default():
    assert PipelineOptions().rehearse is False


def test_the_belief_from_a_real_frame_of_sb_has_the_lid_on_the_cell():
    cell = SimCell(SB, load_template("panda"))
    try:
        info = cell.describe()
        belief = Belief(plan_colours(SB_PLAN))
        belief.observe(prepare(cell.sense(), info), info)
    finally:
        cell.close()
    by_colour = {b.color: b for b in belief.parts}
    assert set(by_colour) == {"blue", "green", "gray"}
    lid, green = by_colour["blue"], by_colour["green"]
    assert lid.rests_on(green)
    assert [b.label() for b in belief.on_top_of(green)] == ["the blue lid"]
    assert belief.on_top_of(lid) == []
    assert lid.top_m == pytest.approx(0.125, abs=0.005)  # case 60 + cell 50 + lid 15 mm


def wrong_order_job(store, rehearse: bool) -> tuple[dict, list]:
    db, settings, registry = store
    run = run_one(db, settings, registry, "SB", {}, models=WRONG_ORDER,
                  pipeline={"rehearse": rehearse, "memory": False})
    return run, q.events_after(db, run["id"], 0, 10_000)


def test_a_wrong_order_job_with_rehearsal_does_the_lid_first(store):
    db = store[0]
    run, events = wrong_order_job(store, rehearse=True)
    assert run["status"] == "succeeded", (run["reason"], run["error"])
    assert list_prompts(db, run["id"]) == []
    assert failed_motions(db, run["id"]) == 0
    rehearsals = [e.data["rehearsal"] for e in events if e.type == "step.rehearsal"
                  and e.data["rehearsal"]["kind"] == "rule"]
    first = rehearsals[0]
    assert first["predicted"] == "fails: the blue lid rests on the green cell"
    assert first["decided"] == "reorder" and first["moved_step"] == 1
    assert {b["part"] for b in first["believed"]} >= {"the blue lid", "the green cell"}
    assert [r["decided"] for r in rehearsals[1:]] == ["go", "go"]
    assert rehearsals[2]["removed_so_far"][0]["part"] == "the blue lid"
    reordered = [e.data for e in events if e.type == "plan.reordered"]
    assert reordered == [{"from_step": 0, "why": "rehearsal", "steps": ["Remove the blue lid",
                                                    "Remove the green cell"]}]
    job, steps = q.job_with_steps(db, run["id"])
    assert job.plan["disassembly_steps"] == ["Remove the blue lid", "Remove the green cell"]
    assert [s.text for s in steps] == job.plan["disassembly_steps"]
    assert steps[0].outcome["rehearsal"]["target"]["part"] == "the blue lid"


def test_without_rehearsal_a_wrong_order_job_behaves_as_today(store):
    db = store[0]
    run, events = wrong_order_job(store, rehearse=False)
    # The cell comes off with the lid on it; the lid's step then finds no lid and asks.
    assert run["status"] == "paused" and run["reason"] == "missing_part"
    assert len(list_prompts(db, run["id"])) == 1
    assert not [e for e in events if e.type in ("step.rehearsal", "plan.reordered")]
    _, steps = q.job_with_steps(db, run["id"])
    assert [s.text for s in steps] == ["Remove the green cell", "Remove the blue lid"]
    assert "rehearsal" not in (steps[0].outcome or {})


def test_a_right_order_job_with_rehearsal_reorders_nothing(store):
    db, settings, registry = store
    run = run_one(db, settings, registry, "SB", {}, pipeline={"rehearse": True, "memory": False})
    assert run["status"] == "succeeded", (run["reason"], run["error"])
    events = q.events_after(db, run["id"], 0, 10_000)
    rehearsals = [e.data["rehearsal"] for e in events if e.type == "step.rehearsal"]
    assert [(r["kind"], r["decided"]) for r in rehearsals] == [
        ("rule", "go"), ("simulated", "go")] * 2
    assert all(r["simulated"]["ok"] for r in rehearsals if r["kind"] == "simulated")
    assert not [e for e in events if e.type == "plan.reordered"]


def test_memory_keeps_the_order_a_rehearsal_found_for_the_next_job(store):
    db = store[0]
    db, settings, registry = store
    first = run_one(db, settings, registry, "SB", {}, models=WRONG_ORDER,
                    pipeline={"rehearse": True, "memory": True})
    assert first["status"] == "succeeded", (first["reason"], first["error"])
    # The next wrong-order job, without rehearsal: memory sets the order before any step.
    second = run_one(db, settings, registry, "SB", {}, models=WRONG_ORDER,
                     pipeline={"rehearse": False, "memory": True})
    assert second["status"] == "succeeded", (second["reason"], second["error"])
    events = q.events_after(db, second["id"], 0, 10_000)
    [reordered] = [e.data for e in events if e.type == "plan.reordered"]
    assert reordered["why"] == f"memory: the order of job {first['id']}"
    assert reordered["steps"] == ["Remove the blue lid", "Remove the green cell"]
    first_step = next(e.seq for e in events if e.type == "step.started")
    assert next(e.seq for e in events if e.type == "plan.reordered") < first_step
    assert list_prompts(db, second["id"]) == [] and failed_motions(db, second["id"]) == 0


def test_the_belief_remembers_where_a_part_out_of_sight_was_and_what_covers_it():
    belief = Belief(plan_colours(SB_PLAN))
    cell = box("green", (0.15, -0.05), (0.25, 0.05), 0.11)
    belief.update([cell], step=0)
    assert belief.out_of_sight == []
    # The next frame shows a lid where the cell was, and no cell.
    lid_over = Box(color="blue", names=["lid"], lo=(0.1, -0.1), hi=(0.3, 0.1), top_m=0.125,
                   pixels=1000)
    belief.update([lid_over], step=1)
    [(when, seen)] = belief.out_of_sight
    assert (when, seen) == (0, cell)
    entity = Entity(name="green", color="green", type="cell")
    assert belief.last_seen(entity) == (0, cell)
    assert belief.covering(cell) is lid_over
    rehearsal = Rehearsal(believed=[], target=None, on_top=[lid_over], unseen="the green cell",
                          last_seen=(0, cell))
    assert rehearsal.predicted() == (
        "the green cell is out of sight; the camera last saw it in step 1 at x=0.200, y=0.000 m "
        "(robot base frame), top 11.0 cm; it lies under the blue lid")
    # A part the job removed from there is gone, not out of sight.
    belief.remove(entity, (0.2, 0.0, 0.11), {"left_place": True, "ok": True})
    belief.update([lid_over], step=2)
    assert belief.out_of_sight == [] and belief.last_seen(entity) is None


# Two small cells 5 cm square with a 3 cm gap: an action 4.5 cm off the perceived centre
# (the rules allow 5 cm) comes down in the gap, on the case.
SMALL = ProductSpec(name="SMALL", title="Two small cells", task="Remove the cells", parts=[
    PartSpec(id="case", name="case", type="case", color="gray", size=(0.2, 0.12, 0.06),
             position=(0.0, 0.0, 0.03), mass=2.0),
    PartSpec(id="cell_1", name="cell", type="cell", color="green", size=(0.05, 0.05, 0.05),
             position=(-0.04, 0.0, 0.085), mass=0.3, rests_on=["case"]),
    PartSpec(id="cell_2", name="cell", type="cell", color="green", size=(0.05, 0.05, 0.05),
             position=(0.04, 0.0, 0.085), mass=0.3, rests_on=["case"])])


def test_a_move_from_off_the_perceived_part_is_asked_for_again(store, monkeypatch):
    from app.pipeline import grip_choice, modules, rehearse

    asked = []
    real = modules.generate_action

    def sloppy(step, entity, point, references, previous=None):
        """The action module, 4.5 cm off towards the product's middle on a first ask."""
        action = real(step, entity, point, references, previous)
        asked.append(previous)
        if previous is None:
            x, y, z = action.move_from
            return action.model_copy(update={"move_from": (x - math.copysign(0.045, x), y, z)})
        return action

    validate_product(SMALL)
    monkeypatch.setitem(PRODUCTS, "SMALL", SMALL)
    for module in (grip_choice, rehearse):  # the two places that ask the action module
        monkeypatch.setattr(module, "generate_action", sloppy)
    db, settings, registry = store
    run = run_one(db, settings, registry, "SMALL", {}, pipeline={"rehearse": True,
                                                                 "memory": False})
    assert run["status"] == "succeeded", (run["reason"], run["error"])
    events = q.events_after(db, run["id"], 0, 10_000)
    simulated = [e.data["rehearsal"] for e in events if e.type == "step.rehearsal"
                 and e.data["rehearsal"]["kind"] == "simulated"]
    wrong = [r for r in simulated if r["simulated"]["reason"] == "wrong_part"]
    assert len(wrong) == 2 and all(r["decided"] == "ask the action module again" for r in wrong)
    assert "on the gray case" in wrong[0]["simulated"]["message"]
    assert "not on the green cell" in wrong[0]["simulated"]["message"]
    assert sum(1 for p in asked if p and "would come down on" in p) == 2
    assert failed_motions(db, run["id"]) == 0
    # Without rehearsal the first cup comes down on the other cell's edge and takes it away:
    # the first step's verification fails, and the second step finds no cell and asks.
    off = run_one(db, settings, registry, "SMALL", {}, pipeline={"rehearse": False,
                                                                 "memory": False})
    assert (off["status"], off["reason"]) == ("paused", "missing_part")
    _, steps = q.job_with_steps(db, off["id"])
    assert [v["ok"] for v in steps[0].verification] == [False, True]


def test_a_grip_point_on_no_believed_part_of_its_colour_takes_the_part_over_it():
    """The camera sees a cell only by an edge below the lid: no green box lies at the grip
    point, and the lid there stands above the perceived surface."""
    from app.pipeline.belief import rehearse

    belief = Belief(plan_colours(SB_PLAN))
    lid = Box(color="blue", names=["lid"], lo=(0.0, 0.0), hi=(0.3, 0.2), top_m=0.125,
              pixels=9000)
    case = Box(color="gray", names=["case"], lo=(-0.02, -0.02), hi=(0.32, 0.22), top_m=0.06,
               pixels=3000)
    belief.update([lid, case], step=0)
    cell = Entity(name="cell", color="green", type="cell")
    covered = rehearse(belief, cell, (0.15, 0.19, 0.09), surface_m=0.09)
    assert covered.covered and covered.on_top == [lid] and not covered.ok
    assert "the blue lid may lie over it" in covered.predicted()
    # The same point on a bare case, at the case's own height: nothing covers it.
    bare = Belief(plan_colours(SB_PLAN))
    bare.update([case], step=0)
    assert rehearse(bare, cell, (0.15, 0.19, 0.06), surface_m=0.06).ok
