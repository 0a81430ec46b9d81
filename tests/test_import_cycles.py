"""No module of tethercontrol (nor of tethercontrol.controllers, served from controllers/) imports a
module that imports it back, directly or through others: the graph of imports between the package's
modules, read with ``ast`` (imports inside functions included, ``if TYPE_CHECKING:`` blocks excluded:
they never run), has no cycle."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {"tethercontrol": ROOT / "tethercontrol", "tethercontrol.controllers": ROOT / "controllers"}


def _modules() -> dict[str, Path]:
    """Dotted name -> source file of every module of the package, in every folder (subpackages such as
    ``tethercontrol.sweeps`` included)."""
    modules = {}
    for package, folder in PACKAGES.items():
        for path in sorted(folder.rglob("*.py")):
            parts = [package, *path.relative_to(folder).with_suffix("").parts]
            if parts[-1] == "__init__":
                parts.pop()
            modules[".".join(parts)] = path
    return modules


def _runtime_nodes(tree: ast.AST):
    """Every node except those under ``if TYPE_CHECKING:``."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            stack.extend(node.orelse)
            continue
        yield node
        stack.extend(ast.iter_child_nodes(node))


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The package's modules that ``name`` imports (``from . import x`` counts as importing module x
    when x is a module, else the package itself)."""
    package = name if path.stem == "__init__" else name.rpartition(".")[0]
    found = set()
    for node in _runtime_nodes(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base for alias in node.names]
        else:
            continue
        found.update(t for t in targets if t in modules and t != name)
    return found


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle per strongly connected component with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    components = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for nxt in sorted(graph[node]):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                components.append(component)

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return [_path_through(graph, set(component)) for component in components]


def _path_through(graph: dict[str, set[str]], component: set[str]) -> list[str]:
    """A closed path a -> ... -> a inside a strongly connected component, to name in the failure."""
    start = min(component)
    path, seen, node = [start], {start}, start
    while True:
        node = min(n for n in graph[node] if n in component)
        path.append(node)
        if node in seen:
            return path[path.index(node) :]
        seen.add(node)


def test_the_import_graph_is_read():
    modules = _modules()
    graph = {name: _imports(name, path, modules) for name, path in modules.items()}
    # Spot checks that absolute and in-function imports are all seen.
    assert "tethercontrol.system.definition" in graph["tethercontrol.system.files"]
    assert "tethercontrol.analysis.mode_kinds" in graph["tethercontrol.analysis.linear"]
    assert "tethercontrol.analysis.linear" in graph["tethercontrol.controllers.linear_quadratic"]
    assert "tethercontrol.dispatch" in graph["tethercontrol.cli.simulation_commands"]  # imported inside simulate_command
    assert "tethercontrol.sweeps.spec" in graph["tethercontrol.sweeps.engine"]  # a subpackage's modules too


def test_a_cycle_is_found_and_named():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(graph) == [["a", "b", "c", "a"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycles():
    modules = _modules()
    graph = {name: _imports(name, path, modules) for name, path in modules.items()}
    cycles = _cycles(graph)
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(cycle) for cycle in cycles)
