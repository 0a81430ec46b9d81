"""The simulation layer: the controller contract, the nonlinear simulator of the full model and its
result. ``simulator`` holds :func:`simulate`, :class:`SimulationResult` and the two controller kinds
(:class:`ContinuousController`, integrated inside the DAE, and :class:`SampledController`, a
zero-order hold); ``tilt`` the quasi-static tilt of a chain under the Coriolis force of reeling.
"""

from tethercontrol.sim.simulator import (
    ContinuousController,
    SampledController,
    SimulationError,
    SimulationResult,
    SlackTetherError,
    simulate,
)

__all__ = ["ContinuousController", "SampledController", "SimulationError", "SimulationResult", "SlackTetherError", "simulate"]
