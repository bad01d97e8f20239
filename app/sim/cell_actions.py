"""Running actions on a SimCell: a primitive as an ActionResult, the way home after a failure
or a safety stop, and the hooks that share the halt with the motion loop."""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np

from app.errors import MotionFailed, SafetyStop
from app.pipeline.cell import ActionResult
from app.pipeline.schemas import Action
from app.sim.cell_state import CellState
from app.sim.tool_changer import ToolRack, change_tool


class CellActions(CellState):
    """The actions of a SimCell and their results."""

    def execute(self, action: Action) -> ActionResult:
        """Run one primitive; a failure is an ActionResult with a reason, the arm back home."""
        motion = self.motion
        motion.segments = []
        motion.max_penetration, motion.deepest_contact = 0.0, None
        t0, changed = motion.time, None
        try:
            if action.type not in self.template.primitives:
                raise MotionFailed(f"{self.template.name} has no {action.type} primitive",
                                   reason="unsupported")
            if action.tool not in self.template.tool_kinds():
                raise MotionFailed(f"{self.template.name} wears no {action.tool} (its tools: "
                                   f"{', '.join(self.template.tool_kinds())})",
                                   reason="unsupported")
            if isinstance(self.cup, ToolRack) and self.cup.worn_kind != action.tool:
                changed = change_tool(motion, self.cup, action.tool)
            if action.type == "pick_and_place" and action.tool == "parallel_jaw":
                motion.jaw_pick_and_place(action)
            elif action.type == "pick_and_place":
                motion.pick_and_place(action)
            else:
                motion.drag(action)
            ok, reason, message = True, None, action.description
        except (MotionFailed, SafetyStop) as exc:
            failure = self._after_failure(exc)
            ok, reason, message = False, failure.reason, str(failure)
        motion.phase("loop")
        return ActionResult(ok=ok, reason=reason, message=message, sim_time=motion.time - t0,
                            segments=list(motion.segments),
                            max_penetration_mm=round(motion.max_penetration * 1000.0, 2),
                            tool_change=changed)

    def _after_failure(self, exc: MotionFailed | SafetyStop) -> MotionFailed | SafetyStop:
        """Back home with the cup empty after a failed motion, unless the arm was stopped: a
        stopped arm stays put, holding what it holds. Returns the failure to report."""
        if isinstance(exc, SafetyStop):
            return exc
        try:
            self.motion.recover()
        except SafetyStop as stopped:  # stopped on the way home: it stays there
            return stopped
        return exc

    def return_home(self) -> bool:
        """After a safety stop with nothing on the cup: back off upwards and go home, so the
        step starts again from where it would have (True if the arm had to move)."""
        if np.linalg.norm(self.arm.q() - self.arm.home) < 1e-3:
            return False
        self.motion.segments = []
        self.motion.recover()
        return True

    def go_home(self, message: str) -> ActionResult:
        """Go home from wherever the arm is (a step stopped on its way home), as a result."""
        motion = self.motion
        t0 = motion.time
        self.return_home()
        return ActionResult(ok=True, message=message, sim_time=motion.time - t0,
                            segments=list(motion.segments))

    def finish_held(self) -> ActionResult:
        """Resume after a safety stop: carry the held part to the deposit and go home."""
        motion = self.motion
        motion.segments, t0 = [], motion.time
        try:
            motion.finish_held(np.asarray(self.deposit_world, float))
        except (MotionFailed, SafetyStop) as exc:
            failure = self._after_failure(exc)
            return ActionResult(ok=False, reason=failure.reason, message=str(failure),
                                sim_time=motion.time - t0, segments=list(motion.segments))
        return ActionResult(ok=True, message="carried the held part to the deposit",
                            sim_time=motion.time - t0, segments=list(motion.segments))

    def set_halt(self, halt: threading.Event,
                 on_phase: Callable[[str], None] | None = None) -> None:
        """Share the safety-stop signal with the motion loop (and, with on_phase, say what
        the cell is doing: ik, planning, motion, render, loop)."""
        self.motion.halt = halt
        self.motion.on_phase = on_phase

    def knock_off(self, after_s: float = 0.3) -> None:
        """Test hook: the next transit loses its part this many seconds in, as after a bump."""
        self.motion.knock_off_after_s = after_s
