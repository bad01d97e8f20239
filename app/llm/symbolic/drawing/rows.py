"""A row of copies carried on: when some copies of a part came apart and a neighbour of theirs
of the same colour is several copies still joined, the row's step cuts it.

Copies drawn side by side sit one step apart, all the same size. The face and repeat rules
(instances.py) split a region only when its own pixels show the copies; a run of copies whose
seams they cannot see (shaded cylinders, thin outlines) stays one region. The copies that did
come apart give what that region lacks: the step of the row and the size of one copy. A region
of their colour that lies on the row's line, as wide across it as one copy and as long along it
as a whole number of copies set one step apart, is that many copies. A part of the same colour
that only happens to sit near the row (a base, a lid) is neither that thin across nor on the
line, and is left whole.
"""

from __future__ import annotations

import numpy as np

from app.llm.symbolic.drawing.parts import Blob, describe_mask

SAME_SIZE = 0.2  # copies' extents differ by at most this share
STEP_AGREE = 0.25  # consecutive steps of the row differ by at most this share of the step
MAX_GAP = 1.3  # the step is at most this many copies' lengths (copies touch or nearly)
ACROSS = 0.25  # a run's width across the row is one copy's, within this share
ON_LINE = 0.25  # its centre lies this close to the row's line, in copy widths
ON_STEP = 0.3  # and each of its copies this close to a place of the row, in steps
MAX_RUN = 8
FRAGMENT = 0.75  # a piece of the row's colour smaller than this share of a copy is part of one
AT_PLACE = 0.5  # when its centre lies within this many steps of that copy's place
SEAM_ALONG = 0.7  # a copy's long axis this close to the row's direction (cos) is not a seam


def continue_rows(figure: np.ndarray, blobs: list[Blob]) -> list[Blob]:
    """The blobs, with every run of joined copies next to a row of split ones cut into its
    copies."""
    out = list(blobs)
    for colour in sorted({b.color for b in blobs}):
        row = _row_of([b for b in out if b.color == colour])
        if row is None:
            continue
        members, origin, step = row
        cut = []
        for blob in [b for b in out if b.color == colour and not any(b is m for m in members)]:
            pieces = _cut(figure, blob, members, origin, step)
            if pieces:
                at = next(i for i, b in enumerate(out) if b is blob)
                out[at:at + 1] = pieces
                cut += pieces
        if cut:
            out = _join_fragments(figure, out, [*members, *cut], origin, step)
    return out


def _join_fragments(figure: np.ndarray, blobs: list[Blob], copies: list[Blob],
                    origin: np.ndarray, step: np.ndarray) -> list[Blob]:
    """The blobs, with each piece of the row's colour smaller than a copy and lying at a copy's
    place (a side face the outlines cut off) joined to that copy."""
    area = float(np.median([c.area for c in copies]))
    out = list(blobs)
    for piece in [b for b in blobs if b.color == copies[0].color
                  and not any(b is c for c in copies) and b.area <= FRAGMENT * area]:
        at = _place(piece, origin, step)
        host = min(copies, key=lambda c: abs(_place(c, origin, step) - at))
        if abs(_place(host, origin, step) - at) > AT_PLACE:
            continue
        joined = describe_mask(figure, host.full_mask(figure.shape[:2])
                               | piece.full_mask(figure.shape[:2]))
        copies = [joined if c is host else c for c in copies]
        out = [joined if b is host else b for b in out if b is not piece]
    return out


def _place(blob: Blob, origin: np.ndarray, step: np.ndarray) -> float:
    """Where the blob's centre lies along the row, in steps from the origin."""
    return float((_centre(blob) - origin) @ step) / float(step @ step)


def _extents(blob: Blob, unit: np.ndarray) -> tuple[float, float, np.ndarray]:
    """A blob's length along a direction and width across it (2nd-98th percentile spans of its
    pixels), and its pixels' positions (x, y)."""
    ys, xs = np.nonzero(blob.mask)
    pts = np.stack([xs + blob.bbox[0], ys + blob.bbox[1]], axis=1).astype(float)
    along = pts @ unit
    across = pts @ np.array([-unit[1], unit[0]])
    lo, hi = np.percentile(along, [2, 98])
    lo2, hi2 = np.percentile(across, [2, 98])
    return float(hi - lo), float(hi2 - lo2), pts


