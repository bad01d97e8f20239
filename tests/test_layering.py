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
# The modules beside the packages: settings, errors, paths and log lines import nothing of
# the app, the trust rules only settings and errors.
MODULES = {"config.py": ("app.",), "errors.py": ("app.",), "trust.py": ("app.",),
           "paths.py": ("app.",), "logs.py": ("app.",),
           "client.py": ("app.",)}  # the terminal client knows the service by HTTP alone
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


def module_graph() -> dict[str, set[str]]:
    """Each module of app/ and the modules of app/ it imports, at the top or inside a function
    (a lazy import ties two modules as much as any other)."""
    names = {".".join(p.relative_to(APP.parent).with_suffix("").parts).removesuffix(".__init__"): p
             for p in APP.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in names.items():
        found = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                found.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                # `from app.x import y` imports the module app.x.y when there is one
                found.update(f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in names
                             else node.module for a in node.names)
        graph[name] = {n for n in found if n in names and n != name}
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                found.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_circles_lazy_or_not():
    # A package's __init__ importing its own modules is not a circle of design: left out.
    graph = {m: {n for n in deps if not m.startswith(n + ".")} for m, deps in
             module_graph().items()}
    assert circles(graph) == []


def test_the_circle_check_finds_one():
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_the_rules_catch_an_import_that_runs_back_up(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("from app.api.jobs import router\n")
    assert _problems("pipeline", [bad], FORBIDDEN["pipeline"]) != []
    assert _problems("api", [bad], FORBIDDEN["api"]) == []
