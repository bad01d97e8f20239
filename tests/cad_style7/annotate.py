"""Where the text goes on a sheet and how it is drawn: callouts, labels, letters, boxes, blocks."""

from __future__ import annotations

import string
from dataclasses import dataclass, field

import cv2
import numpy as np
import panels
from PIL import ImageDraw

HEADERS = [("ITEM", "DESCRIPTION", "QTY", "COLOUR"), ("No.", "Part", "Qty", "Color"),
           ("#", "NAME", "QTY", "COLOR"), ("Pos.", "Part name", "Pcs", "Colour")]


@dataclass
class Plan:
    """The reserved model rectangle, a panel rectangle and the strings the text kind needs."""

    kind: str
    model: tuple
    box: tuple | None = None
    opts: dict = field(default_factory=dict)


def types_of(components: list, colors: list) -> list[dict]:
    """Distinct (name, colour) part types in order of first appearance, with their copies."""
    out: dict = {}
    for i, key in enumerate(zip(components, colors, strict=True)):
        out.setdefault(key, []).append(i)
    return [{"name": n, "color": c, "idx": idx} for (n, c), idx in out.items()]


def _label_texts(types, ink: panels.Ink, rng, coloured: bool) -> list:
    """(text, copy indices) for name labels, one per type or one per copy."""
    per_copy = rng.random() < 0.35
    fmt = rng.choice(["{n} x{k}", "{n} ({k})", "{k}x {n}", "{n} \u00d7{k}"])
    with_colour = (not coloured) or rng.random() < 0.2
    out = []
    for t in types:
        name = ink.word(t["name"])
        if with_colour:
            name = rng.choice(["{n} - {c}", "{c} {n}", "{n} ({c})"]).format(
                n=name, c=ink.word(t["color"]))
        if per_copy or len(t["idx"]) == 1:
            out += [(name, [i]) for i in t["idx"]]
        else:
            out.append((fmt.format(n=name, k=len(t["idx"])), list(t["idx"])))
    return out


def _strings(kind, types, ink, rng, coloured, title) -> dict:
    """Every string a text kind will draw, chosen before the layout is made."""
    if kind == "callouts-table":
        head = list(HEADERS[int(rng.integers(len(HEADERS)))])
        colour_col = (not coloured) or rng.random() < 0.6
        rows = [head if colour_col else head[:3]]
        for k, t in enumerate(types):
            row = [str(k + 1), ink.word(t["name"]), str(len(t["idx"])), ink.word(t["color"])]
            rows.append(row if colour_col else row[:3])
        return {"rows": rows, "ruled": rng.random() < 0.6, "all": rng.random() < 0.4}
    if kind == "letters-legend":
        colour = (not coloured) or rng.random() < 0.5
        lines = []
        for k, t in enumerate(types):
            text = ink.word(t["name"]) + (f"  x{len(t['idx'])}" if len(t["idx"]) > 1 else "")
            lines.append((string.ascii_uppercase[k], text + (
                f", {ink.word(t['color'])}" if colour else "")))
        return {"lines": lines, "framed": rng.random() < 0.6, "shape": rng.choice(
            ["circle", "square", "plain"]), "all": rng.random() < 0.4}
    if kind == "labels":
        return {"labels": _label_texts(types, ink, rng, coloured), "framed": rng.random() < 0.4}
    if kind == "title-block":
        return {"fields": panels.title_fields(title, rng)}
    return {}


