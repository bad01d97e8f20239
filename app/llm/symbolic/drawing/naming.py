"""Naming the parts (drawing/vocab.py and vocabulary.yaml): a part's role from its shape and place
(a thin plate on top is the cover, one below something a plate, boxy parts boxes, tall thin ones
slender); the base is the part the others rest on: the widest part at the bottom, unless the
bottom holds several equal parts (legs), in which case there is none. The task's product word
picks the family vocabulary that names roles, and text in the drawing (drawing/text.py)
overrides it. Parts are ordered top first, the base last."""

from __future__ import annotations

import cv2
import numpy as np

from app.llm.symbolic.drawing.listing import follow_list
from app.llm.symbolic.drawing.parts import Blob
from app.llm.symbolic.drawing.stacks import stack_words
from app.llm.symbolic.drawing.text import PartsText
from app.llm.symbolic.drawing.vocab import Family, family_for

PLATE_RATIO = 0.09  # side-face thickness / width below which a part is a plate
METAL = ("silver", "gray", "white", "black")
SLENDER = 4.0  # long side / short side of a part's outline at which it is slender
SHORT_OF = 0.6  # of the widest part: a longer thin part is a plate seen edge-on, not a rod
CARRIED = 0.4  # of a plate's width: a narrower part above it is carried by it (a lid's handle)
FLAT_ALONG = 0.35  # extent along a sideways explode / across it, under which a part is a plate


def choose_base(blobs: list[Blob]) -> Blob | None:
    """The part the others rest on: the widest part of the bottom level, unless that level holds
    several equal parts (a stool's legs) or something wider stands on it (then there is none)."""
    lowest = max(blobs, key=lambda b: b.bbox[3])
    bottom = [b for b in blobs if _same_level(b, lowest)]
    cand = max(bottom, key=lambda b: b.area)
    if any(o is not cand and _alike(o, cand) for o in bottom):
        return None
    others = [b for b in blobs if b is not cand]
    widest = max((b.bbox[2] - b.bbox[0] for b in others), default=0)
    return cand if cand.bbox[2] - cand.bbox[0] >= 0.6 * widest else None


def explode_order(blobs: list[Blob], axis: np.ndarray | None
                  ) -> tuple[Blob | None, list[Blob]]:
    """The base (or None) and the other parts in the order they come off: along the explode
    axis, the farthest from the base first. An upward explode (parts stacked over the base)
    is top first; parts pulled out sideways or towards the viewer lie along a line across the
    page, with the base, the largest part, at one end of it (`axis`: _sideways_axis)."""
    if axis is None:
        base = choose_base(blobs)
        return base, sorted((b for b in blobs if b is not base), key=lambda b: b.cy)
    along = {id(b): float(np.dot(_centre(b), axis)) for b in blobs}
    ends = [min(blobs, key=lambda b: along[id(b)]), max(blobs, key=lambda b: along[id(b)])]
    # What the others come out of is a box: a thin plate at one end is the cover, however
    # large it is drawn, when a box stands at the other.
    plates = [b.thickness < PLATE_RATIO or flat_along(b, axis) for b in ends]
    base = max(ends, key=lambda b: (not plates[ends.index(b)], b.area))
    rest = [b for b in blobs if b is not base]
    if plates[0] == plates[1] and base.area < 1.3 * float(np.median([b.area for b in rest])):
        base = None  # no part stands out as what the others come out of
        far = ends[0]
        return None, sorted(blobs, key=lambda b: -abs(along[id(b)] - along[id(far)]))
    return base, sorted(rest, key=lambda b: -abs(along[id(b)] - along[id(base)]))


def flat_along(b: Blob, axis: np.ndarray) -> bool:
    """Whether a part is thin along a sideways explode's axis (a lid or a board standing
    across it): where parts are pulled out sideways, that is their thickness. Measured along
    the page's side nearer the axis: the line through the parts' centres leans with the view,
    and a plate's outline is a parallelogram."""
    along, across = _spans(b, axis)
    return along < FLAT_ALONG * max(across, 1)


def _spans(b: Blob, axis: np.ndarray) -> tuple[int, int]:
    """A part's extents along and across a sideways explode, on the page's sides nearer those."""
    w, h = b.bbox[2] - b.bbox[0], b.bbox[3] - b.bbox[1]
    return (w, h) if abs(axis[0]) >= abs(axis[1]) else (h, w)


def _centre(b: Blob) -> np.ndarray:
    """A part's bounding-box centre (x, y)."""
    return np.array([(b.bbox[0] + b.bbox[2]) / 2, (b.bbox[1] + b.bbox[3]) / 2])


