"""The layout's rules (docs/architecture.md), read from the source: imports run one way
with no circle, plain imports only, and small pieces."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parent.parent / "src"
PACKAGE = SRC / "shapeform"
MAX_FUNCTION_LINES = 80
MAX_MODULE_LINES = 500

LAYERS = {
    # package: shapeform packages (prefixes) it must never import
    "shapeform.kernels": ("shapeform.",),  # but itself: checked below
    "shapeform.parallel": ("shapeform.",),  # but itself and shapeform.errors
    "shapeform.learn": ("shapeform.cli", "shapeform.studies", "shapeform.figures",
                        "shapeform.env", "shapeform.exact"),
    # every figure and the animation; it draws results, it runs no study
    "shapeform.figures": ("shapeform.cli", "shapeform.studies"),
    # shapes, worlds, eval and show: the simulator's commands need no study
    "shapeform.cli.simulate": ("shapeform.studies",),
    "shapeform.exact": ("shapeform.cli", "shapeform.studies", "shapeform.learn"),
    "shapeform.decpomdp": ("shapeform.cli", "shapeform.studies", "shapeform.learn"),
    "shapeform.studies": ("shapeform.cli",),
    "shapeform.env": ("shapeform.cli", "shapeform.studies", "shapeform.learn"),
    "shapeform.vector": ("shapeform.cli", "shapeform.studies", "shapeform.learn"),
}
ALLOWED = {"shapeform.kernels": ("shapeform.kernels",),
           # a worker's initializer imports the kernels once (they import nothing)
           "shapeform.parallel": ("shapeform.parallel", "shapeform.errors",
                                  "shapeform.kernels")}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imports_of(name: str) -> set[str]:
    """The shapeform modules ``name`` imports anywhere (module level or in a function)."""
    path = MODULES[name]
    is_package = path.name == "__init__.py"
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = name.split(".") if is_package else name.split(".")[:-1]
                anchor = anchor[: len(anchor) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in MODULES else base
                       for alias in node.names]
        found |= {t for t in targets if t in MODULES and t != name}
    return found


GRAPH = {name: imports_of(name) for name in MODULES}


def test_the_source_is_found():
    assert "shapeform.cli" in MODULES and "shapeform.learn.run" in GRAPH
    assert "shapeform.learn.rundir" in GRAPH["shapeform.learn.run"]


def test_no_import_circle():
    """Depth-first search for a back edge; the circle is reported if one is found."""
    colour: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        colour[node] = 1
        stack.append(node)
        for nxt in sorted(GRAPH[node]):
            if colour.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in colour:
                found = visit(nxt)
                if found:
                    return found
        colour[node] = 2
        stack.pop()
        return None

    for start in sorted(GRAPH):
        if start not in colour:
            circle = visit(start)
            assert circle is None, " -> ".join(circle)


@pytest.mark.parametrize("package", sorted(LAYERS))
def test_imports_run_down_the_layers(package):
    for name, targets in GRAPH.items():
        if name != package and not name.startswith(package + "."):
            continue
        for target in targets:
            allowed = ALLOWED.get(package, ())
            if any(target == a or target.startswith(a + ".") for a in allowed):
                continue
            assert not any(target == f or target.startswith(f) for f in LAYERS[package]), \
                f"{name} imports {target}"


def test_only_the_command_line_imports_the_command_line():
    for name, targets in GRAPH.items():
        if not name.startswith("shapeform.cli") and name != "shapeform.__main__":
            assert not any(t.startswith("shapeform.cli") for t in targets), name


def test_plain_imports_only():
    for name, path in MODULES.items():
        text = path.read_text(encoding="utf-8")
        for word in ("importlib", "import_module", "getsource", "__import__"):
            assert word not in text, f"{name} uses {word}"


def test_small_pieces():
    for name, path in MODULES.items():
        text = path.read_text(encoding="utf-8")
        assert len(text.splitlines()) <= MAX_MODULE_LINES, name
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                assert length <= MAX_FUNCTION_LINES, f"{name}.{node.name}: {length} lines"


def test_one_definition_of_each_constant():
    """A module-level constant (an UPPER_CASE name) is not defined again elsewhere with the
    same value, and a default (``DEFAULT_*``) is defined once whatever its value: a second
    copy is a bug waiting to happen."""
    seen: dict[str, tuple[str, str]] = {}
    for name, path in MODULES.items():
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            if isinstance(node, ast.Assign):
                targets, value = node.targets, node.value
            elif isinstance(node, ast.AnnAssign) and node.value is not None:
                targets, value = [node.target], node.value
            else:
                continue
            for target in targets:
                if not (isinstance(target, ast.Name) and target.id.isupper()
                        and len(target.id) > 1):
                    continue
                text = ast.dump(value)
                if target.id in seen:
                    where, before = seen[target.id]
                    assert not (before == text or target.id.startswith("DEFAULT")), \
                        f"{target.id} defined in {where} and {name}"
                seen[target.id] = (name, text)


def test_internal_imports_are_at_module_level():
    """An import of the package inside a function hides a dependency (or dodges a circle);
    the one exception is a worker's warm-up, which imports the kernels on purpose."""
    allowed = {("shapeform.parallel.executors", "_warm_up")}
    for name, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for inner in ast.walk(node):
                if isinstance(inner, ast.ImportFrom):
                    targets = [inner.module or ""] if not inner.level else ["shapeform."]
                elif isinstance(inner, ast.Import):
                    targets = [alias.name for alias in inner.names]
                else:
                    continue
                if any(t.startswith("shapeform") for t in targets):
                    assert (name, node.name) in allowed, f"{name}.{node.name} imports {targets}"


MAX_KERNEL_ARGUMENTS = 10


def test_kernels_take_at_most_ten_arguments():
    """Every numba function (``@njit``) takes the task as one value and groups the rest
    (docs/architecture.md, "The task value"): at most 10 arguments."""
    seen = 0
    for name, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.FunctionDef):
                continue
            decorators = [d.func if isinstance(d, ast.Call) else d for d in node.decorator_list]
            if not any(isinstance(d, ast.Name) and d.id == "njit" for d in decorators):
                continue
            seen += 1
            count = len(node.args.args) + len(node.args.kwonlyargs)
            assert count <= MAX_KERNEL_ARGUMENTS, f"{name}.{node.name} takes {count} arguments"
    assert seen > 20
