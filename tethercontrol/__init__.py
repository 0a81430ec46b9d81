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

from tethercontrol import errors, paths
from tethercontrol.analysis.equilibrium import Equilibrium, EquilibriumError, equilibrium
from tethercontrol.dispatch import simulate
from tethercontrol.errors import InputError, SolverError, TetherControlError
from tethercontrol.model.plant import Model
from tethercontrol.sim.contract import ContinuousController, MeasuredController, SampledController
from tethercontrol.sim.result import SimulationError, SimulationResult, SlackTetherError
from tethercontrol.system import presets
from tethercontrol.system.components import Body, Modes, Tether
from tethercontrol.system.definition import InitialConditions, TetheredSystem
from tethercontrol.system.files import ConfigError, load_system, loads_system
from tethercontrol.system.orbit import Orbit
from tethercontrol.system.validation import SystemDefinitionError
from tethercontrol.system.variants import chain, crawling, segmented
from tethercontrol.version import PACKAGE_VERSION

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

# Loaded on first access (PEP 562): name -> module that defines it (relative to the package).
_LAZY = {
    "LinearModel": "analysis.linear",
    "linearize": "analysis.linear",
    "linearize_at": "analysis.linear",
    "ModalResult": "analysis.modal",
    "Mode": "analysis.modal",
    "modal_analysis": "analysis.modal",
    "sweep": "sweeps",
    "load_sweep": "sweeps",
    "read_sweep": "sweeps",
    "SweepResult": "sweeps",
    "periodic_orbit": "analysis.periodic",
    "periodic_branch": "analysis.periodic",
    "PeriodicOrbit": "analysis.periodic_results",
    "PeriodicOrbitError": "analysis.periodic_results",
    "Branch": "analysis.periodic_results",
    "BranchPoint": "analysis.periodic_results",
    "floquet": "analysis.floquet",
    "FloquetResult": "analysis.floquet",
    "Multiplier": "analysis.floquet",
    "Sensor": "system.sensor_declarations",
    "Actuator": "system.actuator_declarations",
    "Perturbations": "system.perturbations",
    "Atmosphere": "system.perturbations",
    "actuated_loop": "analysis.actuation",
    "with_sensors": "analysis.sensors",
    "output_model": "analysis.sensors",
    "observability": "analysis.observation",
    "design_lqr": "workflows",
    "LQRStudy": "workflows",
}
# Modules reached as attributes (tc.linear, tc.controllers, ...): attribute -> module.
_LAZY_MODULES = {
    "analysis": "analysis",
    "cases": "cases",
    "controllers": "controllers",
    "linear": "analysis.linear",
    "modal": "analysis.modal",
    "plotting": "analysis.plotting",
    "sensors": "analysis.sensors",
    "sweeps": "sweeps",
    "truth": "truth",
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    if name in _LAZY_MODULES:
        return importlib.import_module(f".{_LAZY_MODULES[name]}", __name__)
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
    "crawling",
    "ContinuousController",
    "SampledController",
    "MeasuredController",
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
