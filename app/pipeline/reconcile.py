"""The plan meets the cell: what the drawing missed, the camera catches.

A plan is the goal module's reading of a drawing, and a drawing can be misread (four touching
cells decoded as one, a part left out). So the loop compares the plan with what the camera
shows of the product, before the first step and after each one, on frames it has anyway
(the step's verification frame; one extra frame before the first step):

- **Count.** For each chromatic colour of a part the plan removes (greys, black and white
  are the case, the table, shading and highlights too, so they are not counted), the
  regions of that colour on the product (`SceneView.part_mask`: the colour's pixels
  standing on the product's footprint, no ground truth) of a part's size (at least
  SIZE_SHARE of the largest region of that colour this job has seen, so a sliver beside a
  bigger part, or left where a part was, does not count), against the steps still to come
  that remove a part of that colour.
- **More regions than steps** (four green cell-sized regions, one step for a cell left):
  `amend` adds a step per extra region, copying the step that names that part, right after
  the last step still to come of that colour (its place in a removable order: the plan put
  that part there), or next when none is left. `ask` asks a person instead (added steps
  only on their word); `off` leaves the plan alone (the paper's behaviour).
- **Fewer regions than steps** stays as it was: the step that finds no part asks a person.
- **A region of a colour no component has** on the product (a part the drawing left out,
  the lid of a plan that forgot it) makes the job ask a person before the next step acts
  under it (prompt kind `unplanned_part`): `remove` adds a step for it first, `ignore`
  goes on and does not ask about that colour again, `abort` stops the job.
- **The final look.** After the last step, any region left of a colour the plan removed is
  more steps (`amend`), or the job ends `succeeded (partial)` with `left_in_place` naming
  each colour and count ("3 green cell-sized regions still on the product").

Added steps are bounded (MAX_ADDED per job, and none for a colour whose step was given up),
so a region nothing can remove cannot keep the job going.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from app.errors import PartMissing
from app.pipeline.cell import CellInfo, Frame
from app.pipeline.grips import base_xy
from app.pipeline.keypoint_check import MIN_REGION_PX
from app.pipeline.plan_entities import entity_from_plan
from app.pipeline.schemas import Plan
from app.pipeline.sensing import Sensed, encode_png, prepare
from app.vision.colors import ACHROMATIC_V, HSV_RANGES, canonical
from app.vision.scene import view as scene_view
from app.vision.segment import blobs, hsv_image

SIZE_SHARE = 0.35  # of the largest region of its colour seen: smaller ones are not a part
UNPLANNED = "unplanned part"  # what a region of a colour no component has is called
DEPOSIT_NEAR_M = 0.12  # a region centred this near the deposit point lies in the tray
CHROMA_S, CHROMA_V = 70, 40  # a pixel this saturated and bright has a colour (vision's floor)
MAX_ADDED = 8  # steps one job may gain from the camera

if TYPE_CHECKING:
    from app.pipeline.job import JobHooks


@dataclass
class Count:
    """One colour's tally: regions seen on the product and steps still planned for it."""

    colour: str
    part: str  # what the plan calls parts of that colour ("cell")
    seen: int
    planned: int
    regions: list[dict[str, Any]] = field(default_factory=list)

    def record(self) -> dict[str, Any]:
        return {"colour": self.colour, "part": self.part, "seen": self.seen,
                "planned": self.planned, "regions": self.regions}

    def words(self) -> str:
        """'4 green cell-sized regions on the product, 1 step planned'."""
        return (f"{self.shown()} on the product, {self.planned} step"
                f"{'s' if self.planned != 1 else ''} planned")

    def shown(self) -> str:
        """'4 green cell-sized regions', '1 blue region no step names'."""
        plural = "s" if self.seen != 1 else ""
        if self.part == UNPLANNED:
            return f"{self.seen} {self.colour} region{plural} no step names"
        return f"{self.seen} {self.colour} {self.part}-sized region{plural}"


def colour_of(plan: Plan, text: str) -> str | None:
    """The canonical colour of the part a step removes (None when the plan gives none)."""
    entity = entity_from_plan(plan, text)
    return canonical(entity.color) if entity is not None and entity.color else None


def removed_parts(plan: Plan) -> dict[str, tuple[str, str]]:
    """Colour -> (the part's name, the step text that removes it), for every colour a step
    of the plan removes (the last such step's text)."""
    out: dict[str, tuple[str, str]] = {}
    for text in plan.disassembly_steps:
        entity = entity_from_plan(plan, text)
        if entity is not None and entity.color:
            out[canonical(entity.color)] = (entity.name, text)
    return out


