"""A model's plan against the drawing (setting `goal_check`): when the goal module is a model,
the symbolic decoder reads the same drawing and its counts are evidence against the answer.

The evidence is the number of parts the decoder finds, the parts per colour, and the note its
reading of the drawing's text left (the symbolic plan's `pre_disassembly_checklist`). It is a
heuristic decoder, so the evidence is fallible and never overrides a model: a disagreement
costs one re-ask with the evidence in the prompt, and an answer that still disagrees is kept
with a warning. The comparison is deliberately simple:

- colours are compared by canonical name (`app.vision.colors.canonical`; "dark green" counts
  as green), and the achromatic ones (black, gray, silver, white) as one group, since a grey
  case is as often called silver or black; a colour word nobody knows counts only in the total;
- any difference in the number of parts of one colour is a disagreement, and so is one in the
  number of parts when the colours do not explain it.

A drawing the decoder cannot read gives no evidence, and the model's plan stands.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from app.errors import BadInput, DecodeFailed, InvalidModelOutput, ModelUnavailable
from app.llm.recorder import ModuleCaller, Prompt
from app.llm.symbolic.goal import decode_drawing
from app.pipeline import prompting
from app.pipeline.job import JobInput
from app.pipeline.modules import decode_plan
from app.pipeline.schemas import Plan
from app.vision.colors import ACHROMATIC_V, COLOR_RGB, canonical

NEUTRAL = "neutral"  # the achromatic colours (black, gray, silver, white), one group
WARNING = "the drawing evidence disagrees: "


def colour_group(word: str | None) -> str | None:
    """The colour a plan's word names, for counting: a canonical chromatic colour, NEUTRAL for
    the achromatic ones, None for a word that names no known colour."""
    if not word:
        return None
    name = canonical(word)
    if name not in COLOR_RGB:  # "dark green", "light-blue": the last colour word in it
        known = [canonical(w) for w in name.replace("-", " ").split()]
        name = next((w for w in reversed(known) if w in COLOR_RGB), "")
    if not name:
        return None
    return NEUTRAL if name in ACHROMATIC_V else name


def colour_counts(colors: list[str]) -> Counter[str]:
    """Parts per colour group; words that name no colour are left out."""
    return Counter(g for g in map(colour_group, colors) if g is not None)


@dataclass
class Evidence:
    """What the symbolic decoder read in the drawing."""

    parts: int
    colours: Counter[str]
    names: list[str]  # "blue lid", "green cell", ... as the decoder names them
    notes: list[str] = field(default_factory=list)  # its checklist: the text it could not read

    @classmethod
    def of(cls, decoded: dict[str, Any]) -> Evidence:
        colors = list(decoded.get("colors") or [])
        names = [f"{c} {n}".strip() for n, c in zip(decoded.get("components") or [], colors,
                                                       strict=False)]
        return cls(len(decoded.get("components") or []), colour_counts(colors), names,
                   list(decoded.get("pre_disassembly_checklist") or []))

    def record(self) -> dict[str, Any]:
        return {"parts": self.parts, "colours": dict(self.colours), "names": self.names,
                "notes": self.notes, "words": self.words()}

    def words(self) -> str:
        """'4 parts: blue lid, green cell (2), gray case' and the decoder's note, if any."""
        listed = Counter(self.names)
        text = f"{_parts(self.parts)}: " + ", ".join(
            n if k == 1 else f"{n} ({k})" for n, k in listed.items())
        return " ".join([text + ".", *self.notes])


def read_evidence(job: JobInput) -> tuple[Evidence | None, str | None]:
    """The decoder's evidence from the job's drawing, or None and why it has none."""
    try:
        return Evidence.of(decode_drawing(job.cad.png, job.task)), None
    except (DecodeFailed, BadInput) as exc:
        return None, f"the symbolic decoder cannot read the drawing ({exc})"


