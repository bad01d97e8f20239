"""A dry run that takes its own advice (template field `adjust`): when the workspace check
fails with a change the solver has checked (app/sim/validate_advice.py, validate_picks.py)
and every field it touches is one the template lets the dry run adjust, the template is
changed so and run again, at most MAX_ROUNDS times. The report then says what was changed
and why (`derived.adjusted`, and a check of its own), and an upload stores the changed
template: the user's first try is the one accepted, with every change in view.
"""

from __future__ import annotations

from typing import Any

from app.sim.robot import RobotTemplate
from app.sim.robot_fields import Envelope, Pose
from app.sim.validate_report import Check

MAX_ROUNDS = 3
# Fields that change along with an adjustable one: the marker offset a base move keeps in
# place, the deposit a cell of its own derives.
COMPANIONS = {"marker_to_base": "base_pose", "deposit": "product_origin"}


def advised_change(report: dict[str, Any], template: RobotTemplate) -> tuple[dict, str] | None:
    """The checked changes the failed checks advise (the workspace check's, and a suggested
    deposit for a deposit out of reach) and their advice, when the template lets the dry run
    make every part of them; else None."""
    failed = {c["name"]: c for c in report["checks"] if not c["ok"]}
    change: dict[str, Any] = {}
    advice = []
    workspace = failed.get("workspace")
    if workspace and (workspace.get("data") or {}).get("change"):
        change.update(workspace["data"]["change"])
        advice.append(workspace["suggestion"] or "")
    deposit = failed.get("deposit_reachable")
    if deposit and (deposit.get("data") or {}).get("deposit_suggested") \
            and template.deposit != "suggested":
        change["deposit"] = "suggested"
        advice.append(deposit["suggestion"] or "")
    allowed = set(template.adjust)
    if not change or any(k not in allowed and COMPANIONS.get(k) not in (allowed & set(change))
                         for k in change):
        return None
    return change, "; ".join(advice)


def with_change(template: RobotTemplate, change: dict[str, Any]) -> RobotTemplate:
    """The template with `change` applied (private attributes kept)."""
    update: dict[str, Any] = {}
    for key, value in change.items():
        if key == "base_pose":
            update[key] = Pose(xyz=tuple(value["xyz"]), rpy=tuple(value["rpy"]))
        elif key == "envelope":
            update[key] = Envelope(**{a: tuple(v) for a, v in value.items()})
        else:
            update[key] = tuple(value) if isinstance(value, list) else value
    return template.model_copy(update=update)


def adjusted_check(rounds: list[dict[str, Any]]) -> Check:
    """The check that says what the dry run changed, round by round."""
    said = "; then ".join(f"{', '.join(r['change'])} as advised ({r['advice']})"
                          for r in rounds)
    return Check("adjusted", True, f"the dry run took its own advice {len(rounds)} time"
                 f"{'s' if len(rounds) > 1 else ''} (template field adjust): {said}",
                 data={"rounds": rounds})
