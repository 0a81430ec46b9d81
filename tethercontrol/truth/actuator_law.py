"""Actuators on the bead model (thrusters and reels): the design simulator's lag and rate limit
(``sim.actuation``), w' = clip(omega (u_c - w), -R, R), solved in closed form over every interval in
which the command u_c it receives is held, so that the force is an exact function of time inside the
bead model's right-hand side (its integrators, Verlet included, need no extra states).

From w_0 at t_0, with e_0 = u_c - w_0: where omega |e_0| > R the force first ramps at the limit,
w = w_0 + sign(e_0) R tau, until tau_r = (|e_0| - R / omega) / R, when the lag's own rate has fallen
to R; from then on (from tau = 0 where omega |e_0| <= R) w = u_c - e exp(-omega (tau - tau_r)), with
e = sign(e_0) R / omega after a ramp (else e_0). tau = t - t_0. Each input's law is seven
numbers [t_0, tau_r, w_0, ramp rate, u_c, e, omega]; an input without an actuator has tau_r = e =
omega = 0 and so w = u_c, the held input.

An acceleration limit (the second-order element) has no such closed form and is refused on the
beads, naming ``actuators[k].acceleration_limit``; latencies and impulse bits act on the commands
before the lag (``sim.actuation.Delivery``, shared with the design simulator).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from tethercontrol.errors import InputError
from tethercontrol.system.actuator_declarations import Actuator

LAW_PARAMETERS = 7  # t_0, tau_r, w_0, ramp rate, u_c, e, omega


def law_expression(t: ca.SX, law: ca.SX) -> ca.SX:
    """The forces [N] at time ``t`` [s] of the laws ``law`` (``LAW_PARAMETERS`` per input, in
    the inputs' order; module docstring): a column, one per input."""
    count = law.numel() // LAW_PARAMETERS
    p = ca.reshape(law, LAW_PARAMETERS, count)
    start, ramp_end, w0, ramp, command, error, omega = (p[k, :].T for k in range(LAW_PARAMETERS))
    tau = t - start
    settling = command - error * ca.exp(-omega * ca.fmax(tau - ramp_end, 0.0))  # no overflow during a ramp
    return ca.if_else(tau < ramp_end, w0 + ramp * tau, settling)


class ActuatorLaws:
    """The force each input's actuator gives (``forces``), advanced interval by interval under held
    commands (module docstring)."""

    def __init__(self, actuators: tuple[Actuator, ...], input_names: tuple[str, ...], initial: np.ndarray):
        for k, actuator in enumerate(actuators):
            if actuator.acceleration_limit is not None:
                raise InputError(
                    f"actuators[{k}].acceleration_limit",
                    "the bead model's actuators are lags with rate limits (no closed form for the second-order element)",
                )
        count = len(input_names)
        self.omega, self.rate = np.zeros(count), np.full(count, np.inf)
        for actuator in actuators:
            row = input_names.index(actuator.input)
            self.omega[row] = actuator.bandwidth
            self.rate[row] = np.inf if actuator.rate_limit is None else actuator.rate_limit
        self.lagged = self.omega > 0.0
        self.forces = np.array(initial, float)  # the actuators at rest at the held inputs before the run

    def law(self, start: float, command: np.ndarray) -> np.ndarray:
        """The laws from ``start`` [s] of the forces under ``command`` [N] (one per input), flattened
        input-major as ``law_expression`` reads them."""
        command = np.asarray(command, float)
        error0 = np.where(self.lagged, command - self.forces, 0.0)
        ramped = self.lagged & (self.omega * np.abs(error0) > self.rate)
        limit = np.where(ramped, self.rate, 1.0)  # finite wherever it is used
        omega = np.where(self.lagged, self.omega, 1.0)
        ramp_end = np.where(ramped, (np.abs(error0) - limit / omega) / limit, 0.0)
        ramp = np.where(ramped, np.sign(error0) * limit, 0.0)
        error = np.where(ramped, ramp / omega, error0)
        w0 = np.where(self.lagged, self.forces, command)
        columns = [np.full(len(command), start), ramp_end, w0, ramp, command, error, self.omega]
        self._last = columns
        return np.stack(columns).T.ravel()

    def at(self, t: np.ndarray) -> np.ndarray:
        """The forces [N] at times ``t`` [s] (rows) of the laws made last (:meth:`law`)."""
        start, ramp_end, w0, ramp, command, error, omega = self._last
        tau = np.asarray(t, float)[:, None] - start
        settling = command - error * np.exp(-omega * np.maximum(tau - ramp_end, 0.0))
        return np.where(tau < ramp_end, w0 + ramp * tau, settling)

    def advance(self, end: float) -> None:
        """The forces at ``end`` [s] under the laws made last: where the next interval starts."""
        self.forces = self.at(np.array([end]))[0]
