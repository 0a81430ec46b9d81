"""The simulation layer: the nonlinear simulator of the full model (``simulator``: :func:`simulate`),
the controller contract (``contract``: :class:`ContinuousController`, integrated inside the DAE, and
:class:`SampledController`, a zero-order hold, and :class:`MeasuredController`, which is given
sensor readings instead of the state: ``measurement``), the result and its errors (``result``), what a run
records and the physical guards it checks (``recording``), the actuators' lags between commands and
the plant (``actuation``), and the quasi-static tilt of a chain whose inertia changes (``tilt``).
"""

from tethercontrol.sim.contract import ContinuousController, MeasuredController, SampledController
from tethercontrol.sim.result import SimulationError, SimulationResult, SlackTetherError
from tethercontrol.sim.simulator import simulate

__all__ = [
    "ContinuousController",
    "MeasuredController",
    "SampledController",
    "SimulationError",
    "SimulationResult",
    "SlackTetherError",
    "simulate",
]
