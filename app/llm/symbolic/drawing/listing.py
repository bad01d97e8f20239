"""Parts lists in a drawing's words: table rows ("2  CELL  4  GREEN"), legends on one line
("1 Lid  2 Cell (8 off)") and counts ("4x"), read into entries of item number, part word,
quantity and colour; then the figure's parts are reconciled with them, so that what the list
says (names, counts, colours) wins where the figure is ambiguous (touching copies drawn as one,
line art without fills).

Any word may name a part, not only the vocabulary's: a stranger's list says "bracket" or
"housing". The part word of a name is its last noun ("battery cell" is a cell), preferring a
word the vocabulary knows.
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass

from app.vision.colors import COLOR_RGB, SYNONYMS, canonical

COLOUR_WORDS = set(COLOR_RGB) | set(SYNONYMS) | {"grey", "colour", "color"}
# Column heads and filler of parts lists, never part names.
NOT_NAMES = {"item", "items", "part", "parts", "name", "qty", "quantity", "no", "nr", "pcs",
              "pc", "off", "description", "desc", "ref", "pos", "the", "of", "and", "list",
              "colour", "color", "material", "x", "key", "legend", "assembly", "see", "view",
              "detail", "fig", "figure", "step", "mm", "cm", "kg", "with", "for", "to", "in",
              "disassembly", "instructions", "instruction", "procedure", "steps"}
# Words an instruction step starts with ("2. Pull out the cells"): a step names a part, but
# it is no line of a parts list.
STEP_VERBS = {"lift", "pull", "remove", "take", "unscrew", "undo", "disconnect", "slide",
              "open", "push", "loosen", "detach", "release", "unclip", "unplug", "separate",
              "withdraw", "extract", "turn", "rotate", "press", "insert", "install", "fit",
              "place", "put", "attach", "mount", "replace", "disassemble", "dismantle"}
_COUNT = re.compile(r"^(?:[x×](\d{1,2})|(\d{1,2})[x×]|\((\d{1,2})\))$", re.I)


@dataclass
class Entry:
    """One part line of a parts list or legend."""

    item: str  # "1", "2", ... or a letter callout "a", "b", ...
    name: str = ""
    qty: int = 1
    colour: str | None = None
    drawn: bool = False  # the colour was seen in a thumbnail, not read: the figure's wins


def tokens(text: str) -> list[str]:
    """Lower-case words, numbers and counts ('4x', 'x4', '(4)') of a text line; a capital letter
    standing alone is a letter callout and comes back as '#a'."""
    raw = re.findall(r"\(\d{1,2}\)|[x×]\d{1,2}\b|\d{1,2}[x×]|[A-Za-z]+|\d+", text)
    if len(raw) > 1 and raw[0] in ("Cc", "c", "CC") and raw[1][:1].isalpha():
        raw[0] = "C"  # a key's lone C, whose capital and small shapes OCR both reads
    return [f"#{t.lower()}" if len(t) == 1 and t in "ABCDEFGHJK" else t.lower() for t in raw]


def _item(tok: str) -> bool:
    """Whether a token can number a list entry: a number under 100 or a letter callout."""
    return (tok.isdigit() and int(tok) < 100) or tok.startswith("#")


def count_of(tok: str) -> int | None:
    """The number in a count token ('4x', 'x4', '(4)'), or None."""
    m = _COUNT.match(tok)
    return int(next(g for g in m.groups() if g)) if m else None


def name_word(words: list[str], known: frozenset[str]) -> str:
    """The part word of a name: its last known part word, else its last word, singular."""
    singular = [_singular(w) for w in words]
    for w in reversed(singular):
        if w in known:
            return w
    return singular[-1] if singular else ""


def _singular(word: str) -> str:
    """'cells' -> 'cell', 'batteries' -> 'battery'; 'glass' stays."""
    if word.endswith("ies") and len(word) > 4:
        return word[:-3] + "y"
    if word.endswith("s") and not word.endswith(("ss", "is", "us")) and len(word) > 3:
        return word[:-1]
    return word


def entries(toks: list[str], known: frozenset[str]) -> list[Entry]:
    """The list entries in one line's tokens (see tokens()): an item number, then name words,
    then an optional quantity ('4', 'x4', '(4)', '4 off') and colour; several entries may share
    a line."""
    out: list[Entry] = []
    words: list[str] = []
    current: Entry | None = None
    named = False  # the name is complete once a quantity follows it

    def close() -> None:
        if current is not None and words:
            current.name = name_word(words, known)
            if current.name:
                out.append(current)

    for i, tok in enumerate(toks):
        nxt = toks[i + 1] if i + 1 < len(toks) else ""
        is_name = nxt.isalpha() and nxt not in COLOUR_WORDS and nxt not in NOT_NAMES
        # An entry starts the line or follows another (a legend); a letter mid-line ("SCALE
        # 1:1 D SHEET") is not an item.
        if _item(tok) and is_name and (current is None and i == 0 or words):
            close()
            current, words, named = Entry(tok.lstrip("#")), [], False
            if nxt in STEP_VERBS:  # an instruction step, not a list line
                current = None
        elif current is None:
            continue
        elif (n := count_of(tok)) is not None or (tok.isdigit() and words):
            current.qty, named = (n if n is not None else int(tok)), True
        elif tok in COLOUR_WORDS:
            if canonical(tok) in COLOR_RGB:
                current.colour = canonical(tok)
        elif tok.isalpha() and tok not in NOT_NAMES and len(tok) >= 3 and not named \
                and current.colour is None:
            words.append(tok)
    close()
    return [e for e in out if 1 <= e.qty <= 24]


def follow_list(parts: list[tuple[str, str]], listed: list[Entry], base_last: bool = False,
                guessed: frozenset[int] = frozenset()) -> list[tuple[str, str]]:
    """The figure's (name, colour) parts, top first, reconciled with the list's entries.

    A part takes its entry by name, else by colour, else (in order) one no part took. A
    complete list (items 1..N, none missing) is the plan: each entry as many times as its
    quantity, in the figure's order, coloured as the list says or as its part is drawn; parts
    no entry accounts for were faces, shadows or fragments. An incomplete list (a row not
    read) only adds to the figure: copies the figure merged, entries it does not show; it
    never deletes a part the figure shows. With `base_last`, the base stays last. `guessed`
    holds the parts whose names are the shape's guess rather than the drawing's words: a list's
    count outweighs such a name."""
    complete = complete_list(listed)
    listed = _one_per_name(listed)
    if not listed:
        return parts
    matched = _match(parts, listed, guessed)
    if complete:
        return _from_list(parts, matched, listed, base_last)
    out = [(e.name if e and e.name else n, e.colour if e and e.colour and not e.drawn else c, e)
           for (n, c), e in zip(parts, matched, strict=True)]
    for k, entry in enumerate(listed):
        mine = [i for i, (_, _, e) in enumerate(out) if e is entry]
        missing = _quantity(entry.qty, len(mine)) - len(mine)
        if missing <= 0 or not (entry.name or mine):
            continue  # a nameless entry (a parts box's count) copies a part it matched
        if not entry.name:
            lent = Counter(out[i][0] for i in mine).most_common(1)[0][0]
            entry = Entry(entry.item, lent, entry.qty, entry.colour, entry.drawn)
        if mine:
            at, colour = mine[-1] + (0 if base_last and mine[-1] == len(out) - 1 else 1), \
                out[mine[-1]][1]
        else:  # where the list puts it: before the next listed entry the figure shows
            later = [i for i, (_, _, e) in enumerate(out) if e in listed[k + 1:]]
            at = later[0] if later else len(out) - (1 if base_last else 0)
            colour = entry.colour or "gray"
        out[at:at] = [(entry.name, colour, entry)] * missing
    return [(n, c) for n, c, _ in out]


def _match(parts: list[tuple[str, str]], listed: list[Entry],
           guessed: frozenset[int] = frozenset()) -> list[Entry | None]:
    """The entry each figure part stands for, or None: by count (copies whose names are
    guesses), by name (and colour, when entries share a name), else by colour, else the next
    entry no part took, top first."""
    counted = _by_count(parts, listed, guessed)
    taken = set(map(id, counted.values()))
    matched: list[Entry | None] = []
    for i, (name, colour) in enumerate(parts):
        if i in counted:
            matched.append(counted[i])
            continue
        same = [e for e in listed if e.name == name and id(e) not in taken]
        entry = next((e for e in same if e.colour in (None, colour)), same[0] if same else None)
        if entry is None:  # by colour, as many parts as the entry counts
            entry = next((e for e in listed if e.colour == colour
                          and sum(m is e for m in matched) < max(1, e.qty)), None)
        matched.append(entry)
    for entry in listed:  # more parts by one name than the entry has: the odd ones go free
        mine = [i for i, e in enumerate(matched) if e is entry]
        if len(mine) > entry.qty:
            count = Counter(parts[i][1] for i in mine)
            odd = sorted(mine, key=lambda i: (count[parts[i][1]], -i))[:len(mine) - entry.qty]
            for i in odd:
                matched[i] = None
    free = iter([e for e in listed if e not in matched])
    return [e if e is not None else next(free, None) for e in matched]


def _by_count(parts: list[tuple[str, str]], listed: list[Entry],
              guessed: frozenset[int]) -> dict[int, Entry]:
    """Copies bound to their entry by count: when the figure shows exactly k parts of one
    colour, all named by guess, and one entry alone lists k of a part, they are that entry
    (four yellow cylinders and "Cell x4"), whatever their shape suggested."""
    shown = Counter(c for _, c in parts)
    bound: dict[int, Entry] = {}
    for entry in listed:
        if entry.qty < 2 or sum(e.qty == entry.qty for e in listed) > 1:
            continue
        fits = [c for c, n in shown.items() if n == entry.qty and entry.colour in (None, c)
                and all(i in guessed for i, (_, pc) in enumerate(parts) if pc == c)]
        if len(fits) == 1:
            bound.update({i: entry for i, (_, c) in enumerate(parts) if c == fits[0]})
    return bound


def _from_list(parts: list[tuple[str, str]], matched: list[Entry | None],
               listed: list[Entry], base_last: bool) -> list[tuple[str, str]]:
    """A complete list as the plan, its entries in the figure's order (unshown ones where
    the list puts them), each entry's quantity of copies."""
    where: dict[int, float] = {}
    for k, entry in enumerate(listed):
        mine = [i for i, e in enumerate(matched) if e is entry]
        where[k] = float(mine[0]) if mine else (where[k - 1] + 0.5 if k else -0.5)
    if base_last and matched and matched[-1] is not None:
        where[listed.index(matched[-1])] = float("inf")
    out: list[tuple[str, str]] = []
    for k in sorted(where, key=where.get):
        entry = listed[k]
        mine = [parts[i][1] for i, e in enumerate(matched) if e is entry]
        lent = Counter(parts[i][0] for i, e in enumerate(matched) if e is entry and parts[i][0])
        name = entry.name or (lent.most_common(1)[0][0] if lent else "")
        if not name:
            continue  # a nameless entry no part matched: nothing to call it
        qty = _quantity(entry.qty, len(mine))
        if (entry.colour and not (entry.drawn and mine)) or not mine:
            colours = [entry.colour or "gray"] * qty
        else:  # as drawn (copies in several colours), the rest in the commonest colour
            colours = (mine + [Counter(mine).most_common(1)[0][0]] * qty)[:qty]
        out += [(name, c) for c in colours]
    return out