def disagreements(plan: Plan, evidence: Evidence) -> list[str]:
    """How the plan's parts differ from the evidence, in words (empty: they agree)."""
    problems = []
    listed = colour_counts(plan.colors)
    for colour in sorted(set(listed) | set(evidence.colours)):
        seen, planned = evidence.colours[colour], listed[colour]
        if seen == planned:
            continue
        if not seen:
            problems.append(f"the plan lists {_parts(planned, colour, 'a')} the drawing does "
                            "not show")
        else:
            problems.append(f"the drawing shows {_parts(seen, colour)}, the plan lists "
                            f"{planned or 'none'}")
    if not problems and len(plan.components) != evidence.parts:  # colour words no one knows
        problems.append(f"the drawing shows {_parts(evidence.parts)}, the plan lists "
                        f"{len(plan.components)}")
    return problems


def _parts(n: int, colour: str = "", one: str = "1") -> str:
    """'4 green parts', '1 part', 'a red part'."""
    label = "grey, black, silver or white" if colour == NEUTRAL else colour
    what = f"{label} part" if label else "part"
    return f"{one if n == 1 else n} {what}{'' if n == 1 else 's'}"


def decode_checked(job: JobInput, caller: ModuleCaller) -> tuple[Plan, dict[str, Any] | None]:
    """Module 2, and when a model answered it, its plan against the drawing's evidence: the
    plan to run and the check's record (None: nothing was checked)."""
    plan = decode_plan(job, caller)
    if not job.goal_check or job.models["goal"].partition(":")[0] == "symbolic":
        return plan, None
    start = time.perf_counter()
    evidence, unread = read_evidence(job)
    look_ms = round((time.perf_counter() - start) * 1000, 1)
    if evidence is None:
        return plan, {"decision": "no_evidence", "why": unread, "look_ms": look_ms}
    first = disagreements(plan, evidence)
    record: dict[str, Any] = {"evidence": evidence.record(), "disagreements": first,
                              "look_ms": look_ms, "answers": [_parts_of(plan)]}
    if not first:
        return plan, {"decision": "agreed", **record}
    second, error = _reask(job, caller, plan, evidence, first)
    again = disagreements(second, evidence) if second is not None else first
    if second is not None:
        record["answers"].append(_parts_of(second))
    if second is not None and not again:
        return second, {"decision": "re-asked", **record, "after_reask": []}
    # Still at odds: the model's answer stands, the second unless it disagrees more.
    kept = second if second is not None and len(again) <= len(first) else plan
    keep_second = kept is second
    left = again if keep_second else first
    return kept, {
        "decision": "kept", **record, "after_reask": again if second is not None else None,
        "kept_answer": "second" if keep_second else "first", "reask_error": error,
        "warnings": [WARNING + "; ".join(left)]}


def _reask(job: JobInput, caller: ModuleCaller, plan: Plan, evidence: Evidence,
           problems: list[str]) -> tuple[Plan | None, str | None]:
    """The model's second answer, asked with the evidence; None and why when it gave none (a
    server that failed, answers that stayed invalid: the first plan then stands)."""
    prompt = reask_prompt(job, plan, evidence, problems)
    try:
        return decode_plan(job, caller, prompt), None
    except (InvalidModelOutput, ModelUnavailable) as exc:
        return None, f"{exc.reason}: {exc}"


def reask_prompt(job: JobInput, plan: Plan, evidence: Evidence, problems: list[str]) -> Prompt:
    """The goal prompt with the evidence and the previous answer's parts after it."""
    goal = prompting.render("goal", task=job.task)
    previous = json.dumps(_parts_of(plan))
    check = prompting.render("goal_check", evidence=evidence.words(), previous=previous,
                             disagreements="".join(f"- {p}\n" for p in problems))
    return Prompt(check.template, check.version, f"{goal.text}\n{check.text}")


def _parts_of(plan: Plan) -> dict[str, list[str]]:
    """The parts an answer lists, as the comparison reads them."""
    return {"components": plan.components, "colors": plan.colors}
