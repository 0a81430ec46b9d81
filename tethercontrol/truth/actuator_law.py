"""Actuators on the bead model (thrusters and reels): the design simulator's element
(``sim.actuation``: the rate-limited lag, with an acceleration limit the second-order element)
solved exactly over every interval in which the command u_c it receives is held
(``actuator_pieces``), so that the force is an exact function of time inside the bead model's
right-hand side (its integrators, Verlet included, need no extra states).

Over a held command each input's force is a sequence of pieces, one per regime of its element's
clips (a ramp, a parabola, exponentials); :meth:`ActuatorLaws.plan` cuts the interval where any
input's piece changes, and in each cut every input's law is its piece's ``LAW_PARAMETERS`` numbers
[t_0, p0, p1, p2, b1, mu1, b2, mu2]: w = p0 + p1 tau + p2 tau^2 + b1 exp(-mu1 tau) + b2 exp(-mu2 tau),
tau = t - t_0. An input without an actuator is its held command (p0 = u_c, the rest 0). Latencies
and impulse bits act on the commands before the element (``sim.actuation.Delivery``, shared with the
design simulator).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from tethercontrol.system.actuator_declarations import Actuator
from tethercontrol.truth.actuator_pieces import Curve, solve

LAW_PARAMETERS = 8  # t_0, p0, p1, p2, b1, mu1, b2, mu2


def law_expression(t: ca.SX, law: ca.SX) -> ca.SX:
    """The forces [N] at time ``t`` [s] of the laws ``law`` (``LAW_PARAMETERS`` per input, in
    the inputs' order; module docstring): a column, one per input."""
    count = law.numel() // LAW_PARAMETERS
    p = ca.reshape(law, LAW_PARAMETERS, count)
    start, p0, p1, p2, b1, mu1, b2, mu2 = (p[k, :].T for k in range(LAW_PARAMETERS))
    tau = t - start
    return p0 + tau * (p1 + tau * p2) + b1 * ca.exp(-mu1 * tau) + b2 * ca.exp(-mu2 * tau)


class ActuatorLaws:
    """The force each input's actuator gives (``forces``; ``rates``, the force's rate, is the
    second-order element's other state), advanced interval by interval under held commands (module
    docstring). Both start at rest: the held inputs and rate 0 before the run."""

    def __init__(self, actuators: tuple[Actuator, ...], input_names: tuple[str, ...], initial: np.ndarray):
        self.actuators = actuators
        self.rows = tuple(input_names.index(a.input) for a in actuators)
        self.lagged = np.zeros(len(input_names), bool)
        self.lagged[list(self.rows)] = True
        self.forces = np.array(initial, float)
        self.rates = np.zeros(len(input_names))
        self._pieces: list[list[tuple[float, Curve]]] = []

    def state(self) -> np.ndarray:
        """The design simulator's actuator states (``sim.actuation``): every actuator's force, in
        their order, then the rates of those with an acceleration limit."""
        limited = [row for row, a in zip(self.rows, self.actuators, strict=True) if a.acceleration_limit is not None]
        return np.concatenate([self.forces[list(self.rows)], self.rates[limited]])

    def plan(self, start: float, end: float, command: np.ndarray) -> list[tuple[float, float, np.ndarray]]:
        """The cuts (t_a, t_b, laws) of [``start``, ``end``] [s] under ``command`` [N] (one per
        input): in each, every input's law flattened input-major as ``law_expression`` reads it."""
        command = np.asarray(command, float)
        self._pieces = [[(start, Curve((float(u), 0.0, 0.0)))] for u in command]
        span = end - start
        for row, actuator in zip(self.rows, self.actuators, strict=True):
            pieces = solve(self.forces[row], self.rates[row], float(command[row]), actuator, span)
            self._pieces[row] = [(start + offset, curve) for offset, curve in pieces]
        cuts = sorted({t for pieces in self._pieces for t, _ in pieces if t < end} | {start})
        plan = []
        for t_a, t_b in zip(cuts, [*cuts[1:], end], strict=True):
            laws = [self._active(row, t_a) for row in range(len(command))]
            plan.append((t_a, t_b, np.concatenate([[t0, *curve.parameters] for t0, curve in laws])))
        return plan

    def _active(self, row: int, t: float) -> tuple[float, Curve]:
        """Input ``row``'s piece (its start [s], its curve) at ``t`` [s], of the plan made last."""
        pieces = self._pieces[row]
        return pieces[max(np.searchsorted([t0 for t0, _ in pieces], t, side="right") - 1, 0)]

    def at(self, t: np.ndarray, rate: bool = False) -> np.ndarray:
        """The forces [N] (``rate``: their rates [N/s]) at times ``t`` [s] (rows) of the plan made
        last (:meth:`plan`)."""
        t = np.asarray(t, float)
        columns = []
        for pieces in self._pieces:
            which = np.maximum(np.searchsorted([t0 for t0, _ in pieces], t, side="right") - 1, 0)
            values = np.empty(t.shape)
            for k, (start, curve) in enumerate(pieces):  # each piece once, on all its times
                inside = which == k
                if inside.any():
                    values[inside] = (curve.derivative() if rate else curve)(t[inside] - start)
            columns.append(values)
        return np.stack(columns, axis=-1)

    def advance(self, end: float) -> None:
        """The forces and rates at ``end`` [s] under the plan made last: where the next interval starts."""
        self.forces = self.at(np.array([end]))[0]
        self.rates = self.at(np.array([end]), rate=True)[0]
