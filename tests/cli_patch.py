"""Replace a name in every module of the command line that uses it (the commands live in several
modules of ``tethercontrol.cli``, each binding the library names it imports)."""

import importlib
import pkgutil

import tethercontrol.cli


def patch_cli(monkeypatch, name: str, value) -> None:
    """``monkeypatch.setattr`` of ``name`` in each ``tethercontrol.cli`` module that has it (at least one)."""
    modules = [tethercontrol.cli] + [
        importlib.import_module(f"tethercontrol.cli.{info.name}")
        for info in pkgutil.iter_modules(tethercontrol.cli.__path__)
        if info.name != "__main__"  # running it would run the command
    ]
    patched = [m for m in modules if hasattr(m, name)]
    assert patched, f"no module of the command line uses {name}"
    for module in patched:
        monkeypatch.setattr(module, name, value)
