"""The one-way import rules of docs/ARCHITECTURE.md ("Layers"), checked on the source."""

from __future__ import annotations

import ast
from pathlib import Path

APP = Path(__file__).resolve().parent.parent / "app"

FORBIDDEN = {
    "pipeline": ("app.sim", "app.api", "app.jobs", "app.store", "fastapi", "pybullet"),
    "llm": ("app.sim", "app.api", "app.jobs", "app.store", "app.pipeline", "fastapi",
            "pybullet"),
    "sim": ("app.api", "app.jobs", "app.store", "app.llm", "fastapi"),
    "store": ("app.api", "app.jobs", "app.pipeline", "app.llm", "app.sim", "fastapi"),
    "vision": ("app.", "fastapi", "pybullet"),
}
# The sim implements the cell interface and action schema that the pipeline owns.
ALLOWED = {"sim": ("app.pipeline.cell", "app.pipeline.schemas"), "vision": ("app.vision",)}


def imports_of(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_imports_flow_one_way():
    problems = []
    for package, banned in FORBIDDEN.items():
        for path in (APP / package).rglob("*.py"):
            for name in imports_of(path):
                if name.startswith(ALLOWED.get(package, ())):
                    continue
                if name.startswith(banned) or (package != "sim" and name == "app.sim"):
                    problems.append(f"{path.relative_to(APP)} imports {name}")
    assert problems == []
