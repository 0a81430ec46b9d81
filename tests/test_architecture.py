"""Imports flow down only: docs/architecture.md places every module on a floor, and no module imports
one of a higher floor (imports inside functions included, ``if TYPE_CHECKING:`` blocks excluded)."""

import ast
import re
from pathlib import Path

from .test_import_cycles import _imports, _modules

ROOT = Path(__file__).resolve().parents[1]
ROW = re.compile(r"^\| (\d+) \| (\w+) \| (.+) \|$")


def floors() -> dict[str, tuple[int, str]]:
    """Module pattern (relative to ``tethercontrol``) -> (floor, layer), from the page's table."""
    placed = {}
    for line in (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8").splitlines():
        match = ROW.match(line)
        if match:
            for pattern in re.findall(r"`([\w.*]+)`", match.group(3)):
                placed[pattern] = (int(match.group(1)), match.group(2))
    return placed


def floor_of(module: str, placed: dict[str, tuple[int, str]]) -> tuple[int, str] | None:
    """The floor of a dotted module name: its own row, else the ``name.*`` row of the nearest package
    that holds it (a package's ``__init__`` included)."""
    name = "tethercontrol" if module == "tethercontrol" else module.removeprefix("tethercontrol.")
    if name in placed:
        return placed[name]
    parts = name.split(".")
    for end in range(len(parts), 0, -1):
        if ".".join(parts[:end]) + ".*" in placed:
            return placed[".".join(parts[:end]) + ".*"]
    return None


def test_the_table_is_read():
    placed = floors()
    assert placed["errors"] == (0, "foundation") and floor_of("tethercontrol.cli.arguments", placed) == (10, "interface")
    assert floor_of("tethercontrol.controllers.linear_quadratic", placed) == (6, "controllers")
    assert floor_of("tethercontrol.cases.circular", placed) == (8, "cases")
    assert floor_of("tethercontrol.sweeps", placed) == (9, "sweeps")  # a package's __init__ is on its floor


def test_every_module_is_placed_on_a_floor():
    placed = floors()
    unplaced = sorted(m for m in _modules() if floor_of(m, placed) is None)
    assert not unplaced, f"place these modules in docs/architecture.md's table: {unplaced}"


def test_imports_flow_down_only():
    placed = floors()
    modules = _modules()
    upward = []
    for name, path in modules.items():
        own = floor_of(name, placed)
        for target in _imports(name, path, modules):
            theirs = floor_of(target, placed)
            if own and theirs and theirs[0] > own[0]:
                upward.append(f"{name} ({own[1]}) imports {target} ({theirs[1]})")
    assert not upward, "imports that go up a floor: " + "; ".join(sorted(upward))


MAX_LINES = 480  # "about 450 lines" (issue 22): a module longer than that says why at its top
LENGTH_REASON = "Length:"


def test_no_module_is_long_without_a_reason_at_its_top():
    long = []
    for name, path in _modules().items():
        text = path.read_text(encoding="utf-8")
        lines = text.count("\n")
        docstring = ast.get_docstring(ast.parse(text)) or ""
        if lines > MAX_LINES and LENGTH_REASON not in docstring:
            long.append(f"{name} ({lines} lines)")
    assert not long, f"split these modules or give the reason in their docstring ({LENGTH_REASON} ...): {long}"
