"""A label's words: the part's name, and the count and colour a label may add ("GEAR - ORANGE
x2", "2x Cell (green)", "Lid (blue)", "CELL (4 off)"). Labels carry no item number; a label
with a number that is no count ("3 Lid", "M4 x 20") is a list row or a note, not a label."""

from __future__ import annotations

from collections.abc import Callable

from app.llm.symbolic.drawing.listing import COLOUR_WORDS, NOT_NAMES, Entry, count_of, name_word
from app.vision.colors import COLOR_RGB, canonical

_PER = {"off", "pcs", "pc", "stk", "x", "×"}  # words around a count: '4 off', 'x 4'


def parse_label(toks: list[str], known: frozenset[str],
                fix: Callable[[str], str]) -> Entry | None:
    """The entry a label's tokens (listing.tokens) describe, or None for text that is not a
    label: one or two name words, at most one count and one colour, one stray mark at most."""
    words: list[str] = []
    qty: int | None = None
    colour: str | None = None
    stray = 0
    for i, tok in enumerate(toks):
        before = toks[i - 1] if i else ""
        after = toks[i + 1] if i + 1 < len(toks) else ""
        n = count_of(tok)
        if n is None and tok.isdigit() and (after in _PER or before in ("x", "×")):
            n = int(tok)
        if n is not None:
            if qty is not None:
                return None
            qty = n
        elif tok.isdigit() or tok.startswith("#"):
            return None  # an item number, a letter callout or a dimension: not a label
        elif tok in _PER:
            continue
        elif tok in COLOUR_WORDS:
            if canonical(tok) in COLOR_RGB:
                colour = canonical(tok)
        elif tok.isalpha() and len(tok) >= 3 and tok not in NOT_NAMES:
            words.append(fix(tok) or tok)
        else:
            stray += 1
    if not words or len(words) > 2 or stray > 1 or not 1 <= (qty or 1) <= 24:
        return None
    return Entry("", name_word(words, known), qty or 1, colour)
