"""tethercontrol: control design for N-body tethered satellite systems.

The plant follows the general formulation of the reference paper (N point bodies joined by elastic,
massive tethers; 3-D librations; assumed-mode vibration; variable length; Keplerian orbit).
"""

from . import presets
from .config import ConfigError, load_system, loads_system
from .equilibrium import Equilibrium, EquilibriumError, equilibrium
from .linear import LinearModel, linearize, linearize_at
from .modal import ModalResult, Mode, modal_analysis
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

__all__ = [
    "ContinuousController",
    "SampledController",
    "SimulationError",
    "SimulationResult",
    "SlackTetherError",
    "simulate",
    "ConfigError",
    "Equilibrium",
    "EquilibriumError",
    "LinearModel",
    "ModalResult",
    "Mode",
    "equilibrium",
    "linearize",
    "linearize_at",
    "modal_analysis",
    "Body",
    "InitialConditions",
    "Model",
    "Modes",
    "Orbit",
    "SystemDefinitionError",
    "Tether",
    "TetheredSystem",
    "chain",
    "load_system",
    "loads_system",
    "presets",
    "segmented",
]
__version__ = "0.1.0"