def _sideways_axis(blobs: list[Blob]) -> np.ndarray | None:
    """The unit direction the parts are spread along, when they lie along a line that runs
    more across the page than down it (a sideways or forward explode); None otherwise."""
    if len(blobs) < 3:
        return None
    pts = np.array([_centre(b) for b in blobs])
    pts -= pts.mean(axis=0)
    values, vectors = np.linalg.eigh(pts.T @ pts)
    major = vectors[:, 1]
    if values[1] < 4.0 * max(values[0], 1e-6) or abs(major[0]) < np.cos(np.radians(55)):
        return None  # not a line, or a line that runs down the page (an upward explode)
    return major if major[0] > 0 else -major


def _base_words(family: Family) -> set[str]:
    """Words a parts list uses for the part the others rest in or on."""
    return {family.word("base"), "base", "case", "housing", "frame", "chassis", "enclosure"}


def _same_level(a: Blob, b: Blob) -> bool:
    """Whether two parts share most of their rows (one layer of the explosion)."""
    overlap = min(a.bbox[3], b.bbox[3]) - max(a.bbox[1], b.bbox[1])
    return overlap >= 0.5 * min(a.bbox[3] - a.bbox[1], b.bbox[3] - b.bbox[1])


def _alike(a: Blob, b: Blob) -> bool:
    """Copies of one part: same colour, similar size, side by side (a back row of copies sits a
    little higher than the front row), or touching one above the other (a stack of gears)."""
    rows = min(a.bbox[3], b.bbox[3]) - max(a.bbox[1], b.bbox[1])
    cols = min(a.bbox[2], b.bbox[2]) - max(a.bbox[0], b.bbox[0])
    stacked = cols >= 0.5 * min(a.bbox[2] - a.bbox[0], b.bbox[2] - b.bbox[0]) and rows >= -2
    return (a.color == b.color and 0.4 <= a.area / max(b.area, 1) <= 2.5
            and (rows >= 0.25 * min(a.bbox[3] - a.bbox[1], b.bbox[3] - b.bbox[1]) or stacked))


def _copies(blobs: list[Blob]) -> list[list[Blob]]:
    """Groups of copies of one part: chains of alike neighbours (a staggered row of cells)."""
    groups: list[list[Blob]] = []
    left = list(blobs)
    while left:
        group = [left.pop(0)]
        frontier = list(group)
        while frontier:
            b = frontier.pop()
            near = [o for o in left if _alike(o, b)]
            for o in near:
                left.remove(o)
            group += near
            frontier += near
        groups.append(group)
    return groups


def role_of(b: Blob, others: list[Blob], family: Family, stacked: bool = True) -> str:
    """A part's role from its shape and place (see vocabulary.yaml); `stacked` when the parts
    are exploded up the page rather than across it."""
    bw, bh = b.bbox[2] - b.bbox[0], b.bbox[3] - b.bbox[1]
    widest = max(o.bbox[2] - o.bbox[0] for o in others)
    long_side, short_side = _extent(b)
    # Long and thin whichever way it lies: a handle, shaft, antenna, where the family has
    # such a part (a fan seen edge-on is thin too).
    if family.has("slender") and long_side >= SLENDER * short_side and \
            long_side <= SHORT_OF * widest:
        return "slender"
    # A plate stacked in an upward explode lies flat, wider than tall on the page: there a
    # part that stands taller than wide with no side face to measure is an upright cylinder.
    if b.thickness < PLATE_RATIO and not (stacked and bh >= 1.3 * bw):
        # What a lid carries (a handle, a knob, antennas: far narrower) leaves it the cover.
        above = any(o.cy < b.cy and _overlap_x(o, b) and o.bbox[2] - o.bbox[0] >= CARRIED * bw
                    for o in others if o is not b)
        # A small metal slab inside a device is its battery or shield, not a board.
        if above and family.has("metal") and b.color in METAL and bw < 0.7 * widest:
            return "metal"
        return "plate" if above else "cover"
    if bh > 2.5 * bw:
        return "slender"  # a tall, slender part: a leg, post or column
    return "metal" if b.color in METAL else "box"


