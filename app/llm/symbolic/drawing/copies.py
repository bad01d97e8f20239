"""Touching copies of one part told apart by their repeated faces.

Copies of a part are drawn alike: in a parallel view each is a translate of the others (in a
perspective view nearly so, shrinking a little with distance), lit by the same light. So the same
face of every copy (the top of each cell in a row, the cap of each cylinder lying side by side)
is a piece of the same tone and the same shape, and a part has only one face of each
orientation: several congruent same-tone pieces side by side are as many copies. A single box
never shows two: its visible faces have different orientations, so their shapes differ (a cube's
faces are congruent only under rotation, not translation). A piece enclosed by one other piece
is a detail drawn on that face (a terminal, a vent slot), not a face, and is never counted.

The repeated face with the most members (then the largest area) is taken as the copies' seeds,
and every other face piece joins the copy whose seed it shares the longest border with: a box's
faces meet along whole edges, while a neighbouring copy touches them at most at a corner.
"""

from __future__ import annotations

import cv2
import numpy as np

THIN_CUT = 0.7  # a stroke under this fraction of the typical seam is a leader
MIN_PIECE = 0.012  # of the region's pixels: smaller pieces are specks between strokes
RIDGE_K = 7  # px: closing/opening size that finds strokes up to ~5 px wide
SHAPE = 24  # px: pieces are compared on this normalised grid
MIN_IOU = 0.82  # two pieces this alike on the grid are the same face
MAX_LEAN = 0.03  # and their x-y correlations differ by at most this (mirror images differ)
MIN_SEED_SHARE = 0.18  # repeated faces covering less of the region are details (teeth, slots)


def copy_groups(val: np.ndarray, region: np.ndarray, top_tone: float) -> list[np.ndarray] | None:
    """Masks of the copies in one region, or None when no repeated face shows (one part, or
    parts this rule cannot tell apart).

    `val` is the max-channel tone of the crop, `top_tone` the tone of the region's brightest face.
    """
    total = int(region.sum())
    filled = filled_region(region)
    stroke = _strokes(val, top_tone)
    if _ruled(stroke | ~filled, filled):
        return None
    free = (region & ~stroke).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(free, connectivity=4)
    keep = [i for i in range(1, n) if stats[i, cv2.CC_STAT_AREA] >= max(12, MIN_PIECE * total)]
    if len(keep) < 2:
        return None
    lut = np.zeros(n, np.int32)
    lut[keep] = np.arange(1, len(keep) + 1)
    piece = lut[labels]  # 1..len(keep) on kept pieces, 0 elsewhere
    near, half = _nearest(piece, filled)
    piece, count = _join_thin_cuts(piece, near, half, len(keep) + 1)
    if count < 2:
        return None
    keep = list(range(1, count + 1))
    stats = np.zeros((count + 1, 5), np.int32)
    for i in keep:
        x, y, w, h = cv2.boundingRect((piece == i).astype(np.uint8))
        stats[i] = (x, y, w, h, int((piece == i).sum()))
    near, _ = _nearest(piece, filled)
    border, outside = _borders(near, filled, len(keep) + 1)
    tones = np.array([0.0] + [float(np.median(val[piece == i])) for i in range(1, len(keep) + 1)])
    areas = np.bincount(piece.ravel(), minlength=len(keep) + 1)
    ids = list(range(1, len(keep) + 1))
    faces = [i for i in ids if not _is_detail(i, border, outside)]
    shapes = {i: _shape(piece == i, stats[i]) for i in faces}
    leans = {i: _lean(piece == i) for i in faces}
    classes = [run for c in _classes(faces, shapes, leans, tones, areas, stats, keep)
               for run in _touching(_shared_faces(c, border, outside, areas), border)]
    cells = np.bincount(near.ravel(), minlength=len(keep) + 1)
    seeds = _seed_class(classes, cells, int(filled.sum()))
    if seeds is None:
        return None
    seeds = seeds + _disfigured(seeds, faces, tones, areas, leans, border)
    if _lettered(seeds, near, stroke & filled):
        return None
    groups = _assign(seeds, ids, border, near, piece)
    if groups is None or len(groups) < 2:
        return None
    owner = np.zeros(len(keep) + 1, np.int32)
    for g, members in enumerate(groups):
        owner[members] = g + 1
    cell = owner[near]
    return [region & (cell == g + 1) for g in range(len(groups))]


