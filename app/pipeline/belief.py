"""What the job believes rests on what, from the camera alone, and the rehearsal of a pick.

The belief is rebuilt from every prepared frame (`app/pipeline/sensing.py`): each region of a
plan colour standing on the product (`SceneView.part_mask`) becomes a box, known by its
colour, its footprint in the robot base frame (an axis-aligned rectangle over the region's
pixels, 2nd to 98th percentile, so stray edge pixels do not stretch it) and its top height
above the table (the 90th percentile of the region's cleaned heights). A region whose top
face falls apart into pieces (parts of one colour side by side, joined in the image by the
far one's front face) is a box per piece, and a part lying flat takes its footprint from its
top face alone (`top_faces`). No simulator state and no product data are read: a part hidden
whole from the camera is not believed.

The rule: **X rests on Y** when X's footprint covers at least `OVERLAP_SHARE` of the smaller
of the two footprints and X's top stands at least `ABOVE_M` higher than Y's. A part carried by
another is on top of it and wider or as wide, and a lid seen from above shows its top while
the cell under it shows only its sides, whose pixels still lie inside the cell's footprint.
Neighbours at one height never rest on each other, and the case under everything is lower.

The rehearsal runs before a pick: the target is the box of the step's colour under the grip
point; if a believed box rests on it, the pick is predicted to fail (it would lift what rests
on it too, or not come free), and the loop moves the step that removes that part ahead. A
step's part that the camera cannot see at all may lie under the part on top of the stack:
when a later step removes that part, it too is moved ahead instead of asking a person
(`hiding`). A grip point on no believed part of its colour (only the target's edge is seen,
below a lid) is treated alike (`rehearse`). The belief keeps the boxes earlier frames showed
that the newest does not and no removal took (`Belief.out_of_sight`), so a part out of sight
is placed where it was last seen, under what now covers it.

The box footprints also come along the region's own axes (`Box.turned`); `solids` turns the
boxes into the solids the private rehearsal world (app/sim/rehearsal.py) tries actions on.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app.pipeline.cell import BelievedSolid, CellInfo
from app.pipeline.grips import base_xy
from app.pipeline.keypoint_check import MIN_REGION_PX
from app.pipeline.plan_entities import entity_from_plan
from app.pipeline.schemas import Entity, Plan
from app.pipeline.sensing import Sensed
from app.vision.colors import canonical
from app.vision.scene import view as scene_view
from app.vision.segment import blobs

OVERLAP_SHARE = 0.3  # of the smaller footprint
ABOVE_M = 0.005  # a top this much higher (a lid is 15 mm thick; depth noise is ~1 mm)
SAMPLE_PX = 600  # region pixels mapped to the base frame per box
NEAR_M = 0.02  # the grip point may lie this far outside the target's footprint
# A region that shows only a side face (a cell under its lid) maps to a footprint a few
# millimetres deep: every footprint is at least this wide and deep, about its centre.
MIN_SIDE_M = 0.01
TOP_BAND_M = 0.008  # a top face below its region's top (noise ~1 mm; a 1 cm gap dips 1 cm)
TOP_SHARE = 0.4  # of a region's pixels its top face holds when the part lies flat
SPAN_SHARE = 0.96  # of an even spread lies between its 2nd and 98th percentiles


@dataclass
class Box:
    """One believed part: its colour, what the plan calls parts of that colour, where it
    stands (base-frame footprint, metres) and how high its top is above the table."""

    color: str
    names: list[str]
    lo: tuple[float, float]  # footprint's min x, y
    hi: tuple[float, float]  # footprint's max x, y
    top_m: float
    pixels: int
    # The footprint as an oriented rectangle (the region's own axes): centre, half-sizes and
    # the turn of its first axis about z. A part turned on the table overlaps its neighbours
    # as an axis-aligned box; rehearsal's solids use this one. None: the lo/hi rectangle.
    turned: tuple[tuple[float, float], tuple[float, float], float] | None = None

    def label(self) -> str:
        """The part in words: 'the blue lid'."""
        return f"the {self.color} {'/'.join(self.names) or 'part'}"

    def area(self) -> float:
        return max(self.hi[0] - self.lo[0], 0.0) * max(self.hi[1] - self.lo[1], 0.0)

    def overlap(self, other: Box) -> float:
        """The shared area of the two footprints (m^2)."""
        w = min(self.hi[0], other.hi[0]) - max(self.lo[0], other.lo[0])
        h = min(self.hi[1], other.hi[1]) - max(self.lo[1], other.lo[1])
        return max(w, 0.0) * max(h, 0.0)

    def overlaps(self, other: Box) -> bool:
        """Whether the footprints share at least OVERLAP_SHARE of the smaller one."""
        smaller = min(self.area(), other.area())
        return smaller > 0 and self.overlap(other) >= OVERLAP_SHARE * smaller

    def rests_on(self, other: Box) -> bool:
        """The rule of the module's docstring."""
        return self.overlaps(other) and self.top_m >= other.top_m + ABOVE_M

    def holds(self, xy: tuple[float, ...], margin: float = 0.0) -> bool:
        """Whether a base-frame point lies on the footprint (grown by `margin`)."""
        return (self.lo[0] - margin <= xy[0] <= self.hi[0] + margin
                and self.lo[1] - margin <= xy[1] <= self.hi[1] + margin)

    def distance(self, xy: tuple[float, ...]) -> float:
        """How far a base-frame point lies outside the footprint (0 inside)."""
        dx = max(self.lo[0] - xy[0], 0.0, xy[0] - self.hi[0])
        dy = max(self.lo[1] - xy[1], 0.0, xy[1] - self.hi[1])
        return float(np.hypot(dx, dy))

    def covers(self, xy: tuple[float, ...]) -> bool:
        """Whether a base-frame point lies on the turned footprint (the lo/hi one without)."""
        if self.turned is None:
            return self.holds(xy)
        (cx, cy), (hx, hy), yaw = self.turned
        c, s = np.cos(yaw), np.sin(yaw)
        dx, dy = xy[0] - cx, xy[1] - cy
        return abs(c * dx + s * dy) <= hx and abs(-s * dx + c * dy) <= hy

    def record(self) -> dict[str, Any]:
        """The box as the trace shows it."""
        turned = None if self.turned is None else {
            "centre": [round(c, 4) for c in self.turned[0]],
            "half": [round(c, 4) for c in self.turned[1]], "yaw": round(self.turned[2], 4)}
        return {"part": self.label(), "color": self.color,
                "footprint": [[round(c, 3) for c in self.lo], [round(c, 3) for c in self.hi]],
                "turned": turned, "top_m": round(self.top_m, 4), "pixels": self.pixels}


