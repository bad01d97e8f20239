"""The one-way import rules of docs/ARCHITECTURE.md ("Layers"), checked on the source."""

from __future__ import annotations

import ast
from pathlib import Path

APP = Path(__file__).resolve().parent.parent / "app"

# What sits above every package: the app factory and the command line.
TOP = ("app.main", "app.cli")
WEB = ("fastapi", "starlette")
FORBIDDEN = {
    "api": (*TOP, "app.bench"),
    "jobs": (*TOP, "app.api", "app.bench", "app.viz", *WEB),
    "viz": (*TOP, "app.api", "app.bench", *WEB),
    "bench": (*TOP, "app.api", *WEB),  # it drives the service by HTTP or its worker loop
    "pipeline": (*TOP, "app.sim", "app.api", "app.jobs", "app.store", "app.bench", "app.viz",
                 *WEB, "pybullet"),
    "llm": (*TOP, "app.sim", "app.api", "app.jobs", "app.store", "app.pipeline", "app.bench",
            "app.viz", *WEB, "pybullet"),
    "sim": (*TOP, "app.api", "app.jobs", "app.store", "app.llm", "app.bench", "app.viz", *WEB),
    "store": (*TOP, "app.api", "app.jobs", "app.pipeline", "app.llm", "app.sim", "app.bench",
              "app.viz", *WEB),
    "vision": ("app.", *WEB, "pybullet"),
}
# The modules beside the packages: settings and errors import nothing of the app, the trust
# rules only those two.
MODULES = {"config.py": ("app.",), "errors.py": ("app.",), "trust.py": ("app.",)}
# The sim implements the cell interface and action schema that the pipeline owns.
ALLOWED = {"sim": ("app.pipeline.cell", "app.pipeline.schemas"), "vision": ("app.vision",),
           "trust.py": ("app.config", "app.errors")}


def imports_of(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def _problems(where: str, paths: list[Path], banned: tuple[str, ...]) -> list[str]:
    found = []
    for path in paths:
        for name in imports_of(path):
            if name.startswith(ALLOWED.get(where, ())):
                continue
            if name.startswith(banned):
                where_is = path.relative_to(APP) if path.is_relative_to(APP) else path.name
                found.append(f"{where_is} imports {name}")
    return found


def test_imports_flow_one_way():
    problems = []
    for package, banned in FORBIDDEN.items():
        problems += _problems(package, sorted((APP / package).rglob("*.py")), banned)
    for module, banned in MODULES.items():
        problems += _problems(module, [APP / module], banned)
    assert problems == []


def test_every_package_and_module_has_rules():
    """A new package or top-level module must say what it may import."""
    packages = {p.name for p in APP.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    modules = {p.name for p in APP.glob("*.py")} - {"__init__.py", "main.py", "cli.py"}
    assert packages == set(FORBIDDEN) and modules == set(MODULES)


def test_the_rules_catch_an_import_that_runs_back_up(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("from app.api.jobs import router\n")
    assert _problems("pipeline", [bad], FORBIDDEN["pipeline"]) != []
    assert _problems("api", [bad], FORBIDDEN["api"]) == []
