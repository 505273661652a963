"""No import cycle among hqp's modules, its built-in tasks and its benchmarks.

Every module under ``hqp/``, ``tasks/`` (installed as ``hqp_tasks``) and
``benchmarks/`` (``hqp_benchmarks``) is parsed with :mod:`ast`; the graph has
an edge a → b for each module-level import of b by a (relative imports
resolved; ``from package import name`` counts as an import of the submodule
``package.name`` when that is a module, else of ``package``; importing a
submodule imports its parent packages too, except the importer's own parent
packages, which Python has started importing before it). Imports under
``if TYPE_CHECKING:`` do not count. Imports inside functions count too
(:func:`test_no_import_cycle_through_function_level_imports`): a cycle hidden
by a function-level import is still a cycle; the ones the code defers on
purpose are listed in :data:`DEFERRED`, each with its reason.
"""

from __future__ import annotations

import ast
from pathlib import Path

from conftest import REPO

FOLDERS = {"hqp": "hqp", "tasks": "hqp_tasks", "benchmarks": "hqp_benchmarks"}

DEFERRED = {
    ("hqp.plugins", "hqp.filtering"): "the registry loads built-in plugins when first asked",
    ("hqp.plugins", "hqp.schemes.hqp"): "the registry loads built-in plugins when first asked",
    ("hqp.executors.native.run", "hqp.executors.reference.hqp"): "the native core's fallback",
    ("hqp_benchmarks.human", "hqp_benchmarks.human.cli"): "the command line loads on main()",
    ("hqp.executors.native.step", "hqp.executors.native.kinematics"):
        "the built-in task rows (hqp_tasks) load at the first fused step",
    ("hqp.collision", "hqp.executors.native.collision"):
        "the C++ self-collision rows (with the native kinematics) load when a task binds",
}
"""Function-level imports that close a cycle on purpose (edge → why); every other cycle,
through a function-level import or not, fails the function-level test below."""


def module_files() -> dict[str, Path]:
    """Dotted module name → file, for every module of the three packages."""
    modules = {}
    for folder, package in FOLDERS.items():
        for path in sorted((REPO / folder).rglob("*.py")):
            rel = path.relative_to(REPO / folder).with_suffix("")
            parts = [package, *rel.parts]
            if parts[-1] == "__init__":
                parts = parts[:-1]
            modules[".".join(parts)] = path
    return modules


def _module_level(body):
    """Statements run at import: the body, into if/try/with blocks, not TYPE_CHECKING."""
    for node in body:
        if isinstance(node, ast.If):
            test = node.test
            name = getattr(test, "id", None) or getattr(test, "attr", None)
            if name != "TYPE_CHECKING":
                yield from _module_level(node.body)
            yield from _module_level(node.orelse)
        elif isinstance(node, ast.Try):
            for block in (node.body, node.orelse, node.finalbody,
                          *[h.body for h in node.handlers]):
                yield from _module_level(block)
        elif isinstance(node, ast.With):
            yield from _module_level(node.body)
        else:
            yield node


def _everywhere(body):
    """Every import statement: at module level and inside functions and classes."""
    for node in _module_level(body):
        yield node
        if not isinstance(node, (ast.Import, ast.ImportFrom)):
            yield from (n for n in ast.walk(node) if isinstance(n, (ast.Import, ast.ImportFrom)))


def import_graph(*, functions: bool = False) -> dict[str, set[str]]:
    """Module → the project modules it imports at module level (and in functions, with
    ``functions``)."""
    statements = _everywhere if functions else _module_level
    modules = module_files()
    graph: dict[str, set[str]] = {name: set() for name in modules}

    def add(src: str, target: str) -> None:
        # importing a.b.c runs a, a.b and a.b.c; the importer's own parent
        # packages are already being imported (Python runs them first): no edge
        parts = target.split(".")
        for k in range(1, len(parts) + 1):
            name = ".".join(parts[:k])
            if name in modules and name != src and not src.startswith(name + "."):
                graph[src].add(name)

    for name, path in modules.items():
        is_package = path.name == "__init__.py"
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in statements(tree.body):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    add(name, alias.name)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = name.split(".") if is_package else name.split(".")[:-1]
                    base = base[:len(base) - (node.level - 1)]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                add(name, target)
                for alias in node.names:
                    sub = f"{target}.{alias.name}"
                    if sub in modules:
                        add(name, sub)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the graph as [a, b, ..., a], or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_graph_sees_the_packages():
    """The parser finds the three packages and resolves relative imports."""
    graph = import_graph()
    assert {"hqp", "hqp.qp.base", "hqp_tasks.translation",
            "hqp_benchmarks.paper.report"} <= set(graph)
    assert "hqp_tasks._frame" in graph["hqp_tasks.translation"]
    assert "hqp_benchmarks.paper.outcome" in graph["hqp_benchmarks.paper.report"]


def test_find_cycle_reports_one():
    """The cycle finder returns the cycle it finds."""
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle():
    """Module-level imports between the project's modules form no cycle."""
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_no_import_cycle_through_function_level_imports():
    """Counting imports inside functions too, the only cycles are those :data:`DEFERRED`
    lists (each edge of it still exists: the list does not outlive the code)."""
    graph = import_graph(functions=True)
    for (a, b), why in DEFERRED.items():
        assert b in graph[a], f"DEFERRED lists {a} -> {b} ({why}), which no longer exists"
        graph[a].discard(b)
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle (counting function-level imports): " + " -> ".join(cycle)


def test_function_level_imports_are_seen():
    """An import inside a function is an edge of the full graph, not of the module-level one."""
    path = "hqp.executors.backend_path"  # the native core's fallback, imported when needed
    assert path in import_graph(functions=True)["hqp.executors.native.run"]
    assert path not in import_graph()["hqp.executors.native.run"]
