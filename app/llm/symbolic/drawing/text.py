"""Words in a drawing as evidence for part names: a parts list, callout numbers, labels.

Text is found without OCR (small dark glyphs outside the parts, joined into lines), read with
Tesseract (ocr.py), and sorted into parts-list rows (item number, part word, quantity), callouts
(a number alone, usually in a balloon) and labels (a part word alone). A callout or a label names
the part its leader line ends on (drawing/leaders.py).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache

import cv2
import numpy as np

from app.llm.symbolic.drawing import ocr
from app.llm.symbolic.drawing.glyphs import ink_dark, read_text, text_lines
from app.llm.symbolic.drawing.labels import parse_label
from app.llm.symbolic.drawing.leaders import leader_target, strokes
from app.llm.symbolic.drawing.listing import NOT_NAMES, Entry, entries, tokens
from app.llm.symbolic.drawing.partsbox import parts_box
from app.llm.symbolic.drawing.tree import model_tree
from app.llm.symbolic.drawing.vocab import part_words

_QTY = re.compile(r"^(?:[x×]\s?(\d{1,2})|\((\d{1,2})\)|(\d{1,2})\s?[x×])$", re.I)
_ONE = {"l": "1", "i": "1", "o": "0"}


@dataclass
class PartsText:
    """What the drawing's text says: list rows, callouts, labels, all words; per-part names."""

    rows: dict[str, tuple[str, int]] = field(default_factory=dict)  # item -> (name, qty)
    listed: list[tuple[str, int]] = field(default_factory=list)  # parts-list names in order
    entries: list[Entry] = field(default_factory=list)  # the list's lines: name, qty, colour
    names: dict[int, str] = field(default_factory=dict)  # part index -> name from its leader
    words: str = ""
    note: str | None = None
    parts_box: list[tuple[int, int, int, int]] = field(default_factory=list)  # x0, y0, x1, y1


@dataclass
class _Text:
    box: tuple[int, int, int, int]
    text: str
    kind: str = "other"  # row, callout, label, other
    name: str = ""
    number: str = ""  # a callout's or row's item: "1", "2", ... or a letter
    entries: list[Entry] = field(default_factory=list)  # a row's list entries
    sure: bool = True  # a label's word is a known part word (else only its leader says so)