def solids(parts: list[Box]) -> list[BelievedSolid]:
    """The believed parts as rehearsal builds them: each box from the top of the highest box
    it rests on (the table when none) up to its own top."""
    out = []
    for box in parts:
        centre, half, yaw = box.turned or (
            ((box.lo[0] + box.hi[0]) / 2, (box.lo[1] + box.hi[1]) / 2),
            ((box.hi[0] - box.lo[0]) / 2, (box.hi[1] - box.lo[1]) / 2), 0.0)
        bottom = max((b.top_m for b in parts if b is not box and box.rests_on(b)), default=0.0)
        out.append(BelievedSolid(name=box.label(), centre=centre, half=half, yaw=yaw,
                                 bottom_m=bottom, top_m=box.top_m))
    return out


def plan_colours(plan: Plan) -> dict[str, list[str]]:
    """Each colour of the plan's components and the names of the components of that colour."""
    out: dict[str, list[str]] = {}
    for index, name in enumerate(plan.components):
        colour = plan.colors[index] if index < len(plan.colors) else ""
        if colour:
            names = out.setdefault(canonical(colour), [])
            if name not in names:
                names.append(name)
    return out


def boxes_in(sensed: Sensed, info: CellInfo, colours: dict[str, list[str]]) -> list[Box]:
    """The believed parts of one prepared frame (see the module's docstring)."""
    scene = scene_view(sensed.frame.rgb, sensed.heights)
    if scene.heights is None:
        return []
    out = []
    for colour, names in colours.items():
        for blob in blobs(scene.part_mask(colour), MIN_REGION_PX):
            for face, pixels in top_faces(blob.mask, scene.heights.h):
                box = _box(face, colour, names, scene.heights.h, sensed, info, pixels)
                if box is not None:
                    out.append(box)
    return out