def regions(sensed: Sensed, info: CellInfo, colours: list[str],
            unplanned: list[str] | None = None, sizes: dict[str, int] | None = None
            ) -> dict[str, list[dict[str, Any]]]:
    """Per colour, the part-sized regions of that colour on the product (see the docstring);
    the `unplanned` colours only when the product shows coloured pixels none of `colours`
    explains (one cheap test instead of a mask per colour on every look). `sizes`: the
    largest region of each colour earlier looks saw, kept up to date here: a part's size is
    judged against it too, so a sliver left after the part went (an arm's link, an edge)
    does not count as another part. A region in the deposit tray (within DEPOSIT_NEAR_M of
    the cell's deposit point) is a part already removed, wherever the product's footprint
    reaches."""
    sizes = sizes if sizes is not None else {}
    scene = scene_view(sensed.frame.rgb, sensed.heights)
    out: dict[str, list[dict[str, Any]]] = {}
    if unplanned and _unexplained(scene, colours):
        colours = [*colours, *unplanned]
    for colour in colours:
        found = [b for b in blobs(scene.part_mask(colour), MIN_REGION_PX)
                 if not _in_deposit(b, sensed, info)]
        largest = sizes[colour] = max([sizes.get(colour, 0), *(b.pixels for b in found)])
        out[colour] = [{"centroid_px": [round(b.centroid[0], 1), round(b.centroid[1], 1)],
                        "bbox_px": list(b.bbox), "pixels": b.pixels}
                       for b in found if b.pixels >= SIZE_SHARE * largest]
    return out


def _in_deposit(blob: Any, sensed: Sensed, info: CellInfo) -> bool:
    """Whether the region's pixels lie, in the base frame, about the deposit point."""
    vs, us = np.nonzero(blob.mask)
    pick = np.linspace(0, len(us) - 1, min(200, len(us))).astype(int)
    points = base_xy(np.stack([us[pick], vs[pick]], axis=1).astype(float), sensed.frame, info,
                     sensed.pose)
    points = points[np.isfinite(points).all(axis=1)]
    if not len(points):
        return False
    centre = np.median(points, axis=0)
    return float(np.hypot(*(centre - np.asarray(info.deposit[:2])))) < DEPOSIT_NEAR_M


def _unexplained(scene: Any, colours: list[str]) -> bool:
    """Whether a part-sized patch of saturated pixels stands on the product outside every
    mask of `colours`."""
    if scene.product is None:
        return False
    hsv = hsv_image(scene.rgb)
    patch = (hsv[..., 1] >= CHROMA_S) & (hsv[..., 2] >= CHROMA_V) & scene.product
    for colour in colours:
        patch &= ~scene.part_mask(colour)
    return int(patch.sum()) >= MIN_REGION_PX


def tally(plan: Plan, start: int, seen: dict[str, list[dict[str, Any]]],
          parts: dict[str, tuple[str, str]]) -> list[Count]:
    """Each removed colour's regions against the steps from `start` on that remove it; a
    colour no component has is a Count of part UNPLANNED with no step."""
    to_come = [colour_of(plan, t) for t in plan.disassembly_steps[start:]]
    return [Count(colour, parts[colour][0] if colour in parts else UNPLANNED, len(found),
                  to_come.count(colour), found)
            for colour, found in seen.items() if found or colour in parts]


def unplanned_colours(plan: Plan) -> list[str]:
    """The colours a part the plan does not know could show: every chromatic colour vision
    names that no component has (greys, black and white are the case, the table, shadows)."""
    known = {canonical(c) for c in plan.colors if c}
    return [c for c in HSV_RANGES if c not in ACHROMATIC_V and c not in known]


@dataclass
class Amendment:
    """Steps added to the plan from the camera: where, which, and the tally that asked."""

    at: list[int]  # the new steps' indices in the amended plan
    every: list[int]  # every step the camera added so far, as the plan now stands
    counts: list[Count]

    def record(self, why: str) -> dict[str, Any]:
        return {"added_steps": self.at, "added_from_camera": self.every, "why": why,
                "seen": [c.record() for c in self.counts]}


def amend(plan: Plan, start: int, counts: list[Count], parts: dict[str, tuple[str, str]],
          room: int, earlier: list[int] | None = None) -> Amendment | None:
    """Add a step per extra region (at most `room` in all), in place; None when none.
    `earlier`: the steps added before, whose indices move with each insertion."""
    extra = [c for c in counts if c.seen > c.planned and c.part != UNPLANNED]
    if not extra or room <= 0:
        return None
    added: list[int] = []
    every = list(earlier or [])
    steps = plan.disassembly_steps
    for count in extra:
        text = parts[count.colour][1]
        same = [i for i in range(start, len(steps)) if colour_of(plan, steps[i]) == count.colour]
        at = (same[-1] + 1) if same else start
        for _ in range(min(count.seen - count.planned, room - len(added))):
            steps.insert(at, text)
            added = [i + 1 if i >= at else i for i in added] + [at]
            every = [i + 1 if i >= at else i for i in every] + [at]
            at += 1
    return Amendment(sorted(added), sorted(every), extra) if added else None


