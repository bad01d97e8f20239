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
from dataclasses import dataclass

from app.vision.colors import COLOR_RGB, SYNONYMS, canonical

_COLOURS = set(COLOR_RGB) | set(SYNONYMS) | {"grey", "colour", "color"}
# Column heads and filler of parts lists, never part names.
_NOT_NAMES = {"item", "items", "part", "parts", "name", "qty", "quantity", "no", "nr", "pcs",
              "pc", "off", "description", "desc", "ref", "pos", "the", "of", "and", "list",
              "colour", "color", "material", "x", "key", "legend", "assembly", "see", "view",
              "detail", "fig", "figure", "step", "mm", "cm", "kg", "with", "for", "to", "in"}
_COUNT = re.compile(r"^(?:[x×](\d{1,2})|(\d{1,2})[x×]|\((\d{1,2})\))$", re.I)


@dataclass
class Entry:
    """One part line of a parts list or legend."""

    item: str  # "1", "2", ... or a letter callout "a", "b", ...
    name: str = ""
    qty: int = 1
    colour: str | None = None


def tokens(text: str) -> list[str]:
    """Lower-case words, numbers and counts ('4x', 'x4', '(4)') of a text line; a capital letter
    standing alone is a letter callout and comes back as '#a'."""
    raw = re.findall(r"\(\d{1,2}\)|[x×]\d{1,2}\b|\d{1,2}[x×]|[A-Za-z]+|\d+", text)
    return [f"#{t.lower()}" if len(t) == 1 and t in "ABCDEFGHJK" else t.lower() for t in raw]


def _item(tok: str) -> bool:
    """Whether a token can number a list entry: a number under 100 or a letter callout."""
    return (tok.isdigit() and int(tok) < 100) or tok.startswith("#")


def _count(tok: str) -> int | None:
    """The number in a count token ('4x', 'x4', '(4)'), or None."""
    m = _COUNT.match(tok)
    return int(next(g for g in m.groups() if g)) if m else None


def _name_word(words: list[str], known: frozenset[str]) -> str:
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
    if word.endswith("s") and not word.endswith("ss") and len(word) > 3:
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
            current.name = _name_word(words, known)
            if current.name:
                out.append(current)

    for i, tok in enumerate(toks):
        nxt = toks[i + 1] if i + 1 < len(toks) else ""
        is_name = nxt.isalpha() and nxt not in _COLOURS and nxt not in _NOT_NAMES
        if _item(tok) and is_name and (current is None or words):
            close()
            current, words, named = Entry(tok.lstrip("#")), [], False
        elif current is None:
            continue
        elif (n := _count(tok)) is not None or (tok.isdigit() and words):
            current.qty, named = (n if n is not None else int(tok)), True
        elif tok in _COLOURS:
            if canonical(tok) in COLOR_RGB:
                current.colour = canonical(tok)
        elif tok.isalpha() and tok not in _NOT_NAMES and len(tok) >= 3 and not named \
                and current.colour is None:
            words.append(tok)
    close()
    return [e for e in out if 1 <= e.qty <= 24]
