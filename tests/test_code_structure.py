"""The code's shape: one-way packages, no import cycle, short functions with few parameters.

``controllers/`` holds the control laws and owns its inputs; ``uuvsim/`` builds plants and
missions around them, so it may import ``controllers`` but never the other way round. Imports
inside functions count: hiding an import in a function does not make a cycle go away.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("uuvsim", "controllers")
MAX_LINES = 80
MAX_PARAMETERS = 8  # self and cls not counted


def _modules() -> dict[str, Path]:
    modules = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            modules[".".join(parts)] = path
    return modules


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """The project modules ``name`` imports, anywhere in it (functions included)."""
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            module = ".".join(base + ([node.module] if node.module else []))
            targets = [module] + [f"{module}.{alias.name}" for alias in node.names]
        else:
            continue
        found.update(t for t in targets if t in MODULES and t != name)
    return found


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _cycle() -> list[str] | None:
    """One import cycle among the project's modules, or None."""
    state = {}  # name -> "open" while on the current path, "done" after

    def visit(name, path):
        state[name] = "open"
        for target in sorted(GRAPH[name]):
            if state.get(target) == "open":
                return [*path[path.index(target) :], target]
            if target not in state:
                found = visit(target, [*path, target])
                if found:
                    return found
        state[name] = "done"
        return None

    for name in sorted(GRAPH):
        if name not in state:
            found = visit(name, [name])
            if found:
                return found
    return None


def test_the_walk_sees_the_projects_imports():
    # the check below is only worth something if the walk finds the imports that exist
    assert "controllers.lowctrl" in GRAPH["uuvsim.plant.mujoco_fleet"]
    assert "uuvsim.network.lan" in GRAPH["uuvsim.simulation"]
    assert len(MODULES) > 50


def test_controllers_import_nothing_from_uuvsim():
    reaching = sorted(
        f"{name} -> {target}"
        for name, targets in GRAPH.items()
        if name.startswith("controllers")
        for target in targets
        if target.startswith("uuvsim")
    )
    assert reaching == []


def test_no_import_cycle():
    assert _cycle() is None


def test_the_cycle_finder_finds_a_cycle():
    GRAPH["controllers.ndmpc"].add("uuvsim.scenario")  # scenario -> patterns -> ndmpc
    try:
        cycle = _cycle()
    finally:
        GRAPH["controllers.ndmpc"].discard("uuvsim.scenario")
    assert cycle is not None and cycle[0] == cycle[-1]


def _compiled(node) -> bool:
    """A Numba kernel: its arguments are the arrays it works on, so its length is its own."""
    return any(
        "njit" in ast.unparse(d) or "vectorize" in ast.unparse(d) for d in node.decorator_list
    )


def _functions():
    for name, path in sorted(MODULES.items()):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and not _compiled(node):
                args = node.args
                params = [
                    a.arg
                    for a in (*args.posonlyargs, *args.args, *args.kwonlyargs)
                    if a.arg not in ("self", "cls")
                ]
                yield f"{name}.{node.name}", node.end_lineno - node.lineno + 1, len(params)


@pytest.mark.parametrize("limit", ["lines", "parameters"])
def test_functions_are_short_and_take_few_parameters(limit):
    if limit == "lines":
        too_long = [f"{f} ({n} lines)" for f, n, _ in _functions() if n > MAX_LINES]
    else:
        too_long = [f"{f} ({p} parameters)" for f, _, p in _functions() if p > MAX_PARAMETERS]
    assert too_long == []