def filled_region(region: np.ndarray) -> np.ndarray:
    """The region closed across thin gaps and with its holes filled: outlines of another colour
    family (or thinner than the opening that made the region) leave gaps and holes in it."""
    closed = cv2.morphologyEx(np.pad(region.astype(np.uint8), RIDGE_K), cv2.MORPH_CLOSE,
                              np.ones((RIDGE_K, RIDGE_K), np.uint8))[RIDGE_K:-RIDGE_K,
                                                                     RIDGE_K:-RIDGE_K]
    contours, _ = cv2.findContours(closed, cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_SIMPLE)
    out = np.zeros(region.shape, np.uint8)
    cv2.drawContours(out, contours, -1, 1, cv2.FILLED)
    return out > 0


def _strokes(val: np.ndarray, top_tone: float) -> np.ndarray:
    """Outline pixels: far darker (or, round a dark part, lighter) than its top face, as before,
    or a thin line darker or lighter than the faces on both sides of it (a black-hat or top-hat
    response: a mid-grey outline on a bright face, softened by the median filter), or a step
    between two faces of different tone where no outline is drawn. A face filled with a smooth
    gradient has none of these."""
    v = val.astype(np.int16)
    absolute = (v < 0.5 * top_tone) if top_tone >= 90 else (v > top_tone + 45)
    k = cv2.getStructuringElement(cv2.MORPH_RECT, (RIDGE_K, RIDGE_K))
    u8 = val.astype(np.uint8)
    dark = cv2.morphologyEx(u8, cv2.MORPH_BLACKHAT, k).astype(np.int16)
    light = cv2.morphologyEx(u8, cv2.MORPH_TOPHAT, k).astype(np.int16)
    ridge = max(14.0, 0.12 * top_tone)
    grad = cv2.morphologyEx(u8, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)).astype(np.int16)
    step = max(12.0, 0.07 * top_tone)
    return absolute | (dark > ridge) | (light > ridge) | (grad > step)


