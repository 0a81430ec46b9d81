"""Griffe extension for the API reference (mkdocs.yml), two jobs:

* In a source checkout ``controllers/`` sits beside ``tethercontrol/`` and is served as
  ``tethercontrol.controllers`` by an import hook (an installed copy has it inside, by setuptools'
  package-dir). Griffe reads the source without importing it, so ``controllers/`` is loaded here
  and attached to the package under that name.
* The docstrings cite other objects in Sphinx roles (``:func:`rupp```). A role whose target is
  rendered in the reference becomes a cross-reference; any other becomes inline code.
"""

from __future__ import annotations

import re
from pathlib import Path

import griffe

ROLE = re.compile(r":(?:func|class|meth|attr|data|mod|exc):`~?([\w.]+)`")
API_PAGES = Path(__file__).resolve().parents[1] / "api"


def rendered_modules() -> set[str]:
    """Modules whose members the API pages render (``::: module`` without ``members: false``)."""
    modules = set()
    for page in API_PAGES.glob("*.md"):
        blocks = re.findall(r"^::: ([\w.]+)\n((?:[ \t]+.*\n)*)", page.read_text(encoding="utf-8"), flags=re.MULTILINE)
        modules |= {name for name, options in blocks if "members: false" not in options}
    return modules


class CheckoutControllers(griffe.Extension):
    def on_package(self, *, pkg: griffe.Module, loader: griffe.GriffeLoader, **kwargs) -> None:
        if pkg.name != "tethercontrol":
            return
        if "controllers" not in pkg.members:
            folder = Path(pkg.filepath).parent.parent / "controllers"
            controllers = loader.load(folder, submodules=True)
            loader.modules_collection.del_member(controllers.name)  # known only as tethercontrol.controllers
            pkg.set_member("controllers", controllers)
        modules = rendered_modules()
        for obj in _objects(pkg):
            if obj.docstring is not None:
                obj.docstring.value = ROLE.sub(
                    lambda match, obj=obj: _reference(obj, match.group(1), modules), obj.docstring.value
                )


def _objects(obj: griffe.Object):
    yield obj
    for member in obj.members.values():
        if not member.is_alias:
            yield from _objects(member)


def _reference(scope: griffe.Object, name: str, modules: set[str]) -> str:
    """``[`name`][target]`` where ``name`` (as seen from ``scope``) is rendered, else `` `name` ``."""
    target = _target(scope, name)
    rendered = (
        target is not None
        and target.docstring is not None
        and not any(part.startswith("_") for part in target.path.split("."))
        and (target.path in modules or target.module.path in modules)
    )
    label = name.rsplit(".", 1)[-1] if name.startswith("tethercontrol.") else name
    return f"[`{label}`][{target.path}]" if rendered else f"`{label}`"


def _target(scope: griffe.Object, name: str) -> griffe.Object | None:
    """The object that ``name`` denotes in ``scope``, through imports; None if it is not found."""
    head, _, rest = name.partition(".")
    try:
        path = name if head == "tethercontrol" else scope.resolve(head) + (f".{rest}" if rest else "")
        for _ in range(10):  # follow import chains
            found = scope.modules_collection.get_member(path)
            if not found.is_alias:
                return found
            path = found.target_path
    except (KeyError, ValueError, griffe.NameResolutionError, griffe.AliasResolutionError, griffe.CyclicAliasError):
        return None
    return None
