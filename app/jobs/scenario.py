"""Test-only scene faults a job's scene_options ask for, as one object beside the store hooks.

`knock_off` (`options.KnockOff`) has the cup lose its part that long into the step's action;
`disturb` (`options.Disturb`) bumps the product once that step has succeeded. They act on the
simulated cell only; the store sees what follows from them, as from a real bump.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from app.jobs.options import Disturb, KnockOff, SceneOptions
from app.pipeline.loop import JobHooks
from app.pipeline.schemas import Plan
from app.sim.cell import SimCell


@dataclass
class Scenario:
    """The faults of one run; `knock_off` fires at most once per run."""

    knock_off: KnockOff | None = None
    disturb: Disturb | None = None
    knocked: bool = False

    @classmethod
    def from_options(cls, options: SceneOptions) -> Scenario:
        return cls(knock_off=options.knock_off, disturb=options.disturb)

    def __bool__(self) -> bool:
        return bool(self.knock_off or self.disturb)

    def on_progress(self, cell: SimCell, index: int, event: str) -> None:
        """Before the step's action runs: arm the knock-off it asks for."""
        knock = self.knock_off
        if event == "action" and knock and knock.step == index and not self.knocked:
            self.knocked = True
            cell.knock_off(knock.after_s)

    def after_step(self, cell: SimCell, index: int) -> None:
        """Once the step has succeeded (before its cell state is kept): bump the product."""
        disturb = self.disturb
        if disturb and disturb.after_step == index:
            cell.disturb(disturb.dx, disturb.dy)


class ScenarioHooks:
    """Job hooks that play a scenario on the cell and pass every report on unchanged."""

    def __init__(self, inner: JobHooks, scenario: Scenario, cell: SimCell):
        self.inner, self.scenario, self.cell = inner, scenario, cell

    def plan_decoded(self, plan: Plan, check: dict[str, Any] | None = None) -> None:
        self.inner.plan_decoded(plan, check)

    def step_started(self, index: int, text: str) -> None:
        self.inner.step_started(index, text)

    def step_progress(self, index: int, event: str, **fields: Any) -> None:
        self.scenario.on_progress(self.cell, index, event)
        self.inner.step_progress(index, event, **fields)

    def step_finished(self, index: int, status: str, **fields: Any) -> None:
        if status == "succeeded":
            self.scenario.after_step(self.cell, index)
        self.inner.step_finished(index, status, **fields)

    def save_image(self, png: bytes) -> str:
        return self.inner.save_image(png)

    def check_cancel(self) -> None:
        self.inner.check_cancel()

    def check_halt(self) -> None:
        self.inner.check_halt()

    def plan_reordered(self, plan: Plan, index: int, why: str = "rehearsal") -> None:
        self.inner.plan_reordered(plan, index, why)

    def plan_amended(self, plan: Plan, start: int, record: dict[str, Any]) -> None:
        self.inner.plan_amended(plan, start, record)

    def plan_checked(self, start: int, record: dict[str, Any]) -> None:
        self.inner.plan_checked(start, record)

    def final_look(self, left: list[dict[str, Any]]) -> None:
        self.inner.final_look(left)


def with_scenario(hooks: JobHooks, options: SceneOptions, cell: SimCell) -> JobHooks:
    """The hooks the loop gets: `hooks` itself, or wrapped to play the options' faults."""
    scenario = Scenario.from_options(options)
    return ScenarioHooks(hooks, scenario, cell) if scenario else hooks