def left_in_place(counts: list[Count]) -> list[dict[str, Any]]:
    """What the final look still sees of the removed colours, in words and numbers."""
    return [{"colour": c.colour, "part": c.part, "regions": c.seen,
             "words": f"{c.shown()} still on the product"}
            for c in counts if c.seen > 0]


class Reconciler:
    """One job's reconciliation: the mode, what the plan removes, what it added so far."""

    def __init__(self, mode: str, plan: Plan, ignored: list[str] | None = None,
                 added: list[int] | None = None):
        self.mode = mode
        self.ignored = set(ignored or [])  # colours a person said to leave (answer 'ignore')
        # Greys, black and white are not counted: the case, the table, shading and highlights
        # all give regions of them (a silver battery would be counted three times).
        self.parts = {c: p for c, p in removed_parts(plan).items() if c not in ACHROMATIC_V}
        self.unknown_colours = unplanned_colours(plan)
        self.sizes: dict[str, int] = {}  # the largest region of each colour seen so far
        # Steps the camera added, as the plan now stands: a resumed job's stored ones count
        # against MAX_ADDED too (each resume after a question would otherwise add 8 more).
        self.added: list[int] = list(added or [])
        self.gave_up: set[str] = set()  # colours of steps skipped or failed: not re-added
        self.looked_at: int | None = None  # the `start` of the last look
        self.counts: list[Count] = []

    def look(self, plan: Plan, start: int, sensed: Sensed, info: CellInfo) -> Amendment | None:
        """Compare the steps from `start` on with the frame; amend the plan in place when the
        mode says so (the caller records it)."""
        seen = regions(sensed, info, list(self.parts), self.unknown_colours, self.sizes)
        self.counts = tally(plan, start, seen, self.parts)
        self.looked_at = start
        if self.mode != "amend":
            return None
        allowed = [c for c in self.counts if c.colour not in self.gave_up]
        found = amend(plan, start, allowed, self.parts, MAX_ADDED - len(self.added), self.added)
        if found is not None:
            self.added = found.every
        return found

    def give_up(self, plan: Plan, text: str) -> None:
        """A step of this colour was skipped or failed: its regions are not added again."""
        colour = colour_of(plan, text)
        if colour is not None:
            self.gave_up.add(colour)

    def unplanned(self) -> list[Count]:
        """Regions of a colour no component has, seen by the last look and not ignored."""
        return [c for c in self.counts
                if c.part == UNPLANNED and c.seen and c.colour not in self.ignored]

    def left(self) -> list[dict[str, Any]]:
        """What the last look (after the last step) saw left of the removed colours."""
        return left_in_place(self.counts)


def reconcile_with(checker: Reconciler, plan: Plan, start: int, frame: Frame, info: CellInfo,
                   hooks: JobHooks) -> None:
    """Look at the product in `frame` against the steps from `start` on; record an amendment
    (app/pipeline/reconcile.py)."""
    started = time.perf_counter()
    sensed = prepare(frame, info)
    amended = checker.look(plan, start, sensed, info)
    look_ms = round((time.perf_counter() - started) * 1000.0, 1)
    if amended is not None:
        why = "; ".join(c.words() for c in amended.counts)
        hooks.plan_amended(plan, start, {**amended.record(why), "look_ms": look_ms})
    else:
        hooks.plan_checked(start, {"seen": [c.record() for c in checker.counts],
                                   "look_ms": look_ms})
    unknown = checker.unplanned() if checker.mode == "amend" else []
    if unknown and start < len(plan.disassembly_steps):
        ask_about_unplanned(unknown[0], plan, start, sensed.frame.rgb, hooks)


def ask_about_unplanned(found: Any, plan: Plan, start: int, rgb: np.ndarray,
                        hooks: JobHooks) -> None:
    """A region no component explains stands on the product: park the next step and ask a
    person what it is before anything under it is touched (PartMissing, kind unplanned_part)."""
    marked = np.ascontiguousarray(rgb).copy()
    for region in found.regions:  # the person sees which region is meant
        u0, v0, u1, v1 = region["bbox_px"]
        cv2.rectangle(marked, (u0, v0), (u1 - 1, v1 - 1), (255, 0, 255), 2)
    sha = hooks.save_image(encode_png(marked))
    message = (f"the camera sees {found.shown()} on the product; the plan has no part of that "
               "colour, and the next steps may lie under it")
    hooks.step_started(start, plan.disassembly_steps[start])
    hooks.step_progress(start, "waiting", status="waiting", reason="unplanned_part",
                        error=message)
    raise PartMissing(message, part={"name": "part", "color": found.colour,
                                     "regions": found.regions}, frame_sha256=sha,
                      kind="unplanned_part")
