"""Retrieved reference text and the rules in it that bind the plan.

The library's documents are untrusted reference text for neural modules, but a plain
prohibition in them ("Do not touch the green circuit board") is a rule: a step whose part it
names is skipped, with the rule cited, whichever implementation planned the step.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

from app.pipeline.schemas import Entity
from app.vision.colors import COLOR_RGB


@dataclass
class Reference:
    """A retrieved chunk of a knowledge document."""

    chunk_id: int
    doc_id: int
    title: str
    text: str
    score: float


Retriever = Callable[[str, int], list[Reference]]


@dataclass
class Rule:
    """A prohibition found in a reference, and where it came from."""

    sentence: str
    obj: str  # the words naming what must not be handled
    reference: Reference

    def cite(self) -> str:
        """The rule as a step's reason text."""
        return (f'rule "{self.sentence}" from "{self.reference.title}" '
                f"(knowledge chunk {self.reference.chunk_id})")


_VERBS = (r"(?:touch|touched|remove|removed|lift|lifted|move|moved|pick|picked|take|taken|grip|"
          r"gripped|handle|handled|disassemble|disassembled)")
# "Do not touch the green board", "Never remove the black base", "Robots must not lift ..."
_ACTIVE = re.compile(rf"\b(?:do not|don't|never|must not|must never|should not|shall not|may not|"
                     rf"cannot|can't)\s+{_VERBS}(?:\s+(?:up|off|out))?\s+(?P<obj>[^.;:!\n]+)",
                     re.IGNORECASE)
# "The green circuit board must not be touched", "... is not to be removed"
_PASSIVE = re.compile(rf"(?P<obj>[^.;:!\n]+?)\s+(?:must|should|shall|may|is|are)\s+(?:not|never)"
                      rf"\s+(?:to\s+)?be\s+{_VERBS}\b", re.IGNORECASE)
_SENTENCE = re.compile(r"[^.!?\n]+[.!?]?")
_STOP = {"the", "a", "an", "any", "of", "by", "robot", "robots", "it", "this", "that", "or",
         "and", "with", "at", "all"}


def _words(text: str) -> set[str]:
    return {w.rstrip("s") for w in re.findall(r"[a-z]+", text.lower())} - _STOP


def rules_in(references: list[Reference]) -> list[Rule]:
    """Every prohibition sentence in the references."""
    rules = []
    for ref in references:
        for sentence in _SENTENCE.findall(ref.text):
            for pattern in (_ACTIVE, _PASSIVE):
                found = pattern.search(sentence)
                if found:
                    rules.append(Rule(sentence.strip(), found.group("obj").strip(), ref))
                    break
    return rules


def forbidding_rule(references: list[Reference], entity: Entity) -> Rule | None:
    """The first rule whose object names this part (and its colour, if the rule gives one)."""
    name = {entity.name.lower().rstrip("s"), (entity.type or "").lower().rstrip("s")} - {""}
    for rule in rules_in(references):
        words = _words(rule.obj)
        colors = words & COLOR_RGB.keys()
        if name & words and (not colors or (entity.color or "").lower() in colors):
            return rule
    return None


def as_prompt_text(references: list[Reference]) -> str:
    """References formatted for a prompt, each marked with its id and score."""
    return "\n".join(f"[chunk {r.chunk_id} | {r.title} | score {r.score:.2f}] {r.text}"
                     for r in references)
