"""Names from a product's usual build when a drawing has no words: the parts of a kind of
product come off in much the same order (a toolbox's handle, lid and tray; a fan's grille, fan
and motor), and no two different parts of one product share a name.

The shape rules (naming.role_of) guess a word per part from its look alone, and different parts
can get the same guess (a handle, a lid and a tray all "tray"). The family's `stack` in
vocabulary.yaml lists its parts top first, the base left out; a word ending in "+" is one that
comes as several copies. The groups of copies, top first, are matched to the stack in order
(dynamic programming over both sequences): each group takes a different word, the words keep
the stack's order, and the match agrees with the shape guesses and with which groups are copies
as far as it can.
"""

from __future__ import annotations

AGREE = 2.0  # a word that is the shape rules' own guess
COPIES_FIT = 1.0  # copies on a word that comes in copies, a single part on one that does not
COPIES_MISFIT = -1.0  # copies on a word for one part (one part on a copies word costs nothing:
# its other copies may be hidden)
UPSIDE_DOWN = 2 * AGREE  # how much better the reversed match must be to be taken


def stack_words(guesses: list[str], counts: list[int], stack: tuple[str, ...]) -> list[str] | None:
    """One word per group (top first), from the stack in its order or, where the shape guesses
    and the copies agree with it far better, the other way up (a stool drawn legs up); None
    when there are more groups than words."""
    if not guesses or len(guesses) > len(stack):
        return None
    ahead, score = _match(guesses, counts, stack)
    back, back_score = _match(guesses[::-1], counts[::-1], stack)
    # The guesses are weak evidence (a fan's grille guessed its motor): it takes more than two
    # agreements' worth to turn the product's order round.
    return back[::-1] if back_score > score + UPSIDE_DOWN else ahead


def _match(guesses: list[str], counts: list[int], stack: tuple[str, ...]
           ) -> tuple[list[str], float]:
    """The best match of the groups to the stack in its order, and its score."""
    words = [w.rstrip("+") for w in stack]
    many = [w.endswith("+") for w in stack]
    n, m = len(guesses), len(words)
    neg = float("-inf")
    # best[i][j]: the best score of the first i groups matched within the first j words.
    best = [[neg] * (m + 1) for _ in range(n + 1)]
    took = [[False] * (m + 1) for _ in range(n + 1)]
    best[0] = [0.0] * (m + 1)
    for i in range(1, n + 1):
        for j in range(i, m + 1):
            skip = best[i][j - 1]
            agree = AGREE if guesses[i - 1] == words[j - 1] else 0.0
            take = best[i - 1][j - 1] + agree + _copies_fit(counts[i - 1], many[j - 1])
            best[i][j], took[i][j] = (take, True) if take >= skip else (skip, False)
    out, i, j = [], n, m
    while i > 0:
        if took[i][j]:
            out.append(words[j - 1])
            i -= 1
        j -= 1
    return out[::-1], best[n][m]


def _copies_fit(count: int, many: bool) -> float:
    """How well a group of `count` parts suits a word that does (`many`) or does not come in
    copies."""
    if (count > 1) == many:
        return COPIES_FIT
    return COPIES_MISFIT if count > 1 else 0.0
