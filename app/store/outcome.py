"""How a job's stored rows read to a person: its outcome, step labels, and task warnings.

Pure functions over rows (no SQL), shared by the store's writers, the API and the 3D view so
that every place tells the same story.
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Iterable, Sequence
from typing import Any, Protocol

# Steps still in one of these states when the job ended (cancelled, failed) never ran: they
# read as not_run.
UNFINISHED = ("pending", "waiting", "stopped")
# Steps a worker had begun: cancelled with their job (not failed, not "not run").
UNDER_WAY = ("running", "stopped", "waiting")
NOT_RUN = "not_run"
ENDED_SHORT = ("failed", "cancelled")
# Step outcomes that make a finished job partial: something the plan asked for was not done.
SHORTFALLS = ("skipped", "failed", "cancelled", NOT_RUN)


class StepLike(Protocol):
    index: int
    text: str
    status: str
    entity: dict | None
    reason: str | None
    error: str | None


# "Remove the green cell" names "green cell": the step's part before the entity module ran.
_VERB = re.compile(r"^\s*(remove|take (off|out)|lift( off)?|unscrew|detach|pick( up)?)\s+(the\s+)?",
                   re.IGNORECASE)


def shown_status(job_status: str, step_status: str) -> str:
    """A step's status as it should read: not_run for one an ended job never got to."""
    return NOT_RUN if job_status in ENDED_SHORT and step_status in UNFINISHED else step_status


def part_name(step: StepLike) -> str:
    """What a person calls the step's part: 'green cell', else what the step's text names."""
    entity = step.entity or {}
    name = (entity.get("name") or "").strip()
    if not name:
        rest = _VERB.sub("", step.text, count=1).strip()
        return rest if rest and rest != step.text.strip() else step.text
    colour = (entity.get("color") or "").strip()
    return f"{colour} {name}" if colour and colour.lower() not in name.lower() else name


def step_labels(steps: Sequence[StepLike]) -> list[str]:
    """One label per step; steps whose text repeats (FB's four 'Remove the green cell') are
    numbered in plan order, so 'green cell 1' and 'green cell 2' can be told apart."""
    repeats = Counter(s.text for s in steps)
    seen: Counter[str] = Counter()
    labels = []
    for s in steps:
        label = part_name(s)
        if repeats[s.text] > 1:
            seen[s.text] += 1
            label = f"{label} {seen[s.text]}"
        labels.append(label)
    return labels


def job_outcome(status: str, steps: Sequence[StepLike],
                left_in_place: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    """What the job achieved: `partial` when it succeeded with steps skipped or failed, or
    with parts the camera still sees on the product after the last step (`left_in_place`,
    the final look of app/pipeline/reconcile.py), and per shortfall the step, its label and
    its reason."""
    labels = step_labels(steps)
    shown = [shown_status(status, s.status) for s in steps]
    shortfalls = {kind: [{"step": s.index, "label": labels[i], "reason": s.reason,
                          "error": s.error}
                         for i, s in enumerate(steps) if shown[i] == kind]
                  for kind in SHORTFALLS}
    done = sum(s.status == "succeeded" for s in steps)
    left = list(left_in_place or [])
    partial = status == "succeeded" and (any(shortfalls.values()) or bool(left))
    return {"partial": partial, "label": "succeeded (partial)" if partial else status,
            "steps_succeeded": done, "steps_total": len(steps), **shortfalls,
            "left_in_place": left}


def outcome_from_counts(status: str, counts: dict[str, int],
                        left_in_place: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    """The outcome from step status counts alone (the job list reads no step rows)."""
    shown: dict[str, int] = {}
    for step_status, n in counts.items():
        key = shown_status(status, step_status)
        shown[key] = shown.get(key, 0) + n
    counts = shown
    left = list(left_in_place or [])
    partial = status == "succeeded" and (any(counts.get(k, 0) for k in SHORTFALLS)
                                         or bool(left))
    return {"partial": partial, "label": "succeeded (partial)" if partial else status,
            "steps_succeeded": counts.get("succeeded", 0),
            "steps_total": sum(counts.values()),
            **{kind: counts.get(kind, 0) for kind in SHORTFALLS}, "left_in_place": len(left)}


# Words of a task that name no object: verbs of taking apart, articles, politeness.
_FILLER = set("""a an the this that these those it its all every everything whole entire
please me my us our you your i we to of for from in on at into out off up down with and or
apart away disassemble dismantle take remove unscrew unmount detach separate open strip
pull lift pick place put carefully safely then first next now can could would make do get
one two three four five each both part parts piece pieces product item thing things""".split())


def _stem(word: str) -> str:
    return word[:-1] if len(word) > 3 and word.endswith("s") else word


def task_words(task: str) -> set[str]:
    """The words of a task that could name something (fillers dropped, plurals folded)."""
    return {_stem(w) for w in re.findall(r"[a-z]+", task.lower()) if w not in _FILLER}


def task_warnings(task: str, vocabulary: Iterable[str]) -> list[str]:
    """A warning when the task names things but none of them is in `vocabulary` (the words
    of the plan and the product): e.g. 'Make me a sandwich' on a battery pack."""
    words = task_words(task)
    if not words:
        return []  # "Take it apart": names nothing, so it cannot name the wrong thing
    known = {_stem(w) for text in vocabulary for w in re.findall(r"[a-z]+", text.lower())}
    if words & known:
        return []
    return [f"the task names nothing the drawing shows ({', '.join(sorted(words))}); the "
            "plan was decoded from the drawing alone"]
