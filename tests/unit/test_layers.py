"""The package's layers: no import cycle (lazy imports inside functions included), physics and
numerics import nothing above them (docs/models.md, the layout in the README); no function
over 100 lines, no module over 600."""

from __future__ import annotations

import ast
from pathlib import Path

import berthcli

PACKAGE = Path(berthcli.__file__).parent


def module_name(path: Path) -> str:
    parts = ["berthcli", *path.relative_to(PACKAGE).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(f): f for f in PACKAGE.rglob("*.py")}


def owner(name: str) -> str | None:
    """The module (or package) of berthcli that an imported dotted name lives in."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def imports(module: str) -> set[str]:
    """Every berthcli module ``module`` imports anywhere in its source, at the top or lazily."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*parts, base] if base else parts)
            names = [base, *(f"{base}.{a.name}" for a in node.names)]
        else:
            continue
        found |= {o for n in names if n.startswith("berthcli") and (o := owner(n)) != module}
    found.discard(None)
    return found


GRAPH = {m: imports(m) for m in MODULES}


#: the command line: the package berthcli.cli, one module per command group (docs/cli.md)
CLI = sorted(m for m in MODULES if m == "berthcli.cli" or m.startswith("berthcli.cli."))
#: what runs the command line: the ``berth`` script and ``python -m berthcli`` (via entry)
EXECUTABLE = {"berthcli.entry", "berthcli.__main__"}


def top_level_imports(module: str) -> set[str]:
    """The berthcli modules ``module`` imports at its top level (when it is imported)."""
    found: set[str] = set()
    for node in ast.parse(MODULES[module].read_text()).body:
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and not node.level:
            names = [node.module or "", *(f"{node.module}.{a.name}" for a in node.names)]
        else:
            continue
        found |= {o for n in names if n.startswith("berthcli") and (o := owner(n))}
    return found


def test_the_graph_sees_lazy_imports():
    # the command line imports the API inside its commands only, so that --help stays instant
    assert len(CLI) > 1 and "berthcli.cli" in CLI
    assert "berthcli.api" in set().union(*(GRAPH[m] for m in CLI))
    for m in CLI:
        top = [n for n in ast.parse(MODULES[m].read_text()).body
               if isinstance(n, ast.ImportFrom)]
        assert all(n.module != "berthcli" or "api" not in {a.name for a in n.names}
                   for n in top), m
        assert "berthcli.api" not in top_level_imports(m), m


def test_the_command_line_is_the_top_layer():
    # no module below the command line imports any part of it: only the executable does
    for m, deps in GRAPH.items():
        if m not in CLI and m not in EXECUTABLE:
            assert not deps & set(CLI), f"{m} imports {sorted(deps & set(CLI))}"
    assert "berthcli.cli" in GRAPH["berthcli.entry"]


def test_no_import_cycle():
    seen: dict[str, int] = {}  # 1 on the current path, 2 done

    def visit(m: str, path: list[str]) -> None:
        seen[m] = 1
        for d in sorted(GRAPH[m]):
            assert seen.get(d) != 1, "import cycle: " + " -> ".join([*path, m, d])
            if d not in seen:
                visit(d, [*path, m])
        seen[m] = 2

    for m in sorted(GRAPH):
        if m not in seen:
            visit(m, [])


def layer(module: str) -> str:
    return module.split(".")[1] if "." in module else module


def test_physics_and_numerics_import_nothing_above_them():
    allowed = {"models": {"models"}, "integrate": {"models", "integrate", "errors"}}
    for m, deps in GRAPH.items():
        if layer(m) in allowed:
            above = {d for d in deps if layer(d) not in allowed[layer(m)]}
            assert not above, f"{m} imports {sorted(above)}"


def package(module: str) -> str:
    """The package of berthcli a module belongs to (a top-level module is its own)."""
    return ".".join(module.split(".")[:2])


def test_no_two_packages_import_each_other():
    # a cycle between packages (io -> fit -> io, ...) is a layer that has no place: none, of any
    # length, lazy imports included
    edges: dict[str, set[str]] = {}
    for m, deps in GRAPH.items():
        edges.setdefault(package(m), set()).update(
            package(d) for d in deps if package(d) != package(m))
    for start in edges:
        seen, stack = set(), [start]
        while stack:
            for nxt in edges.get(stack.pop(), ()):
                assert nxt != start, f"packages in a cycle: {start} reaches itself via {nxt}"
                if nxt not in seen:
                    seen.add(nxt)
                    stack.append(nxt)


#: a newcomer reads a function, or a module, whole (the model axis, docs/models.md)
MAX_FUNCTION_LINES, MAX_MODULE_LINES = 100, 600
#: longer on purpose: the compiled driver's adaptive loop is one function (split into numba
#: functions, even ``inline="always"``, the kernel ran 15 % slower on the paper model and
#: 45-58 % on the extended: benchmarks/README.md, "Splitting the driver's loop")
LONGER = {"berthcli.integrate.driver._integrator", "berthcli.integrate.driver.simulate_one"}


def test_no_function_or_module_longer_than_a_reader_holds():
    long = []
    for module, path in MODULES.items():
        source = path.read_text()
        if len(source.splitlines()) > MAX_MODULE_LINES:
            long.append(f"{module}: {len(source.splitlines())} lines")
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                size = node.end_lineno - node.lineno + 1
                if size > MAX_FUNCTION_LINES and f"{module}.{node.name}" not in LONGER:
                    long.append(f"{module}.{node.name}: {size} lines")
    assert long == []