def read_parts_text(rgb: np.ndarray, parts: list[np.ndarray],
                    view: tuple[int, int, int, int] | None = None,
                    finer: Callable[[], np.ndarray] | None = None) -> PartsText:
    """The parts evidence in a drawing's text; `parts` are full-size masks of the found parts,
    `view` a program's 3D viewport (text on either side of it are two panels, not one row),
    `finer` the page at a higher resolution (small letters are read there)."""
    result = PartsText()
    gray = ink_dark(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
    occupied = np.zeros(gray.shape, bool)
    for m in parts:
        occupied |= m
    occupied = cv2.dilate(occupied.astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
    boxes, glyphs = text_lines(gray, occupied)
    if boxes and not ocr.available():
        result.note = ("The drawing has text, but no OCR engine (tesseract) is installed: "
                       "parts are named from shape, place and the task alone.")
        return result
    lines = [ln for ln in read_text(gray, occupied, boxes, glyphs, finer) if ln.text.strip()]
    texts = _classify(_rows(lines, occupied, view))
    result.words = " ".join(t.text for t in texts)
    result.entries = _list_entries(texts)
    box, boxed = parts_box(rgb, gray, lines, parts)
    if box is not None:  # a toy's parts box: thumbnails (not parts) with their counts
        result.parts_box = [box]
        result.entries = _with_box(result.entries, boxed)
    named = [e for e in result.entries if e.name]  # a parts box's counts have no names
    for e in named:
        result.rows[e.item] = (e.name, e.qty)
    # Only a parts list says which names the drawing uses; a lone word may be a title ("TRAY").
    result.listed = [(e.name, e.qty) for e in named]
    if any(t.kind in ("callout", "label") for t in texts):
        told = _name_by_leaders(result, texts, gray, parts)
        if not result.entries:  # no list: the labels say how many and what colour
            result.entries = [Entry(f"l{k}", e.name, e.qty, e.colour)
                              for k, e in enumerate(told, start=1)]
    return result


def _with_box(listed: list[Entry], boxed: list[Entry]) -> list[Entry]:
    """A parts list and a parts box together: the list's names and the box's colours where
    they count the same parts, else the list alone; the box alone where there is no list."""
    if not listed:
        return boxed
    if len(listed) == len(boxed):
        for e, b in zip(listed, boxed, strict=True):
            if e.colour is None:
                e.colour, e.drawn = b.colour, b.drawn
    return listed


def _list_entries(texts: list[_Text]) -> list[Entry]:
    """The entries of the drawing's parts list: its rows top first, else a model tree's."""
    tree, items = model_tree(texts, lambda w: _singular(w) or w)
    for t in items:  # a tree's rows have no leaders: neither labels nor list rows
        t.kind = "tree"
    rows = sorted((t for t in texts if t.kind == "row"), key=lambda t: t.box[1])
    if tree and len(rows) < 2:
        return tree
    rows = sorted(rows + _lost_rows(rows, texts), key=lambda t: t.box[1])
    found = [e for t in rows for e in t.entries]
    numbers = [e.item for e in found]
    counted = [str(k) for k in range(1, len(found) + 1)]
    if all(n.isdigit() or n == "?" for n in numbers) and numbers != counted and \
            all(len(t.entries) == 1 for t in rows) and \
            sum(a == b for a, b in zip(numbers, counted, strict=True)) >= len(found) / 2:
        # A misread or lost item number: a table counts down its rows 1, 2, 3, ...
        for e, k in zip(found, counted, strict=True):
            e.item = k
    return [e for e in found if e.item != "?"]


def _lost_rows(rows: list[_Text], texts: list[_Text]) -> list[_Text]:
    """Rows of a table whose item number OCR dropped or misread ('at SCREEN 1 BLACK'): text
    that starts where the table's rows start, lies within (or just past) the table, and reads
    as an entry once its first cell is taken for an item; their item is '?' till counted."""
    if len(rows) < 2 or any(len(t.entries) != 1 for t in rows):
        return []
    h = float(np.median([t.box[3] - t.box[1] for t in rows]))
    left = float(np.median([t.box[0] for t in rows]))
    pitch = float(np.median(np.diff([t.box[1] for t in rows]))) if len(rows) > 1 else 2 * h
    top, bottom = rows[0].box[1] - 1.5 * pitch, rows[-1].box[1] + 1.5 * pitch
    out = []
    for t in texts:
        if t.kind != "other" or abs(t.box[0] - left) > 1.5 * h or not top <= t.box[1] <= bottom:
            continue
        toks = _merged(_tokens(t.text))
        if len(toks) < 2:
            continue
        found = entries(["0"] + toks[1:], part_words())
        if len(found) == 1 and found[0].name not in NOT_NAMES:
            found[0].item, found[0].name = "?", _singular(found[0].name) or found[0].name
            t.kind, t.entries, t.name = "row", found, found[0].name
            out.append(t)
    return out


def _name_by_leaders(result: PartsText, texts: list[_Text], gray: np.ndarray,
                     parts: list[np.ndarray]) -> list[Entry]:
    """Names per part from callouts and labels whose leader lines end on the part; the
    entries (name, count, colour) of the labels that named one."""
    told: list[Entry] = []
    rows = [t for t in texts if t.kind == "row"]
    heights = [t.box[3] - t.box[1] for t in texts if t.kind in ("callout", "label")]
    seen_strokes = strokes(gray, parts, max(4, int(np.median(heights))))
    boxes_of = [cv2.boundingRect(m.astype(np.uint8)) for m in parts]
    for t in texts:  # a number on a parts-list row's baseline is a cell (QTY), not a balloon
        if t.kind == "callout" and any(abs(_mid(t.box) - _mid(r.box)) < 0.5 * (
                r.box[3] - r.box[1]) for r in rows):
            t.kind = "other"
    seen = [t.number for t in texts if t.kind == "callout"]
    for t in texts:
        if t.kind == "callout" and seen.count(t.number) > 1:
            continue  # two balloons read as one number: at least one is misread
        name = t.name if t.kind == "label" else result.rows.get(t.number, ("", 0))[0]
        if t.kind not in ("callout", "label") or not name:
            continue
        target = leader_target(seen_strokes, t.box)
        if target is None and t.kind == "label" and t.sure:
            target = _beside(t.box, boxes_of, gray.shape[1])
        if target is not None:
            result.names.setdefault(target, name)
            if t.kind == "label":
                told.append(t.entries[0])
    return told


def _mid(box: tuple[int, int, int, int]) -> float:
    """The vertical middle of a box."""
    return (box[1] + box[3]) / 2


def _rows(lines: list[ocr.TextLine], walls: np.ndarray | None = None,
          view: tuple[int, int, int, int] | None = None) -> list[_Text]:
    """Lines on one baseline and near each other (cells of a table row) as one row of text:
    every pair that is, however far the row's other cells (a wide table's first cell joins
    its row through the second, not through the last). Never across `walls` (the parts) or
    across a program's `view` between panels outside it: a model tree and a properties panel
    share baselines, not rows."""
    lines = sorted(lines, key=lambda ln: ln.box[0])
    group = list(range(len(lines)))

    def root(i: int) -> int:
        while group[i] != i:
            group[i] = group[group[i]]
            i = group[i]
        return i

    level = [[j for j, b in enumerate(lines) if j != i and _level(a.box, b.box)]
             for i, a in enumerate(lines)]
    for i, a in enumerate(lines):
        for j in level[i]:
            b = lines[j]
            h = min(a.box[3] - a.box[1], b.box[3] - b.box[1])
            gap = max(b.box[0] - a.box[2], a.box[0] - b.box[2])
            if j > i and (gap < 14 * h or _columns(lines, level, i, j)) and \
                    not _walled(a.box, b.box, walls, view):
                group[root(j)] = root(i)
    rows: dict[int, list[ocr.TextLine]] = {}
    for i, ln in enumerate(lines):
        rows.setdefault(root(i), []).append(ln)
    out = []
    for row in sorted(rows.values(), key=lambda r: min(_mid(ln.box) for ln in r)):
        box = (min(r.box[0] for r in row), min(r.box[1] for r in row),
               max(r.box[2] for r in row), max(r.box[3] for r in row))
        out.append(_Text(box, " ".join(r.text for r in row)))
    return out


def _walled(a: tuple[int, int, int, int], b: tuple[int, int, int, int],
            walls: np.ndarray | None, view: tuple[int, int, int, int] | None) -> bool:
    """Whether a wall stands on the baseline between two text boxes: a part, or the viewport
    between two boxes outside it (where the viewport found holds a panel, its rows join)."""
    x0, x1 = min(a[2], b[2]), max(a[0], b[0])
    y = int(round((_mid(a) + _mid(b)) / 2))
    if x1 <= x0:
        return False
    if view is not None and not (_overlaps(a, view) or _overlaps(b, view)) and \
            view[1] <= y < view[3] and x0 < view[2] and view[0] < x1:
        return True
    return walls is not None and bool(walls[min(max(y, 0), walls.shape[0] - 1), x0:x1].any())


def _overlaps(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    """Whether two boxes share some area."""
    return min(a[2], b[2]) > max(a[0], b[0]) and min(a[3], b[3]) > max(a[1], b[1])


def _level(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    """Whether two text boxes stand on one baseline."""
    h = min(a[3] - a[1], b[3] - b[1])
    return abs(_mid(a) - _mid(b)) < 0.5 * h


def _columns(lines: list[ocr.TextLine], level: list[list[int]], i: int, j: int) -> bool:
    """Whether two lines on one baseline start two columns that another row also starts (a
    table's wide row: a quantity far right of its name is still that row's cell)."""
    h = lines[i].box[3] - lines[i].box[1]

    def below(k: int, m: int) -> bool:  # line m starts where line k starts, in another row
        return abs(lines[m].box[0] - lines[k].box[0]) <= h and not _level(lines[m].box,
                                                                         lines[k].box)
    for c in range(len(lines)):
        if below(i, c) and any(below(j, d) for d in level[c]):
            return True
    return False


def _tokens(text: str) -> list[str]:
    """Lower-case tokens (listing.tokens); a lone l, I or | is the digit one (balloons read
    that way), and an item number glued to its word comes apart ('ikey' -> '1', 'key')."""
    out: list[str] = []
    for t in tokens(text):
        if t in _ONE:
            out.append(_ONE[t])
        elif len(t) > 3 and t[0] in "il" and t[1:] in part_words() and t not in part_words():
            out += ["1", t[1:]]
        else:
            out.append(t)
    return out


@lru_cache(maxsize=4096)
def _singular(word: str) -> str:
    """The vocabulary's part word a token stands for, or '': 'cells' -> 'cell', and one letter
    misread in a word of four letters or more is forgiven ('baitery' -> 'battery', 'luid' ->
    'lid') when it leaves one word to choose."""
    known = part_words()
    if word in known:
        return word
    for cut in (1, 2):
        if word[:-cut] in known and word.endswith("s"):
            return word[:-cut]
    if len(word) >= 4 and word.isalpha():
        close = [k for k in known if abs(len(k) - len(word)) <= 1 and len(k) >= 3
                 and _one_edit(k, word)]
        if len(close) == 1:
            return close[0]
    if len(word) >= 4 and word.isalpha():  # the rest of the word lost in noise: 'scre'
        longer = [k for k in known if k.startswith(word) and len(k) <= len(word) + 3]
        if len(longer) == 1:
            return longer[0]
    if len(word) == 3 and word.isalpha():  # a short word's last letter lost: 'cas'
        longer = [k for k in known if k.startswith(word) and len(k) == 4]
        if len(longer) == 1:
            return longer[0]
    if len(word) >= 4 and word.isalpha():  # an icon or bullet glued in front: 'ocel'
        return _singular(word[1:])
    return ""


def _one_edit(a: str, b: str) -> bool:
    """Whether two words differ by at most one substituted, inserted or dropped letter."""
    if len(a) == len(b):
        return sum(x != y for x, y in zip(a, b, strict=True)) <= 1
    if len(a) > len(b):
        a, b = b, a
    return any(b[:i] + b[i + 1:] == a for i in range(len(b)))


def _merged(tokens: list[str]) -> list[str]:
    """Tokens with a word OCR split in two put back together ('sc reen' -> 'screen')."""
    out: list[str] = []
    for tok in tokens:
        if out and tok.isalpha() and out[-1].isalpha() and not _singular(out[-1]) \
                and not _singular(tok) and _singular(out[-1] + tok):
            out[-1] = out[-1] + tok
        else:
            out.append(tok)
    return out


def _classify(texts: list[_Text]) -> list[_Text]:
    """Decide per row of text whether it is a parts-list row (or legend), a callout, a label
    or other. A row whose part word the vocabulary does not know counts once the drawing has
    two such rows (a list), so that a stray "3 screws" in a note is not a parts list."""
    known = part_words()
    for t in texts:
        tokens = _merged(_tokens(t.text))
        if not tokens or _field(t.text):
            continue
        found = entries(tokens, known)
        for e in found:
            e.name = _singular(e.name) or e.name
        names = [w for w in (_singular(tok) for tok in tokens) if w]
        others = [tok for tok in tokens if not _singular(tok) and not tok.isdigit()
                  and not _QTY.match(tok)]
        label = parse_label(tokens, known, _singular)
        if found:
            t.kind, t.entries, t.name, t.number = "row", found, found[0].name, found[0].item
        elif names and len(others) == 0 and len(names) == 1 and names[0] not in NOT_NAMES:
            t.kind, t.name = "label", names[0]
            t.entries = [label] if label else [Entry("", names[0])]
        elif label and (len([w for w in tokens if w.isalpha() and len(w) > 2]) == 1
                        or label.qty > 1 or label.colour):
            # Any word may be a label's ('chassis'), once a leader ties it to a part; two
            # words without a count or colour are more likely a title ('Exploded Battery').
            t.kind, t.name, t.entries, t.sure = "label", label.name, [label], label.name in known
        elif len(tokens) == 1 and tokens[0].strip("()").isdigit() and \
                int(tokens[0].strip("()")) < 100:
            t.kind, t.number = "callout", str(int(tokens[0].strip("()")))
        elif re.fullmatch(r"\s*\(?[A-HJK]\)?\s*", t.text):
            t.kind, t.number = "callout", t.text.strip(" ()").lower()
    rows = [t for t in texts if t.kind == "row"]
    if len(rows) < 2:
        for t in rows:
            if not any(e.name in known for e in t.entries):
                t.kind, t.entries = "other", []
    return texts


_FIELD = re.compile(r"\s*([A-Za-z][A-Za-z ]{1,24}):\s*\S")


def _field(text: str) -> bool:
    """Whether a row is a property and its value ('Mass: 0.25 kg', 'Name: Cover_01'), as
    a program's properties panel shows them: the field's word is not a part."""
    m = _FIELD.match(text)
    return bool(m) and len(m.group(1).strip()) > 1 and \
        not any(_singular(w) for w in m.group(1).lower().split())


def _beside(box: tuple[int, int, int, int], parts: list[tuple[int, int, int, int]],
            width: int) -> int | None:
    """The part level with a label (its rows hold the label's middle), nearest sideways: where
    a label's leader could not be traced, it names the part it stands beside."""
    cy = (box[1] + box[3]) / 2
    best, best_d = None, 0.5 * width
    for i, (x, y, w, h) in enumerate(parts):
        if y <= cy <= y + h:
            d = max(x - box[2], box[0] - (x + w), 0)
            if d < best_d:
                best, best_d = i, d
    return best