def top_faces(region: np.ndarray, heights: np.ndarray) -> list[tuple[np.ndarray, int]]:
    """A colour region as the top faces it holds, each with the pixels it counts for: the
    pixels within TOP_BAND_M of its top, when they fall apart into sizeable pieces (parts side
    by side, the far one's lower front face between them), else that one piece when it holds
    TOP_SHARE of the region (the side faces seen on one side only would turn the footprint),
    else the region (a tilted part)."""
    whole = [(region, int(region.sum()))]
    h = np.where(region, heights, np.nan)
    if not np.isfinite(h).any():
        return whole
    top = float(np.nanpercentile(h, 90))
    band = region & (np.nan_to_num(h, nan=-1.0) >= top - TOP_BAND_M)
    pieces = blobs(band, MIN_REGION_PX)
    if len(pieces) > 1:
        return [(b.mask, int(b.mask.sum())) for b in pieces]
    if pieces and pieces[0].mask.sum() >= TOP_SHARE * region.sum():
        return [(pieces[0].mask, whole[0][1])]
    return whole


def _box(region: np.ndarray, colour: str, names: list[str], heights: np.ndarray,
         sensed: Sensed, info: CellInfo, seen_px: int) -> Box | None:
    """One region (a footprint's pixels) as a box seen on `seen_px` pixels; None when too few
    of its pixels have depth."""
    vs, us = np.nonzero(region)
    pick = np.linspace(0, len(us) - 1, min(SAMPLE_PX, len(us))).astype(int)
    pixels = np.stack([us[pick], vs[pick]], axis=1).astype(float)
    points = base_xy(pixels, sensed.frame, info, sensed.pose)
    points = points[np.isfinite(points).all(axis=1)]
    if len(points) < 20:
        return None
    lo, hi = np.percentile(points, 2, axis=0), np.percentile(points, 98, axis=0)
    mid, half = (lo + hi) / 2, np.maximum((hi - lo) / 2, MIN_SIDE_M / 2)
    lo, hi = mid - half, mid + half
    top = float(np.percentile(heights[region], 90))
    return Box(color=colour, names=list(names), lo=(float(lo[0]), float(lo[1])),
               hi=(float(hi[0]), float(hi[1])), top_m=top, pixels=seen_px,
               turned=_turned(points))


def _turned(points: np.ndarray) -> tuple[tuple[float, float], tuple[float, float], float]:
    """The points' footprint along their own principal axes (centre, half-sizes, the first
    axis's angle): on each, the 2nd to 98th percentile widened back by SPAN_SHARE, as a
    rectangle's points spread evenly (unwidened, a 12 cm cell was believed 11.5 cm)."""
    mean = points.mean(axis=0)
    _, vectors = np.linalg.eigh(np.cov((points - mean).T))
    axes = vectors[:, ::-1]  # the longer axis first
    local = (points - mean) @ axes
    lo, hi = np.percentile(local, 2, axis=0), np.percentile(local, 98, axis=0)
    half = np.maximum((hi - lo) / 2 / SPAN_SHARE, MIN_SIDE_M / 2)
    centre = mean + axes @ ((lo + hi) / 2)
    yaw = float(np.arctan2(axes[1, 0], axes[0, 0]))
    return (float(centre[0]), float(centre[1])), (float(half[0]), float(half[1])), yaw


