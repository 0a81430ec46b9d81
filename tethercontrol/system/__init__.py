"""The system layer: the validated description of a tethered system and everything that derives
or reads one. ``definition`` holds the types (bodies, tethers, orbit, initial conditions, crawlers,
:class:`TetheredSystem`), ``sensor_declarations`` the sensors a system declares and the names it
offers, ``actuator_declarations`` the lags of its actuators, ``perturbations`` J2 and the atmosphere, ``variants`` the systems derived from a system, ``files`` the system-file format,
``profiles`` the length laws, ``parameters`` the parameter vector of a structure and ``presets`` the
paper's systems (its tables in ``data/paper_tables.json``).
"""

from tethercontrol.system import presets
from tethercontrol.system.components import Body, Modes, Tether
from tethercontrol.system.definition import Crawler, InitialConditions, TetheredSystem
from tethercontrol.system.files import ConfigError, load_system, loads_system
from tethercontrol.system.orbit import Orbit
from tethercontrol.system.perturbations import Atmosphere, Perturbations
from tethercontrol.system.sensor_declarations import Sensor
from tethercontrol.system.validation import SystemDefinitionError
from tethercontrol.system.variants import (
    chain,
    crawling,
    ocp_system,
    passive_system,
    reference_system,
    segmented,
    transfer_system,
    without_crawler,
)

__all__ = [
    "Atmosphere",
    "Body",
    "ConfigError",
    "Crawler",
    "InitialConditions",
    "Modes",
    "Orbit",
    "Perturbations",
    "Sensor",
    "SystemDefinitionError",
    "Tether",
    "TetheredSystem",
    "chain",
    "crawling",
    "load_system",
    "loads_system",
    "ocp_system",
    "passive_system",
    "presets",
    "reference_system",
    "segmented",
    "transfer_system",
    "without_crawler",
]
