"""Job, step and prompt statuses are defined once (app/store/tables.py): the code writes and
compares no other, and the API's schema lists them."""

from __future__ import annotations

import ast
from pathlib import Path

from app.api.schemas import JobPublic, PromptPublic, StepPublic
from app.store.tables import JOB_STATES, PROMPT_STATES, STEP_STATES

APP = Path(__file__).resolve().parents[2] / "app"
KNOWN = set(JOB_STATES) | set(STEP_STATES) | set(PROMPT_STATES)


def _is_status(node: ast.AST) -> bool:
    """`status` or `x.status` (or `job_status`, `step_status`)."""
    name = node.id if isinstance(node, ast.Name) else node.attr \
        if isinstance(node, ast.Attribute) else ""
    return name == "status" or name.endswith("_status")


def _strings(node: ast.AST) -> list[str]:
    """The string constants of a constant or of a tuple, list or set of them."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return [node.value]
    if isinstance(node, ast.Tuple | ast.List | ast.Set):
        return [s for e in node.elts for s in _strings(e)]
    return []


def status_literals() -> dict[str, set[str]]:
    """Every string the code assigns to, passes as, or compares with a status, by file."""
    found: dict[str, set[str]] = {}
    for path in APP.rglob("*.py"):
        where = str(path.relative_to(APP))
        for node in ast.walk(ast.parse(path.read_text())):
            values: list[str] = []
            if isinstance(node, ast.keyword) and node.arg == "status":
                values = _strings(node.value)
            elif isinstance(node, ast.Compare) and _is_status(node.left):
                values = [s for c in node.comparators for s in _strings(c)]
            elif isinstance(node, ast.Assign) and any(_is_status(t) for t in node.targets):
                values = _strings(node.value)
            if values:
                found.setdefault(where, set()).update(values)
    return found


def test_the_code_uses_only_the_defined_statuses():
    found = status_literals()
    seen = set().union(*found.values())
    assert {"queued", "succeeded", "waiting", "expired"} <= seen  # the scan reads them
    unknown = {f: v - KNOWN for f, v in found.items() if v - KNOWN}
    assert unknown == {}


def test_the_api_schema_lists_them():
    def enum(model, field: str) -> list[str]:
        return model.model_json_schema()["properties"][field]["enum"]

    assert enum(JobPublic, "status") == list(JOB_STATES)
    assert enum(StepPublic, "status") == list(STEP_STATES)
    assert enum(PromptPublic, "status") == list(PROMPT_STATES)