@dataclass
class Belief:
    """The job's belief: the parts the last frame showed, the parts earlier frames showed
    that this one does not (out of sight: hidden, not removed), and what was removed so far
    (as verification saw it: did it leave its place, did it reach the deposit)."""

    colours: dict[str, list[str]]
    parts: list[Box] = field(default_factory=list)
    removed: list[dict[str, Any]] = field(default_factory=list)
    out_of_sight: list[tuple[int, Box]] = field(default_factory=list)  # (step last seen, box)
    _seen: list[tuple[int, Box]] = field(default_factory=list)

    def observe(self, sensed: Sensed, info: CellInfo, step: int = 0) -> None:
        """Believe what this frame (of step `step`) shows."""
        self.update(boxes_in(sensed, info, self.colours), step)

    def update(self, boxes: list[Box], step: int) -> None:
        """Take `boxes` as what is in view now. A box seen before that no box of its colour
        now overlaps, and that no removal took away, is out of sight: something covers it."""
        gone = [tuple(r["from"]) for r in self.removed]
        kept = [(when, old) for when, old in self._seen
                if not any(b.color == old.color and b.overlaps(old) for b in boxes)
                and not any(old.holds(xy, NEAR_M) for xy in gone)]
        self.parts, self.out_of_sight = boxes, kept
        self._seen = [(step, b) for b in boxes] + kept

    def last_seen(self, entity: Entity) -> tuple[int, Box] | None:
        """Where a part of the entity's colour (and name) out of sight now was last seen."""
        colour = canonical(entity.color) if entity.color else None
        mine = [(when, b) for when, b in self.out_of_sight
                if b.color == colour and (not b.names or entity.name in b.names)]
        return max(mine, key=lambda pair: pair[0], default=None)

    def covering(self, box: Box) -> Box | None:
        """The highest part in view over a box out of sight (a footprint that overlaps it
        and a higher top): what hides it."""
        over = [b for b in self.parts if b.overlaps(box) and b.top_m >= box.top_m + ABOVE_M]
        return max(over, key=lambda b: b.top_m, default=None)

    def remove(self, entity: Entity, point: tuple[float, ...], verdict: dict[str, Any]) -> None:
        """Note a finished pick: which part, from where, and what verification saw."""
        words = ("the", entity.color, entity.name)
        self.removed.append({"part": " ".join(w for w in words if w),
                             "from": [round(c, 3) for c in point[:2]],
                             "left_place": verdict.get("left_place"),
                             "in_deposit": verdict.get("ok")})

    def target(self, entity: Entity, point: tuple[float, ...]) -> Box | None:
        """The believed box of the step's colour under (or nearest to) the grip point."""
        colour = canonical(entity.color) if entity.color else None
        mine = [b for b in self.parts if b.color == colour]
        near = [b for b in mine if b.holds(point, NEAR_M)]
        return min(near or [], key=lambda b: b.distance(point), default=None)

    def under(self, xy: tuple[float, ...]) -> Box | None:
        """The believed part a cup coming straight down at `xy` meets first (the highest
        whose footprint holds the point)."""
        return max((b for b in self.parts if b.covers(xy)), key=lambda b: b.top_m, default=None)

    def on_top_of(self, box: Box) -> list[Box]:
        """The believed parts that rest on `box`, highest first."""
        return sorted((b for b in self.parts if b is not box and b.rests_on(box)),
                      key=lambda b: -b.top_m)