def name_parts(blobs: list[Blob], task: str, text: PartsText | None = None,
               ) -> tuple[list[tuple[str, str]], bool, Family]:
    """(name, colour) per part, top first with the base (if any) last; whether there is a base;
    the family whose vocabulary named them."""
    text = text or PartsText()
    family = family_for(task, text.words)
    if len(blobs) < 2:  # the figure did not come apart: the (complete) list is the plan
        named = follow_list([], text.entries)
        return named, bool(named) and named[-1][0] in _base_words(family), family
    axis = _sideways_axis(blobs)
    base, others = explode_order(blobs, axis)
    stacked = axis is None
    index = {id(b): i for i, b in enumerate(blobs)}
    roles = {id(b): role_of(b, others, family, stacked) for b in others}
    if axis is not None:  # a sideways explode: what is thin along it and about as large
        # across it as the others is a lid or a board (not a small rod, not a leg)
        spans = {id(b): _spans(b, axis)[1] for b in blobs}
        for k, b in enumerate(others):
            long_side, short_side = _extent(b)
            if roles[id(b)] != "cover" and flat_along(b, axis) and long_side < SLENDER * \
                    short_side and spans[id(b)] >= 0.5 * max(spans.values()):
                roles[id(b)] = "cover" if k == 0 else "plate"
    for group in _copies(others):  # copies share a role: a back-row copy shows its top only
        kin = [roles[id(o)] for o in group]
        for boxy in ("box", "metal", "slender"):
            if boxy in kin:
                for o in group:
                    if roles[id(o)] in ("cover", "plate"):
                        roles[id(o)] = boxy
                break
    names = {id(b): family.word(roles[id(b)]) for b in others}
    many = family.copies_word()
    for group in _copies(others):  # a family's repeated part: a car's wheels, a gearbox's gears
        if many and len(group) >= 2 and all(roles[id(o)] in ("box", "metal") for o in group):
            for o in group:
                names[id(o)] = many
    boxed = set()  # parts a parts box's "4x" named
    for entry in text.entries:  # a parts box's "4x": the family's repeated part
        if many and not entry.name and entry.qty >= 2 and entry.colour:
            for o in others:
                if o.color == entry.colour and roles[id(o)] in ("box", "metal"):
                    names[id(o)] = many
                    boxed.add(id(o))
    # A drawing whose words name no part (a parts box says only "1x", "4x") takes the
    # product's usual build.
    if family.stack and not (text.names or text.listed or any(e.name for e in text.entries)):
        _names_from_stack(others, names, family, boxed)
    if base is not None:
        names[id(base)] = family.word("base")
    # Text evidence: a leader from a callout or label names its part and that part's copies.
    told = {id(b): text.names[index[id(b)]] for b in blobs if index[id(b)] in text.names}
    for b in blobs:
        for o in blobs:
            if id(o) in told and id(b) not in told and _alike(b, o):
                told[id(b)] = told[id(o)]
    names.update(told)
    _names_from_list(blobs, names, told, text, base)
    order = others + ([base] if base is not None else [])
    named = follow_list([(names[id(b)], b.color) for b in order], text.entries,
                        base_last=base is not None,
                        guessed=frozenset(i for i, b in enumerate(order) if id(b) not in told))
    return named, base is not None, family


def _names_from_stack(others: list[Blob], names: dict[int, str], family: Family,
                      boxed: set[int]) -> None:
    """Parts of a drawing without words named after the family's usual build (stacks.py),
    unless that would rename a part a parts box named. Copies are parts alike in colour and
    size wherever they lie (a motor's two brushes sit on either side of its shaft), or of one
    colour and one shape guess."""
    groups: list[list[Blob]] = []
    for b in others:
        for g in groups:
            if _look_alike(g[0], b) or (g[0].color == b.color and names[id(g[0])] == names[id(b)]):
                g.append(b)
                break
        else:
            groups.append([b])
    words = stack_words([names[id(g[0])] for g in groups], [len(g) for g in groups],
                        family.stack)
    if words is None or any(id(b) in boxed and names[id(b)] != word
                            for g, word in zip(groups, words, strict=True) for b in g):
        return
    for group, word in zip(groups, words, strict=True):
        for b in group:
            names[id(b)] = word


def _look_alike(a: Blob, b: Blob) -> bool:
    """Same colour, and sides within a quarter of each other's."""
    (la, sa), (lb, sb) = _extent(a), _extent(b)
    return a.color == b.color and abs(la - lb) <= 0.25 * max(la, lb) and \
        abs(sa - sb) <= 0.25 * max(sa, sb)


def _names_from_list(blobs: list[Blob], names: dict[int, str], told: dict[int, str],
                     text: PartsText, base: Blob | None) -> None:
    """Parts no leader named and whose vocabulary word the parts list does not use take the
    list's unused words, top first, one word per group of copies."""
    listed = [n for n, _ in text.listed]
    if not listed:
        return
    used = {names[id(b)] for b in blobs if names[id(b)] in listed}
    spare = [n for n in dict.fromkeys(listed) if n not in used]
    groups: list[list[Blob]] = []
    for b in sorted(blobs, key=lambda b: (b is base, b.cy)):
        if id(b) in told or names[id(b)] in listed:
            continue
        for g in groups:
            if _alike(g[0], b):
                g.append(b)
                break
        else:
            groups.append([b])
    for g, word in zip(groups, spare, strict=False):
        for b in g:
            names[id(b)] = word


def _extent(b: Blob) -> tuple[float, float]:
    """The long and short sides of the smallest rectangle, at any angle, round a part."""
    (_, _), (w, h), _ = cv2.minAreaRect(cv2.findNonZero(b.mask.astype(np.uint8)))
    return max(w, h), max(1.0, min(w, h))


def _overlap_x(a: Blob, b: Blob) -> bool:
    """Whether two parts share some columns of the drawing."""
    return min(a.bbox[2], b.bbox[2]) > max(a.bbox[0], b.bbox[0])