def _panel_place(area, size, rng, ink) -> tuple:
    """A panel of this size on the right, at the bottom or in a corner; returns (box, model)."""
    x0, y0, x1, y1 = area
    w, h = size
    m = ink.size * 1.2
    side = rng.choice(["right", "bottom", "corner"])
    if side == "right" and w < 0.42 * (x1 - x0) and h < (y1 - y0) - 2 * m:
        top = y0 + m if rng.random() < 0.5 else (y0 + y1 - h) / 2
        return (x1 - m - w, top, x1 - m, top + h), (x0, y0, x1 - w - 2 * m, y1)
    if side == "corner":
        left, top = rng.random() < 0.5, rng.random() < 0.5
        bx = x0 + m if left else x1 - m - w
        by = y0 + m if top else y1 - m - h
        box = (bx, by, bx + w, by + h)
        if (x1 - x0 - w) * (y1 - y0) > (x1 - x0) * (y1 - y0 - h) and w < 0.42 * (x1 - x0):
            return box, (x0 + w + 2 * m, y0, x1, y1) if left else (x0, y0, x1 - w - 2 * m, y1)
        return box, (x0, y0 + h + 2 * m, x1, y1) if top else (x0, y0, x1, y1 - h - 2 * m)
    left = rng.choice([x0 + m, x1 - m - w, (x0 + x1 - w) / 2])
    return (left, y1 - m - h, left + w, y1 - m), (x0, y0, x1, y1 - h - 2 * m)


def reserve(kind, area, ink, types, rng, coloured, title, n_thumb=0, wide=False) -> Plan:
    """Split the drawing area between the model and the text kind's panel and margins."""
    # A wide model gets its labels above and below it rather than beside it.
    opts = _strings(kind, types, ink, rng, coloured, title)
    opts["wide"] = wide and kind in ("callouts-table", "letters-legend", "labels")
    x0, y0, x1, y1 = area
    m, box = ink.size * 1.5, None
    if kind == "callouts-table":
        box, model = _panel_place(area, panels.table_size(opts["rows"], ink), rng, ink)
        side = ink.size * 5
    elif kind == "letters-legend":
        box, model = _panel_place(area, panels.legend_size(opts["lines"], ink), rng, ink)
        side = ink.size * 4.5
    elif kind == "labels":
        widest = max(ink.width(t) for t, _ in opts["labels"])
        model, side = area, min(widest + ink.size * 4, 0.24 * (x1 - x0))
    elif kind == "parts-box":
        box, model = _thumb_box(area, ink, rng, n_thumb, opts)
        side = m
    elif kind == "title-block":
        bw, bh = min(0.5 * (x1 - x0), ink.size * 30), ink.size * 6.2
        box = (x1 - m - bw, y1 - m - bh, x1 - m, y1 - m)
        model, side = (x0, y0, x1, y1 - bh - 2 * m), m
    else:
        model, side = area, m
    mx0, my0, mx1, my1 = model
    if opts["wide"]:
        side, m = m, ink.size * 4.6
    return Plan(kind, (mx0 + side, my0 + m, mx1 - side, my1 - m), box, opts)


def _thumb_box(area, ink, rng, n, opts) -> tuple:
    """A parts box along the top, the bottom or the left edge, sized for n thumbnails."""
    x0, y0, x1, y1 = area
    m = ink.size * 1.2
    where = rng.choice(["top", "bottom", "left"])
    if where == "left":
        t = min((y1 - y0 - 2 * m) / n - ink.size, 0.16 * (x1 - x0), 170)
        opts["thumb"] = int(t)
        w = t + ink.size * 4.2
        h = n * (t + ink.size)
        top = (y0 + y1 - h) / 2
        return (x0 + m, top, x0 + m + w, top + h), (x0 + w + 2 * m, y0, x1, y1)
    t = min((x1 - x0 - 2 * m) / n - ink.size * 4.2, 0.16 * (y1 - y0), 170)
    opts["thumb"] = int(max(t, 30))
    w, h = n * (opts["thumb"] + ink.size * 4.2), opts["thumb"] + ink.size * 1.2
    left = x0 + m if rng.random() < 0.5 else x1 - m - w
    if where == "top":
        return (left, y0 + m, left + w, y0 + m + h), (x0, y0 + h + 2 * m, x1, y1)
    return (left, y1 - m - h, left + w, y1 - m), (x0, y0, x1, y1 - h - 2 * m)


