"""The ACT-FLEX loop (docs/ARCHITECTURE.md): decode the drawing once (a model's plan checked
against the symbolic decoder's counts, app/pipeline/plan_check.py), then run each step of the
plan (app/pipeline/step.py), checking the plan against what the camera sees between steps
(app/pipeline/reconcile.py).

The loop knows nothing of databases or simulators: it gets a `Cell`, a `ModuleCaller` and a
`JobHooks` object through which the jobs layer persists progress and can stop it. A step's
stages live in their own modules: job.py (its inputs), modules.py (the model calls),
rehearse.py, grip_choice.py, remembering.py (episodic memory) and step.py.
"""

from __future__ import annotations

from app.llm.recorder import ModuleCaller
from app.pipeline import belief as beliefs
from app.pipeline.cell import Cell
from app.pipeline.job import MODULES, JobHooks, JobInput, Step
from app.pipeline.lookahead import ask_entity_ahead
from app.pipeline.modules import decode_plan
from app.pipeline.plan_check import decode_checked
from app.pipeline.reconcile import Reconciler, reconcile_with
from app.pipeline.remembering import remembered_order
from app.pipeline.schemas import Plan
from app.pipeline.step import run_one

__all__ = ["MODULES", "JobHooks", "JobInput", "decode_plan", "run"]


def run(job: JobInput, cell: Cell, caller: ModuleCaller, hooks: JobHooks) -> Plan:
    """Run the loop from `job.start_step`; raises an ActFlexError when a step fails."""
    plan = job.plan
    if plan is None:
        plan, check = decode_checked(job, caller)
        hooks.plan_decoded(plan, check)
    info = cell.describe()
    if job.start_step == 0:
        remembered_order(job, plan, hooks)
    belief = beliefs.Belief(beliefs.plan_colours(plan)) if job.rehearse else None
    checker = (Reconciler(job.reconcile, plan, job.ignored_colours, job.camera_added)
               if job.reconcile != "off" else None)
    if checker is not None and job.start_step == 0:
        hooks.check_halt()
        reconcile_with(checker, plan, 0, cell.sense(), info, hooks)
    index = job.start_step
    while index < len(plan.disassembly_steps):
        hooks.check_halt()
        hooks.check_cancel()
        step = Step(index, plan.disassembly_steps[index], job, info, cell, caller, hooks, plan,
                    belief)
        hooks.step_started(index, step.text)
        ask_entity_ahead(job, caller, plan, index + 1)
        # A request sent ahead and never taken is recorded as not used: this step's when it
        # ends, every one when the job ends or parks here.
        try:
            done = run_one(step, job, plan)
        except BaseException:
            caller.settle_ahead()
            raise
        caller.settle_ahead(index)
        if done and checker is not None and step.after is not None:
            reconcile_with(checker, plan, index + 1, step.after, info, hooks)
        elif checker is not None:
            checker.give_up(plan, step.text)
        index += 1
    if checker is not None:
        if checker.looked_at != len(plan.disassembly_steps):  # the last step left no frame
            hooks.check_halt()
            reconcile_with(checker, plan, len(plan.disassembly_steps), cell.sense(), info,
                           hooks)
        hooks.final_look(checker.left())
    caller.settle_ahead()
    return plan