@dataclass
class Rehearsal:
    """One rehearsed pick: what was believed, what was predicted, what was decided."""

    believed: list[dict[str, Any]]
    target: dict[str, Any] | None
    on_top: list[Box]
    decided: str = "go"
    moved_step: int | None = None  # the step moved ahead, when the decision was to reorder
    unseen: str | None = None  # the target in words when the camera did not see it at all
    last_seen: tuple[int, Box] | None = None  # the unseen target as an earlier frame showed it
    covered: bool = False  # no box of the target's at the grip point: on_top may cover it

    @property
    def ok(self) -> bool:
        return not self.on_top

    def predicted(self) -> str:
        """The prediction in words."""
        if self.unseen is not None and self.last_seen is not None:
            return self.where() + (f"; it lies under {self.on_top[0].label()}" if self.on_top
                                   else "; nothing in view covers that place")
        if self.unseen is not None:
            return (f"fails: {self.unseen} is not in view; it may lie under "
                    f"{self.on_top[0].label()}" if self.on_top else
                    f"{self.unseen} is not in view and nothing believed may hide it")
        if self.covered:
            return ("fails: no believed part of the target's colour lies under the grip point "
                    "(the camera sees only an edge of it); "
                    + " or ".join(b.label() for b in self.on_top) + " may lie over it")
        if self.target is None:
            return "no believed part under the grip point: nothing to predict"
        if self.ok:
            return f"{self.target['part']} comes free: nothing rests on it"
        return "fails: " + "; ".join(f"{b.label()} rests on {self.target['part']}"
                                     for b in self.on_top)

    def where(self) -> str:
        """Where the unseen target was last seen, in words ('' when it never was)."""
        if self.last_seen is None:
            return ""
        when, box = self.last_seen
        x, y = (box.lo[0] + box.hi[0]) / 2, (box.lo[1] + box.hi[1]) / 2
        return (f"{self.unseen} is out of sight; the camera last saw it in step {when + 1} at "
                f"x={x:.3f}, y={y:.3f} m (robot base frame), top {box.top_m * 100:.1f} cm")

    def record(self) -> dict[str, Any]:
        """The rehearsal as the trace keeps it."""
        last_seen = None if self.last_seen is None else {"step": self.last_seen[0],
                                                         **self.last_seen[1].record()}
        return {"kind": "rule", "last_seen": last_seen, "believed": self.believed,
                "target": self.target,
                "on_top": [b.record() for b in self.on_top], "predicted": self.predicted(),
                "ok": self.ok, "decided": self.decided, "moved_step": self.moved_step}


def rehearse(belief: Belief, entity: Entity, point: tuple[float, ...],
             surface_m: float) -> Rehearsal:
    """The geometric rehearsal of picking `entity` at `point` (whose surface stands
    `surface_m` above the table) against the belief.

    With no believed part of the step's colour there, the camera saw only an edge of the
    target (a side below a part over it): what may cover it is the part a cup coming down at
    the point meets first, when its top stands higher than the perceived surface, and the
    part on top of the stack (`hiding`) when it rests on another (not the base), in that
    order."""
    box = belief.target(entity, point)
    believed = [b.record() for b in belief.parts]
    if box is not None:
        return Rehearsal(believed=believed, target=box.record(), on_top=belief.on_top_of(box))
    colour = canonical(entity.color) if entity.color else None
    covering = []
    over, top = belief.under(point), hiding(belief, entity)
    if over is not None and over.color != colour and over.top_m >= surface_m + ABOVE_M:
        covering.append(over)
    if top is not None and top not in covering and any(top.rests_on(b) for b in belief.parts):
        covering.append(top)  # the top of a stack: a part resting on nothing is the base
    return Rehearsal(believed=believed, target=None, on_top=covering, covered=bool(covering))


def hiding(belief: Belief, entity: Entity) -> Box | None:
    """What may hide a part the camera cannot see: the believed part on top of the stack
    (the highest top with nothing resting on it), unless it is of the unseen part's kind."""
    free = [b for b in belief.parts if not belief.on_top_of(b)]
    top = max(free, key=lambda b: b.top_m, default=None)
    colour = canonical(entity.color) if entity.color else None
    if top is None or (top.color == colour and entity.name in top.names):
        return None
    return top


def step_removing(plan: Plan, part: Box, after: int) -> int | None:
    """The first step after `after` whose part has the blocking box's colour (and one of its
    names when the step names one); None when no remaining step removes it."""
    for index in range(after + 1, len(plan.disassembly_steps)):
        text = plan.disassembly_steps[index]
        entity = entity_from_plan(plan, text)
        if entity is not None and entity.color:
            if canonical(entity.color) == part.color and entity.name in part.names:
                return index
        elif part.color in text.lower():
            return index
    return None


def move_ahead(steps: list[str], index: int, ahead: int) -> list[str]:
    """The steps with step `ahead` moved to `index` (those between shift back by one)."""
    out = list(steps)
    out.insert(index, out.pop(ahead))
    return out