def _nearest(piece: np.ndarray, filled: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every pixel labelled with its nearest piece (strokes and specks split between the pieces
    on either side of them), and its distance to it (half a stroke's width on the seam)."""
    zero = piece > 0
    dist, idx = cv2.distanceTransformWithLabels((~zero).astype(np.uint8), cv2.DIST_L2, 3,
                                             labelType=cv2.DIST_LABEL_PIXEL)
    order = piece[zero]  # DIST_LABEL_PIXEL numbers the zero pixels in raster order from 1
    near = order[np.clip(idx - 1, 0, len(order) - 1)]
    return np.where(filled, near, 0), dist


def _join_thin_cuts(piece: np.ndarray, near: np.ndarray, half: np.ndarray,
                    n: int) -> tuple[np.ndarray, int]:
    """Pieces rejoined across strokes much thinner than the outlines: a leader line or a thin
    guide line drawn across a face cuts it, but it is far thinner than the outline between two
    faces (the rule the face-structure split uses too). Not two pieces of one size: a leader
    cuts a face anywhere, while a thin line between two equal pieces is the outline between
    two copies drawn lighter than the silhouette. Returns the relabelled pieces."""
    seams: dict[tuple[int, int], list[float]] = {}
    for a, b, da, db in ((near[:, :-1], near[:, 1:], half[:, :-1], half[:, 1:]),
                         (near[:-1, :], near[1:, :], half[:-1, :], half[1:, :])):
        diff = (a != b) & (a > 0) & (b > 0)
        for pa, pb, w in zip(a[diff], b[diff], (da[diff] + db[diff]), strict=True):
            seams.setdefault((min(pa, pb), max(pa, pb)), []).append(float(w))
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    widths = {k: float(np.median(v)) for k, v in seams.items() if len(v) >= 4}
    areas = np.bincount(piece.ravel(), minlength=n)
    if widths:
        ref = float(np.median(list(widths.values())))
        for (a, b), w in widths.items():
            if w < THIN_CUT * ref and min(areas[a], areas[b]) < 0.6 * max(areas[a], areas[b]):
                parent[find(a)] = find(b)
    roots = sorted({find(i) for i in range(1, n)})
    lut = np.zeros(n, np.int32)
    for i in range(1, n):
        lut[i] = roots.index(find(i)) + 1
    return lut[piece], len(roots)


def _borders(near: np.ndarray, filled: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Border lengths (pixel pairs) between neighbouring pieces, and each piece's border with
    the outside of the filled region."""
    border = np.zeros((n, n), np.int64)
    outside = np.zeros(n, np.int64)
    for a, b in ((near[:, :-1], near[:, 1:]), (near[:-1, :], near[1:, :])):
        diff = a != b
        pa, pb = a[diff], b[diff]
        inner = (pa > 0) & (pb > 0)
        np.add.at(border, (pa[inner], pb[inner]), 1)
        edge = pa[pb == 0]
        np.add.at(outside, edge[edge > 0], 1)
        edge = pb[pa == 0]
        np.add.at(outside, edge[edge > 0], 1)
    border = border + border.T
    # The crop's own edge is outside too.
    for line in (near[0], near[-1], near[:, 0], near[:, -1]):
        np.add.at(outside, line[line > 0], 1)
    return border, outside


def _is_detail(i: int, border: np.ndarray, outside: np.ndarray) -> bool:
    """A piece enclosed by one other piece (no outside border, nearly all its border with one
    neighbour) is a detail drawn on that face."""
    total = int(border[i].sum() + outside[i])
    return total > 0 and outside[i] <= 0.05 * total and int(border[i].max()) >= 0.85 * total


def _shape(mask: np.ndarray, stat: np.ndarray) -> np.ndarray:
    """A piece's mask on a SHAPE x SHAPE grid over its bounding box."""
    x, y, w, h = (int(v) for v in stat[:4])
    crop = mask[y:y + h, x:x + w].astype(np.float32)
    return cv2.resize(crop, (SHAPE, SHAPE), interpolation=cv2.INTER_AREA) > 0.5


def _lean(mask: np.ndarray) -> float:
    """The correlation of x and y over a piece's pixels: which way it leans. A translate leans
    the same way; the mirror image (a box's left and right faces, a thin leg's two sides that
    look alike on the grid) leans the other way."""
    m = cv2.moments(mask.astype(np.uint8), binaryImage=True)
    return float(m["mu11"] / max(np.sqrt(m["mu20"] * m["mu02"]), 1e-9))


def _classes(faces: list[int], shapes: dict, leans: dict, tones: np.ndarray,
             areas: np.ndarray, stats: np.ndarray, keep: list[int]) -> list[list[int]]:
    """Faces grouped into classes of translates: same tone, similar size and aspect (within a
    perspective's shrinking), the same shape on the normalised grid, the same lean."""
    parent = {i: i for i in faces}

    def find(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    tone_tol = max(8.0, 0.06 * float(tones.max()))
    for k, a in enumerate(faces):
        wa, ha = stats[a, 2:4]
        for b in faces[k + 1:]:
            wb, hb = stats[b, 2:4]
            if abs(tones[a] - tones[b]) > tone_tol:
                continue
            if min(areas[a], areas[b]) < 0.6 * max(areas[a], areas[b]):
                continue
            if min(wa, wb) < 0.7 * max(wa, wb) or min(ha, hb) < 0.7 * max(ha, hb):
                continue
            if abs(leans[a] - leans[b]) > MAX_LEAN:
                continue
            inter = np.logical_and(shapes[a], shapes[b]).sum()
            union = np.logical_or(shapes[a], shapes[b]).sum()
            if inter >= MIN_IOU * union:
                parent[find(a)] = find(b)
    out: dict[int, list[int]] = {}
    for i in faces:
        out.setdefault(find(i), []).append(i)
    return [c for c in out.values() if len(c) >= 2]


def _ruled(lines: np.ndarray, filled: np.ndarray) -> bool:
    """Whether strokes rule the region into a grid: at least two inner horizontal rules and one
    inner vertical rule running right across it. That is a table of text (a parts list drawn
    on a grey panel), whose equal cells are not copies of a part; copies in a view are seen at
    an angle, or side by side in one row or one column."""
    h, w = filled.shape
    if h < 12 or w < 12:
        return False
    rows = (lines & filled).sum(1) >= 0.85 * np.maximum(filled.sum(1), 1)
    cols = (lines & filled).sum(0) >= 0.85 * np.maximum(filled.sum(0), 1)
    inner_rows = rows[4:-4] & (filled.sum(1)[4:-4] >= 0.5 * w)
    inner_cols = cols[4:-4] & (filled.sum(0)[4:-4] >= 0.5 * h)
    return _runs(inner_rows) >= 2 and _runs(inner_cols) >= 1


def _runs(flags: np.ndarray) -> int:
    """How many separate runs of True a 1-D array holds."""
    f = flags.astype(np.int8)
    return int(((f[1:] - f[:-1]) == 1).sum() + f[0]) if len(f) else 0


def _shared_faces(members: list[int], border: np.ndarray, outside: np.ndarray,
                  areas: np.ndarray) -> list[int]:
    """A class less the members that share a third face: a face of another orientation
    that runs along two of them says they are faces of one part (the two side faces of a
    table leg under its small top, mirror images alike in tone and shape), while each copy's
    other faces run along its own repeated face only, meeting the next copy's at a corner."""
    drop: set[int] = set()
    inside = set(members)
    for p in range(1, border.shape[0]):
        if p in inside:
            continue
        touch = [(int(border[p, m]), m) for m in members if border[p, m] > 0]
        if len(touch) < 2:
            continue
        touch.sort(reverse=True)
        (b0, m0), (b1, m1) = touch[0], touch[1]
        # Whole edges along both: a fair share of the third face's border (where copies meet
        # at a corner the border is a few pixels of stroke). Or a face running along every
        # member for a fair part of its side: an open tray's side along the floors of all its
        # compartments, repeated faces of one part. (Cylinders lying side by side show each
        # cap against its own side and the next cylinder's: along two members, not all.)
        share = b1 >= max(6.0, 0.2 * (border[p].sum() + outside[p]))
        every = len(touch) == len(members) >= 3 and all(
            b >= 0.2 * np.sqrt(areas[m]) for b, m in touch)
        if b1 >= 0.5 * b0 and (share or every):
            drop.update((m0, m1))
    return [m for m in members if m not in drop]


def _touching(members: list[int], border: np.ndarray) -> list[list[int]]:
    """A class split into runs of members that border each other directly: copies join into
    one region because they touch, so their repeated faces lie side by side, one stroke apart
    (cells in a row, caps of cylinders side by side). The same face twice with other faces
    between is one part seen twice (an open tray's inner far wall and its outer near wall)."""
    left, runs = set(members), []
    while left:
        run, todo = [], [left.pop()]
        while todo:
            i = todo.pop()
            run.append(i)
            for j in [j for j in left if border[i, j] > 0]:
                left.discard(j)
                todo.append(j)
        if len(run) >= 2:
            runs.append(sorted(run))
    return runs


def _seed_class(classes: list[list[int]], areas: np.ndarray, total: int) -> list[int] | None:
    """The repeated face that marks the copies: the class with most members, then most area;
    none when the repeated faces are too small a share of the region to be whole faces."""
    best = None
    for c in classes:
        share = float(areas[c].sum()) / total
        if share < MIN_SEED_SHARE:
            continue
        key = (len(c), share)
        if best is None or key > best[0]:
            best = (key, c)
    return best[1] if best else None


def _disfigured(seeds: list[int], faces: list[int], tones: np.ndarray, areas: np.ndarray,
                leans: dict, border: np.ndarray) -> list[int]:
    """Faces of the seeds' tone and size, lying against them, that failed the shape test: the
    same face of one more copy, disfigured by a detail or a leader's arrowhead (or a part of
    another shape lying against the copies: a part of its own either way, since a part shows
    one face of each orientation). Leaning the same way: a copy's face of another orientation
    (the mirror image of the seed, in the same tone by chance of the light) is not one."""
    tone = float(np.median(tones[seeds]))
    lean = float(np.median([leans[i] for i in seeds]))
    tol = max(8.0, 0.06 * float(tones.max()))
    size = float(np.median(areas[seeds]))
    return [i for i in faces if i not in seeds and abs(tones[i] - tone) <= tol
            and 0.6 * size <= areas[i] <= 1.5 * size and border[i, seeds].sum() > 0
            and abs(leans[i] - lean) <= 2 * MAX_LEAN]


def _lettered(seeds: list[int], near: np.ndarray, ink: np.ndarray) -> bool:
    """Whether most seeds hold a glyph: a solid stroke blob of text size lying inside the seed's
    own cell, clear of its edges. Such cells are the rows of a parts list (a number in each),
    not copies of a part; a detail drawn on a face is outlined (a ring around a hole), and
    outlines reach the edges of the cells."""
    n, lab, st, _ = cv2.connectedComponentsWithStats(ink.astype(np.uint8), connectivity=8)
    seen = set()
    for j in range(1, n):
        x, y, w, h, a = (int(v) for v in st[j])
        if not (4 <= h <= 40 and w <= 1.6 * h + 4) or x == 0 or y == 0:
            continue
        if x + w >= ink.shape[1] or y + h >= ink.shape[0]:
            continue
        box = near[max(0, y - 2):y + h + 2, max(0, x - 2):x + w + 2]
        owners = np.unique(box)
        if len(owners) != 1 or owners[0] not in seeds:
            continue
        holes = filled_region(lab[y:y + h, x:x + w] == j).sum()
        if a >= 0.5 * holes:  # a solid glyph, not a detail's outline ring
            seen.add(int(owners[0]))
    return len(seen) >= max(2, (len(seeds) + 1) // 2)


def _assign(seeds: list[int], ids: list[int], border: np.ndarray, near: np.ndarray,
            piece: np.ndarray) -> list[list[int]] | None:
    """Every other piece joins the copy whose seed face it shares the longest border with (any
    two visible faces of a box share an edge, so each face of a copy borders its seed; summing
    borders over a copy's faces would let a copy's side face pull in the next copy's, which
    lies along it). Pieces that border no seed (fragments cut off by a leader or a detail)
    then join the copy they border most."""
    groups = [[s] for s in seeds]
    pending = [i for i in ids if i not in seeds]
    order = sorted(pending, key=lambda i: -int(border[i, seeds].max()))
    for i in order:
        b = border[i, seeds]
        if b.max() <= 0:
            continue
        groups[int(np.argmax(b))].append(i)
        pending.remove(i)
    while pending:
        best = None
        for i in pending:
            for g, members in enumerate(groups):
                b = int(border[i, members].sum())
                if b > 0 and (best is None or b > best[0]):
                    best = (b, i, g)
        if best is None:
            break
        _, i, g = best
        groups[g].append(i)
        pending.remove(i)
    groups[0].extend(pending)  # bordering nothing at all: specks, given to any copy
    return groups