def _centre(blob: Blob) -> np.ndarray:
    """The blob's pixel centre (x, y)."""
    ys, xs = np.nonzero(blob.mask)
    return np.array([xs.mean() + blob.bbox[0], ys.mean() + blob.bbox[1]])


def _alike(a: Blob, b: Blob) -> bool:
    """Whether two blobs have the same box size, within SAME_SIZE."""
    wa, ha = a.bbox[2] - a.bbox[0], a.bbox[3] - a.bbox[1]
    wb, hb = b.bbox[2] - b.bbox[0], b.bbox[3] - b.bbox[1]
    return abs(wa - wb) <= SAME_SIZE * max(wa, wb) and abs(ha - hb) <= SAME_SIZE * max(ha, hb)


def _row_of(group: list[Blob]) -> tuple[list[Blob], np.ndarray, np.ndarray] | None:
    """The largest set of same-size blobs set at an even step, as (members in order, the first
    member's centre, the step vector); None when there is none of two or more."""
    best = None
    for seed in group:
        members = [b for b in group if _alike(seed, b)]
        if len(members) >= 2 and (best is None or len(members) > len(best)):
            best = members
    if best is None:
        return None
    centres = np.array([_centre(b) for b in best])
    direction = centres[-1] - centres[0] if len(best) == 2 else _principal(centres)
    order = np.argsort(centres @ direction)
    members, centres = [best[i] for i in order], centres[order]
    steps = np.diff(centres, axis=0)
    step = np.median(steps, axis=0)
    size = float(np.hypot(*step))
    if size < 1 or np.any(np.hypot(*(steps - step).T) > STEP_AGREE * size):
        return None
    length, _, _ = _extents(members[0], step / size)
    if size > MAX_GAP * length:
        return None
    return members, centres[0], step


def _principal(points: np.ndarray) -> np.ndarray:
    """The direction the points spread along most."""
    centred = points - points.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    return vt[0]


def _cut(figure: np.ndarray, blob: Blob, members: list[Blob], origin: np.ndarray,
         step: np.ndarray) -> list[Blob] | None:
    """The blob cut into copies at the row's places, or None when it is not a run of the row's
    copies."""
    size = float(np.hypot(*step))
    unit = step / size
    length, width = np.median([_extents(m, unit)[:2] for m in members], axis=0)
    run_length, run_width, pts = _extents(blob, unit)
    count = int(round(1 + (run_length - length) / size))
    if not 2 <= count <= MAX_RUN or abs(run_width - width) > ACROSS * width:
        return None
    offset = _centre(blob) - origin
    if abs(offset @ np.array([-unit[1], unit[0]])) > ON_LINE * width:
        return None
    # The run's copies, one step apart about its centre, must each sit on a place of the row.
    places = offset @ unit / size + np.arange(count) - (count - 1) / 2.0
    if np.any(np.abs(places - np.round(places)) > ON_STEP):
        return None
    # Each pixel goes to the copy whose centre is nearest across the seams, which run along a
    # copy's long axis (a tall cell's side) unless that axis is the row's own. (Centring the
    # copies on the row's places instead cost a battery pack a cell on the tuning sets.)
    seam = _principal(np.argwhere(members[0].mask)[:, ::-1].astype(float))
    if abs(seam @ unit) > SEAM_ALONG:
        seam = np.array([-unit[1], unit[0]])
    normal = np.array([-seam[1], seam[0]])
    centres = _centre(blob)[None, :] + (np.arange(count) - (count - 1) / 2.0)[:, None] * step
    owner = np.argmin(np.abs((pts @ normal)[:, None] - (centres @ normal)[None, :]), axis=1)
    pieces = []
    for k in range(count):
        mask = np.zeros(figure.shape[:2], bool)
        mine = pts[owner == k].astype(int)
        mask[mine[:, 1], mine[:, 0]] = True
        piece = describe_mask(figure, mask)
        if piece is None:
            return None
        pieces.append(piece)
    return pieces
