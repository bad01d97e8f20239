"""A robot's dry run (app/sim/validate.py) in a child interpreter the service trusts with
nothing: no environment, an empty working directory, no network, limits; the request and
the report as JSON through its pipes."""

from __future__ import annotations

import asyncio
import json
import os
import sys
import tempfile
from collections import OrderedDict
from collections.abc import Awaitable, Callable

from app.errors import ActFlexError, BadInput
from app.sim import validate
from app.sim.robot import RobotTemplate
from app.sim.sandbox import APP_PARENT, CHILD_ENV, no_network_prefix

DRY_RUN_MEMORY = 4 * 1024 ** 3  # the dry run child's address space, bytes
# The answer goes out on a copy of stdout; stdout itself becomes stderr before anything is
# imported, since pybullet's C code prints there.
DRY_RUN_CODE = ("import os, sys; answer = os.dup(1); os.dup2(2, 1); "
                f"sys.path.insert(0, {str(APP_PARENT)!r}); "
                "from app.api.dry_runs import dry_run_child; dry_run_child(answer)")


async def dry_run_elsewhere(template: RobotTemplate, placements: list[dict] | None,
                            timeout_s: float) -> dict:
    """`validate.dry_run(template)` in a child process, awaited without blocking the event
    loop; stopped after `timeout_s` (a BadInput, reason dry_run_timeout). The child is a
    fresh interpreter with no environment (no keys, no database URL), an empty working
    directory, no network when the machine allows it, and limits on memory and open files:
    pybullet parses what the upload gave it. The request goes in and the report comes out
    as JSON (never pickle: a child pybullet broke must not run code in the API)."""
    request = json.dumps({"template": template.model_dump(mode="json"),
                          "placements": placements}).encode()
    with tempfile.TemporaryDirectory(prefix="actflex-dry-run-") as empty:
        child = await asyncio.create_subprocess_exec(
            *no_network_prefix(), sys.executable, "-I", "-B", "-c", DRY_RUN_CODE,
            stdin=asyncio.subprocess.PIPE, stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.PIPE, cwd=empty, env=CHILD_ENV)
        try:
            out, _err = await asyncio.wait_for(child.communicate(request), timeout_s)
        except TimeoutError:
            child.kill()
            await child.wait()
            raise BadInput(f"the dry run took longer than {timeout_s:g} s and was stopped "
                           "(ACTFLEX_ROBOT_DRY_RUN_TIMEOUT_S)", reason="dry_run_timeout") from None
    try:
        kind, value = json.loads(out)
    except ValueError:
        raise no_report(child.returncode) from None
    if kind == "error":
        raise BadInput(value)
    if kind == "crash":
        raise RuntimeError(f"the dry run failed: {value}")  # a bug, not the template: a 500
    return value


def no_report(exit_code: int | None) -> BadInput:
    """What to say of a child that ended without sending its report."""
    return BadInput(f"the dry run's process ended without a report (exit code {exit_code}): "
                    "pybullet may have crashed on the URDF", reason="dry_run_crashed")


def dry_run_child(answer_fd: int) -> None:
    """In the child: limits first, then one dry run of stdin's request, its report (or why
    there is none) as JSON on `answer_fd`."""
    import resource

    for limit, value in ((resource.RLIMIT_AS, DRY_RUN_MEMORY), (resource.RLIMIT_NOFILE, 256)):
        resource.setrlimit(limit, (value, value))
    request = json.loads(sys.stdin.buffer.read())
    try:
        report = validate.dry_run(RobotTemplate.model_validate(request["template"]),
                                  placements=request["placements"])
        answer: list = ["report", report]
    except ActFlexError as exc:
        answer = ["error", str(exc)]
    except Exception as exc:  # reported to the parent, which answers 500
        answer = ["crash", f"{type(exc).__name__}: {exc}"]
    with os.fdopen(answer_fd, "w") as out:
        out.write(json.dumps(answer))


# --- reports of existing robots, kept by template -------------------------------------------

MAX_REPORTS = 32  # each report carries two PNGs; older ones are computed again when asked
MAX_DRY_RUNS = 2  # at once, of different robots: each takes a core
kept: OrderedDict[tuple, dict] = OrderedDict()
running: dict[tuple, asyncio.Task] = {}


async def cached_report(key: tuple, compute: Callable[[], Awaitable[dict]]) -> dict:
    """The report kept under `key`, else computed once: requests meanwhile wait for the same
    run, and one that goes away does not stop it."""
    if key in kept:
        kept.move_to_end(key)
        return kept[key]
    task = running.get(key)
    if task is None or task.get_loop() is not asyncio.get_running_loop():
        task = asyncio.ensure_future(compute())
        running[key] = task
        task.add_done_callback(lambda done: running.pop(key, None)
                               if running.get(key) is done else None)
    report = await asyncio.shield(task)
    kept[key] = report
    while len(kept) > MAX_REPORTS:
        kept.popitem(last=False)
    return report


# The tool-down workspace of each robot's newest report here, by name: the 3D view draws it
# around the robot (app/viz/viewer.py), without a dry run of its own.
MAX_WORKSPACES = 64
workspaces: OrderedDict[str, dict] = OrderedDict()


def remember_workspace(name: str, report: dict) -> None:
    """Keep the tool-down workspace of `report` (a dry run of robot `name`) for the 3D view."""
    found = (report.get("derived") or {}).get("workspace")
    if found is None:
        return
    workspaces[name] = found
    workspaces.move_to_end(name)
    while len(workspaces) > MAX_WORKSPACES:
        workspaces.popitem(last=False)


def workspace_of(name: str) -> dict | None:
    """The tool-down workspace of robot `name`'s newest dry run here, or None."""
    return workspaces.get(name)
