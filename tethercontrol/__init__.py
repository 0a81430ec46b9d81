"""tethercontrol: control design for N-body tethered satellite systems.

The plant follows the general formulation of Keshmiri, Misra and Modi (J. Guidance, Control, and
Dynamics 19(1), 1996): N point bodies joined by elastic, massive tethers; 3-D librations;
assumed-mode vibration; variable length; Keplerian orbit. Conventions: docs/conventions.md.

Importing the package loads the model core (system files, the CasADi model, the equilibrium, the
simulator). The analysis and control modules (linearisation, modal analysis, plotting, controllers) and
their dependencies (python-control, scipy, cvxpy, matplotlib, pandas) load on first use, so that
``import tethercontrol`` stays fast (benchmarks/import_time.py).
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
from pathlib import Path

from . import errors, paths, presets
from .config import ConfigError, load_system, loads_system
from .equilibrium import Equilibrium, EquilibriumError, equilibrium
from .errors import InputError, SolverError, TetherControlError
from .model import Model
from .simulate import ContinuousController, SampledController, SimulationError, SimulationResult, SlackTetherError, simulate
from .system import (
    Body,
    InitialConditions,
    Modes,
    Orbit,
    SystemDefinitionError,
    Tether,
    TetheredSystem,
    chain,
    segmented,
)
from .version import PACKAGE_VERSION

__version__ = PACKAGE_VERSION


class _CheckoutControllers(importlib.abc.MetaPathFinder):
    """Finds ``tethercontrol.controllers`` in a source checkout, where ``controllers/`` sits beside
    this package (an installed copy has it inside, by setuptools' package-dir)."""

    def __init__(self, folder: Path):
        self.folder = folder

    def find_spec(self, fullname, path, target=None):  # noqa: ARG002 (the MetaPathFinder signature)
        if fullname != f"{__name__}.controllers":
            return None
        return importlib.util.spec_from_file_location(
            fullname, self.folder / "__init__.py", submodule_search_locations=[str(self.folder)]
        )


def _find_checkout_controllers() -> None:
    here = Path(__file__).resolve().parent
    beside = here.parent / "controllers"
    if not (here / "controllers").is_dir() and (beside / "__init__.py").is_file():
        # First in line, so that an editable install of another checkout cannot serve its own copy.
        sys.meta_path.insert(0, _CheckoutControllers(beside))


_find_checkout_controllers()

# Loaded on first access (PEP 562): name -> module that defines it.
_LAZY = {
    "LinearModel": "linear",
    "linearize": "linear",
    "linearize_at": "linear",
    "ModalResult": "modal",
    "Mode": "modal",
    "modal_analysis": "modal",
    "sweep": "sweeps",
    "load_sweep": "sweeps",
    "read_sweep": "sweeps",
    "SweepResult": "sweeps",
    "crawling": "crawlers",
    "periodic_orbit": "periodic",
    "periodic_branch": "periodic",
    "PeriodicOrbit": "periodic",
    "PeriodicOrbitError": "periodic",
    "Branch": "periodic",
    "BranchPoint": "periodic",
    "floquet": "floquet_analysis",
    "FloquetResult": "floquet_analysis",
    "Multiplier": "floquet_analysis",
    "Sensor": "sensors",
    "with_sensors": "sensors",
    "output_model": "sensors",
    "observability": "observation",
}
# A module that shares its name with a function (simulate) is imported eagerly above: importing a
# submodule binds it as an attribute of the package, which would hide a lazily loaded function.
_LAZY_MODULES = ("controllers", "linear", "modal", "plotting", "sensors", "sweeps", "truth")


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    if name in _LAZY_MODULES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | set(_LAZY_MODULES))


__all__ = [
    "Body",
    "ConfigError",
    "Equilibrium",
    "EquilibriumError",
    "InitialConditions",
    "InputError",
    "SolverError",
    "TetherControlError",
    "errors",
    "paths",
    "Model",
    "Modes",
    "Orbit",
    "SystemDefinitionError",
    "Tether",
    "TetheredSystem",
    "chain",
    "ContinuousController",
    "SampledController",
    "SimulationError",
    "SimulationResult",
    "SlackTetherError",
    "simulate",
    "equilibrium",
    "load_system",
    "loads_system",
    "presets",
    "segmented",
    *_LAZY,
]