def complete_list(listed: list[Entry]) -> bool:
    """Whether a list's item numbers run 1..N (or letters a..) with none missing: a complete
    parts list is the plan, even without a figure."""
    items = sorted({e.item for e in listed})
    if len(items) < 2:
        return False
    if all(i.isdigit() for i in items):
        return sorted(int(i) for i in items) == list(range(1, len(items) + 1))
    return "".join(items) == "abcdefghjk"[:len(items)]


def _one_per_name(listed: list[Entry]) -> list[Entry]:
    """Entries that share a part word and colour as one (balloons 2 and 3 both "BLOCK"),
    quantities summed, in the order of their first line. Counts that run 1, 2, 3 down rows of
    one name are a model tree's instance numbers ("Cell (1)", "Cell (2)"): one each."""
    merged: dict[tuple[str, str | None], Entry] = {}
    counts: dict[tuple[str, str | None], list[int]] = {}
    for e in listed:
        key = (e.name, e.colour)
        counts.setdefault(key, []).append(e.qty)
        if key in merged:
            merged[key].qty += e.qty
        else:
            merged[key] = Entry(e.item, e.name, e.qty, e.colour, e.drawn)
    for key, qtys in counts.items():
        if len(qtys) >= 2 and qtys == list(range(1, len(qtys) + 1)):
            merged[key].qty = len(qtys)
    return list(merged.values())


def _quantity(qty: int, shown: int) -> int:
    """A list's quantity, with a table rule read as a leading one undone ('|3' read as 13)
    when the figure shows no more than the shorter reading."""
    if qty >= 11 and abs(qty - 10 - shown) < abs(qty - shown):
        return qty - 10
    return qty

