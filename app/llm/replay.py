"""The replay provider: `replay:<job_id>` answers each call with what that job's matching call
answered, so a job can be re-run deterministically, or re-run with one module swapped.

A call is matched by (module, step index, occurrence): the n-th call of that module in that
step. A recorded call is a run of trace rows starting at attempt 1. Its accepted answer is
replayed as the parsed JSON the pipeline acted on, which is already in original image pixels
whatever coordinate convention or resizing the recorded model used. A call that failed
replays as it failed: its last raw answer (to be rejected again) or its error.
"""

from __future__ import annotations

import functools
import json
import re
import time
from collections.abc import Callable
from typing import Any

from app.errors import ActFlexError, BadInput, ModelUnavailable, NotFound
from app.llm.base import BaseProvider, ModelOptions, ModuleRequest, ModuleResponse, ProviderContext

# job id -> that job's trace rows in order, as dicts; raises NotFound for an unknown job.
RecordedCalls = Callable[[str], list[dict[str, Any]]]
_REASON = re.compile(r"^([a-z_]+): (.*)$", re.DOTALL)


def group_calls(rows: list[dict[str, Any]]) -> dict[tuple[str, int | None],
                                                      list[list[dict[str, Any]]]]:
    """Rows grouped into calls per (module, step index), in order."""
    calls: dict[tuple[str, int | None], list[list[dict[str, Any]]]] = {}
    for row in rows:
        key = (row["module"], row["step_index"])
        runs = calls.setdefault(key, [])
        if row["attempt"] == 1 or not runs:
            runs.append([])
        runs[-1].append(row)
    return calls


class ReplayProvider(BaseProvider):
    """Answers from a finished job's trace; the model name is the job id."""

    name = "replay"
    abilities = frozenset({"validate"})

    def __init__(self, recorded: RecordedCalls):
        # Every module call of a replay validates and then executes: read and group a job's
        # trace once, not twice a call (an ended job's trace no longer changes; a few jobs are
        # kept, as workers live long).
        self._grouped = functools.lru_cache(maxsize=4)(lambda job: group_calls(recorded(job)))

    def validate_model(self, model: str, options: ModelOptions) -> None:
        """The job to replay must exist."""
        if not model or model == self.name:
            raise BadInput("replay model ids name the job to replay: replay:<job id>")
        try:
            self._grouped(model)
        except NotFound:
            raise BadInput(f"no job {model} to replay") from None

    def execute(self, request: ModuleRequest, model: str) -> ModuleResponse:
        """The recorded answer of the matching call."""
        start = time.perf_counter()
        runs = self._grouped(model).get((request.module, request.step_index), [])
        where = (f"{request.module} call #{request.occurrence + 1}"
                 + (f" of step {request.step_index}" if request.step_index is not None else ""))
        if request.occurrence >= len(runs):
            raise ModelUnavailable(f"replay of job {model}: it made no {where}",
                                   reason="replay_missing")
        rows = runs[request.occurrence]
        accepted = next((r for r in rows if r["ok"]), None)
        if accepted is not None:
            text = json.dumps(accepted["parsed"])
        elif rows[-1].get("raw_response") is not None:
            text = rows[-1]["raw_response"]
        else:
            errors = rows[-1].get("validation_errors") or [f"the original {where} failed"]
            match = _REASON.match(errors[0])
            reason, message = match.groups() if match else ("replay_missing", errors[0])
            raise ActFlexError(f"replayed from job {model}: {message}", reason=reason)
        return ModuleResponse(text=text, latency_ms=(time.perf_counter() - start) * 1000)


def create(context: ProviderContext) -> ReplayProvider | None:
    """The `actflex.providers` entry point: only where the store's traces can be read."""
    return ReplayProvider(context.recorded) if context.recorded is not None else None
