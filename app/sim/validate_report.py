"""The shape of a dry run's report: one Check per finding, the Report that collects them."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass
class Check:
    """One finding: its name, whether it passed, what was found and what to do about it."""

    name: str
    ok: bool
    detail: str
    suggestion: str | None = None
    data: dict[str, Any] = field(default_factory=dict)


@dataclass
class Report:
    """Every check of one template, in the order they ran, and the renders of the cell."""

    robot: str
    checks: list[Check] = field(default_factory=list)
    views: dict[str, str] = field(default_factory=dict)
    derived: dict[str, Any] = field(default_factory=dict)

    def add(self, check: Check) -> Check:
        self.checks.append(check)
        return check

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    def failures(self) -> list[Check]:
        return [c for c in self.checks if not c.ok]

    def advice(self) -> list[dict[str, Any]]:
        """Each suggestion of a failed check once, with the checks that gave it: the same
        change is never advised twice in one report."""
        out: dict[str, dict[str, Any]] = {}
        for c in self.failures():
            if c.suggestion:
                out.setdefault(c.suggestion, {"suggestion": c.suggestion, "checks": []})
                out[c.suggestion]["checks"].append(c.name)
        return list(out.values())

    def to_dict(self, seconds: float) -> dict[str, Any]:
        return {"ok": self.ok, "robot": self.robot, "checks": [asdict(c) for c in self.checks],
                "views": self.views, "derived": self.derived, "advice": self.advice(),
                "seconds": round(seconds, 2)}
