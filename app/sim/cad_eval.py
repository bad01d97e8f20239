"""The paper's CAD-decoding rubric: how well a plan's components match a drawing's ground truth.

Per image: +2 for each true component named right with the right colour, +1 named right with a
wrong colour, -0.5 per hallucinated component, -0.25 per missing one; the sum is divided by the
maximum, 2 x the number of true components. Scores can go below 0 when a plan hallucinates a lot;
they are not clamped so that such plans stay distinguishable.
"""

from __future__ import annotations

import re
from collections import Counter

from app.vision.colors import COLOR_RGB, SYNONYMS, canonical

_COLOUR_WORDS = set(COLOR_RGB) | {w for s in SYNONYMS for w in s.split()}
_FILLER = {"the", "a", "an", "of"}


def normalise_name(name: str) -> str:
    """A component name reduced for matching: 'The Blue Lid 2' -> 'lid', 'cells' -> 'cell'."""
    words = [w for w in re.findall(r"[a-z]+", name.lower())
             if w not in _COLOUR_WORDS and w not in _FILLER]
    if words and len(words[-1]) > 3 and words[-1].endswith("s") and not words[-1].endswith("ss"):
        words[-1] = words[-1][:-1]
    return " ".join(words)


def rubric_score(plan_components: list[str], plan_colors: list[str], truth: dict) -> float:
    """Rubric score of one decoded plan against `cad_ground_truth` output, normalised to <= 1."""
    true_pairs = [(normalise_name(n), canonical(c))
                  for n, c in zip(truth["components"], truth["colors"], strict=True)]
    if not true_pairs:
        raise ValueError("ground truth lists no components")
    # A missing colour counts as a wrong one; extra colours are ignored.
    colours = (list(plan_colors) + [""] * len(plan_components))[:len(plan_components)]
    plan_pairs = [(normalise_name(n), canonical(c))
                  for n, c in zip(plan_components, colours, strict=True)]

    # Exact matches first, so a wrong-colour match never steals a part another answer got right.
    exact = Counter(true_pairs) & Counter(plan_pairs)
    left_true = Counter(true_pairs) - exact
    left_plan = Counter(plan_pairs) - exact
    by_name = Counter(n for n, _ in left_true.elements()) & Counter(n for n, _ in
                                                                   left_plan.elements())
    matched_exact, matched_name = sum(exact.values()), sum(by_name.values())
    hallucinated = len(plan_pairs) - matched_exact - matched_name
    missing = len(true_pairs) - matched_exact - matched_name
    points = 2.0 * matched_exact + 1.0 * matched_name - 0.5 * hallucinated - 0.25 * missing
    return points / (2.0 * len(true_pairs))

