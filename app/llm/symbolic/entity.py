"""Symbolic entity extraction (module 4): a rule parser from a step to {name, color, type, action}.

The object is the noun phrase after the step's verb: articles, ordinals, numbers, colour words
and adjectives are skipped and the phrase ends at the first preposition; its last word is the
head noun. "Lift the green battery cell off the case" -> name "cell", colour "green".
"""

from __future__ import annotations

import re

from app.errors import BadInput
from app.vision.colors import HSV_RANGES, SYNONYMS, canonical

VERBS = {
    "remove", "lift", "take", "unscrew", "pull", "pick", "grab", "detach", "extract", "disconnect",
    "unplug", "unbolt", "unclip", "unfasten", "release", "separate", "move", "drag", "push",
    "slide", "open", "raise", "place", "put", "transfer", "dismantle", "disassemble", "loosen",
    "get", "retrieve", "carry", "relocate", "lift-off", "peel", "pry",
}
# Words right after a verb that belong to it ("take out", "lift off"), not to the object.
PARTICLES = {"out", "off", "up", "away", "down", "apart", "free", "loose", "over"}
PREPOSITIONS = {
    "off", "from", "of", "on", "onto", "in", "into", "out", "to", "with", "at", "by", "under",
    "over", "above", "below", "inside", "within", "and", "then", "using", "toward", "towards",
    "beside", "next", "near", "so", "that", "which", "while", "before", "after", "for", "or",
    "via", "through", "behind", "underneath", "beneath", "between", "atop",
}
SKIP = {
    "the", "a", "an", "this", "that", "these", "those", "its", "their", "each", "every", "all",
    "both", "any", "one", "two", "three", "four", "five", "first", "second", "third", "fourth",
    "fifth", "last", "next", "remaining", "other", "another", "carefully", "gently", "slowly",
    "then", "now", "please", "dark", "light", "bright", "pale", "colored", "coloured",
}
PRONOUNS = {"it", "them", "this", "that", "they", "him", "her", "one", "everything", "something"}
TYPES = {
    "lid": "lid", "cover": "lid", "cap": "lid", "top": "lid", "hood": "lid",
    "cell": "cell", "battery": "cell", "module": "cell",
    "case": "case", "housing": "case", "casing": "case", "enclosure": "case", "base": "case",
    "shell": "case", "tray": "case",
    "board": "board", "pcb": "board", "circuit": "board",
    "bolt": "fastener", "screw": "fastener", "nut": "fastener", "fastener": "fastener",
    "rivet": "fastener", "clip": "fastener", "washer": "fastener",
}
_COLOR_WORDS = set(HSV_RANGES) | {k for k in SYNONYMS if " " not in k}
_MULTI_COLORS = {k for k in SYNONYMS if " " in k}
_TOKEN = re.compile(r"[a-z0-9]+(?:['-][a-z0-9]+)*")
_ORDINAL = re.compile(r"^\d+(st|nd|rd|th)?$|^#\d+$")
_NO_PLURAL = ("ss", "us", "is", "ous")


def singular(word: str) -> str:
    """A crude singular for part nouns (cells -> cell, batteries -> battery, boxes -> box)."""
    if word.endswith("ies") and len(word) > 4:
        return word[:-3] + "y"
    if word.endswith(("xes", "ches", "shes", "sses")):
        return word[:-2]
    if word.endswith("s") and not word.endswith(_NO_PLURAL) and len(word) > 3:
        return word[:-1]
    return word


def shape_type(name: str) -> str:
    """The shape class of a part name (cover -> lid, battery -> cell, screw -> fastener)."""
    return TYPES.get(name, name)


def _tokens(text: str) -> list[str]:
    text = text.lower().replace("’", "'")
    text = re.sub(r"^\s*(step\s*)?\d+\s*[:.)-]\s*", "", text)  # "Step 2:" / "2." prefixes
    text = re.sub(r"'s\b", "", text)
    return _TOKEN.findall(text)


def _color_in(words: list[str]) -> str | None:
    for a, b in zip(words, words[1:], strict=False):
        if f"{a} {b}" in _MULTI_COLORS:
            return canonical(f"{a} {b}")
    for w in words:
        if w in _COLOR_WORDS:
            return canonical(w)
    return None


def _verb_index(tokens: list[str]) -> int | None:
    for i, t in enumerate(tokens):
        if t in VERBS:
            return i
    # An unknown imperative verb: "Unhook the lid" starts with a word followed by an article.
    if len(tokens) > 2 and tokens[1] in {"the", "a", "an"} and tokens[0] not in _COLOR_WORDS:
        return 0
    return None


def extract_entity(step: str) -> dict:
    """Parse one disassembly step into {name, color, type, action}; BadInput if no object noun."""
    if not isinstance(step, str) or not step.strip():
        raise BadInput("empty step: nothing to extract an object from")
    tokens = _tokens(step)
    vi = _verb_index(tokens)
    action = tokens[vi] if vi is not None else None
    start = 0 if vi is None else vi + 1
    # The phrase ends at a preposition or particle ("pull the case away"), but only once it
    # holds a noun: "take out the cell" and "remove the loose bolt" keep going.
    phrase: list[str] = []
    nouns: list[str] = []
    for t in tokens[start:]:
        if t in PREPOSITIONS or t in PARTICLES:
            if nouns:
                break
            continue
        phrase.append(t)
        if t not in SKIP and t not in _COLOR_WORDS and not _ORDINAL.match(t):
            nouns.append(t)
    if not nouns or nouns[-1] in PRONOUNS:
        raise BadInput(f"no object noun found in step {step!r}")
    name = singular(nouns[-1])
    # Colour of the object itself; "(blue)" after the noun counts, the colour of a support does not.
    color = _color_in(phrase)
    if color is None:
        inside = re.findall(r"\(([^)]*)\)", step.lower())
        color = _color_in([w for s in inside for w in _TOKEN.findall(s)])
    return {"name": name, "color": color, "type": shape_type(name), "action": action}