def anchors(part_map: np.ndarray, origin, n: int) -> list:
    """For each part, a visible pixel well inside it near its middle (sheet coordinates)."""
    out = []
    for i in range(n):
        mask = (part_map == i).astype(np.uint8)
        if mask.sum() == 0:
            out.append(None)
            continue
        dist = cv2.distanceTransform(np.pad(mask, 1), cv2.DIST_L2, 3)[1:-1, 1:-1]
        ys, xs = np.nonzero(dist >= 0.7 * dist.max())
        cy, cx = np.argwhere(mask).mean(axis=0)
        k = int(np.argmin((ys - cy) ** 2 + (xs - cx) ** 2))
        out.append((float(xs[k] + origin[0]), float(ys[k] + origin[1])))
    return out


def _pack(want: list, sizes: list, lo: float, hi: float, pad: float) -> list:
    """Start positions near the wanted ones, in order, not overlapping, within [lo, hi]."""
    out, pos = [], lo
    for w, s in zip(want, sizes, strict=True):
        pos = max(pos, w - s / 2)
        out.append(pos)
        pos += s + pad
    for k in range(len(out) - 1, -1, -1):
        limit = hi if k == len(out) - 1 else out[k + 1] - pad
        out[k] = max(lo, min(out[k], limit - sizes[k]))
    return out


def _split(order, first, room) -> list:
    """The ids for the first column (or row); alternate when one side would overflow."""
    if max(len(first), len(order) - len(first)) > room:
        return order[::2]
    return first


