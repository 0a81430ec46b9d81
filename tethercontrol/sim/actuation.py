"""Actuator lags in the nonlinear loop (``tc.simulate(..., actuators=)``, docs/sensors.md "Actuators").

Each :class:`~tethercontrol.system.actuator_declarations.Actuator` adds a state w, the force the
plant sees on its input, with

    w' = clip(omega (u_c - w), -rate_limit, rate_limit),

u_c the command (the controller's value, else the held input), omega the bandwidth [rad/s]. The
DAE's state becomes x = [q; v; w] (w in the actuators' order); controllers, sensors and the result's
coordinates see [q; v] only. w starts at the input's held value at t = 0 (the actuator at rest
before the run). The numbers (omega, rate limits) are DAE parameters [omega; rate], so a new
bandwidth compiles nothing; a rate limit of None is +inf.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from tethercontrol.model.plant import Model
from tethercontrol.system.actuator_declarations import Actuator


def lagged_rows(model: Model, actuators: tuple[Actuator, ...]) -> tuple[int, ...]:
    """Positions in ``model.input_names`` of the inputs the actuators drive, in their order."""
    return tuple(model.input_names.index(a.input) for a in actuators)


def actuator_parameters(actuators: tuple[Actuator, ...]) -> np.ndarray:
    """The DAE's actuator parameters [omega (rad/s); rate limit (N/s, inf where none)]."""
    rates = [np.inf if a.rate_limit is None else a.rate_limit for a in actuators]
    return np.array([a.bandwidth for a in actuators] + rates, float)


def lag_rate(command, force, parameters):
    """w' = clip(omega (u_c - w), -rate, rate) for columns ``command`` u_c and ``force`` w (CasADi or
    numpy) and ``parameters`` [omega; rate]."""
    count = parameters.shape[0] // 2
    omega, rate = parameters[:count], parameters[count:]
    if isinstance(command, (ca.SX, ca.MX)):
        return ca.fmin(ca.fmax(omega * (command - force), -rate), rate)
    return np.clip(omega * (np.asarray(command) - np.asarray(force)), -rate, rate)