def _columns(targets, sizes, bbox, bounds, gap) -> list:
    """Label boxes in two columns beside the model, ordered so leaders do not cross."""
    order = sorted(range(len(targets)), key=lambda i: targets[i][0])
    cx = (bbox[0] + bbox[2]) / 2
    room = int((bounds[3] - bounds[1]) // (max(s[1] for s in sizes) + gap * 0.4))
    left = _split(order, [i for i in order if targets[i][0] < cx], room)
    boxes = [None] * len(targets)
    for ids in (left, [i for i in order if i not in left]):
        ids = sorted(ids, key=lambda i: targets[i][1])
        ys = _pack([targets[i][1] for i in ids], [sizes[i][1] for i in ids], bounds[1],
                   bounds[3], gap * 0.4)
        for i, y in zip(ids, ys, strict=True):
            w, h = sizes[i]
            x = max(bounds[0], bbox[0] - gap - w) if i in left else min(bounds[2] - w,
                                                                         bbox[2] + gap)
            boxes[i] = (x, y, x + w, y + h)
    return boxes


def _rows(targets, sizes, bbox, bounds, gap) -> list:
    """Label boxes in two rows above and below a wide model."""
    order = sorted(range(len(targets)), key=lambda i: targets[i][0])
    cy = (bbox[1] + bbox[3]) / 2
    room = int((bounds[2] - bounds[0]) // (max(s[0] for s in sizes) + gap * 0.4))
    top = _split(order, [i for i in order if targets[i][1] < cy], room)
    boxes = [None] * len(targets)
    for ids in (top, [i for i in order if i not in top]):
        xs = _pack([targets[i][0] for i in ids], [sizes[i][0] for i in ids], bounds[0],
                   bounds[2], gap * 0.4)
        for i, x in zip(ids, xs, strict=True):
            w, h = sizes[i]
            y = max(bounds[1], bbox[1] - gap - h) if i in top else min(bounds[3] - h,
                                                                      bbox[3] + gap)
            boxes[i] = (x, y, x + w, y + h)
    return boxes


def _leader(draw, box, target, ink, tip: str) -> None:
    """A leader line from the side of a label box to its target, ending in a dot or arrow."""
    x = box[2] if target[0] > box[2] else box[0] if target[0] < box[0] else (box[0] + box[2]) / 2
    y = (box[1] + box[3]) / 2
    if box[0] <= target[0] <= box[2]:
        y = box[3] if target[1] > box[3] else box[1]
    lw = max(1, ink.size // 12)
    draw.line((x, y, *target), fill=ink.rgb, width=lw)
    r = max(2.0, ink.size / 6)
    if tip == "dot":
        draw.ellipse((target[0] - r, target[1] - r, target[0] + r, target[1] + r), fill=ink.rgb)
    elif tip == "arrow":
        d = np.array(target) - (x, y)
        d = d / (np.linalg.norm(d) + 1e-9)
        p = np.array(target)
        side = np.array([-d[1], d[0]])
        pts = [tuple(p), tuple(p - d * r * 3.5 + side * r * 1.3), tuple(p - d * r * 3.5 - side * r
                                                                      * 1.3)]
        draw.polygon(pts, fill=ink.rgb)


def _tags(draw, items, where, ink, rng, shape, fill) -> None:
    """Numbers or letters in circles, squares or bare, with leaders to their targets."""
    tip = rng.choice(["dot", "arrow", "none"])
    for (_, targets), box in zip(items, where, strict=True):
        for t in targets:
            _leader(draw, box, t, ink, tip)
    for (text, _), box in zip(items, where, strict=True):
        lw = max(1, ink.size // 10)
        if shape == "circle":
            draw.ellipse(box, outline=ink.rgb, width=lw, fill=fill)
        elif shape == "square":
            draw.rectangle(box, outline=ink.rgb, width=lw, fill=fill)
        centre = ((box[0] + box[2]) / 2, (box[1] + box[3]) / 2)
        draw.text(centre, text, font=ink.f(1.05, bold=True), fill=ink.rgb, anchor="mm")


def _targets(idx, points, every: bool) -> list:
    """The anchor points a tag points at: every visible copy or the first one."""
    pts = [points[i] for i in idx if points[i] is not None]
    return pts if every else pts[:1]


def draw(plan: Plan, canvas, ink, types, points, bbox, area, rng, thumbs=None, fill=None):
    """Draw the planned text kind onto the PIL canvas."""
    d = ImageDraw.Draw(canvas)
    o = plan.opts
    gap = ink.size * 2.2
    place = _rows if o.get("wide") else _columns
    if plan.kind in ("callouts-table", "letters-legend"):
        numbers = plan.kind == "callouts-table"
        items = [(str(k + 1) if numbers else string.ascii_uppercase[k],
                  _targets(t["idx"], points, o["all"])) for k, t in enumerate(types)]
        s = ink.size * 1.9
        where = place([it[1][0] for it in items], [(s, s)] * len(items), bbox, area, gap)
        _tags(d, items, where, ink, rng, "circle" if numbers else o["shape"], fill)
        if numbers:
            panels.table(d, plan.box[:2], o["rows"], ink, o["ruled"], fill)
        else:
            panels.legend(d, plan.box[:2], o["lines"], ink, o["framed"])
    elif plan.kind == "labels":
        items = [(text, _targets(idx, points, True)) for text, idx in o["labels"]]
        sizes = [(ink.width(t) + ink.size * 0.8, ink.size * 1.6) for t, _ in items]
        where = place([it[1][0] for it in items], sizes, bbox, area, gap)
        tip = rng.choice(["dot", "arrow", "none"])
        for (text, targets), box in zip(items, where, strict=True):
            for t in targets:
                _leader(d, box, t, ink, tip)
            if o["framed"]:
                d.rectangle(box, outline=ink.rgb, width=max(1, ink.size // 14), fill=fill)
            d.text(((box[0] + box[2]) / 2, (box[1] + box[3]) / 2), text, font=ink.f(),
                   fill=ink.rgb, anchor="mm")
    elif plan.kind == "parts-box":
        panels.parts_box(canvas, plan.box, thumbs, [len(t["idx"]) for t in types], ink, rng)
    elif plan.kind == "title-block":
        d.rectangle(area, outline=ink.rgb, width=max(2, ink.size // 7))
        panels.title_block(d, plan.box, o["fields"], ink)
