"""Actuators in the nonlinear loop (``tc.simulate(..., actuators=)``, docs/sensors.md "Actuators").

Each :class:`~tethercontrol.system.actuator_declarations.Actuator` adds a state w, the force the
plant sees on its input, with

    w' = clip(omega (u_c - w), -rate_limit, rate_limit),

u_c the command (the controller's value, else the held input), omega the bandwidth [rad/s]. One with
an acceleration limit A adds its force's rate r too: w' = r,

    r' = clip(k (clip(omega (u_c - w), -rate_limit, rate_limit) - r), -A, A),   k = RATE_LOOP omega.

The DAE's state becomes x = [q; v; w; r] (w in the actuators' order, r in the order of those with an
acceleration limit); controllers, sensors and the result's coordinates see [q; v] only. w starts at
the input's held value at t = 0 and r at 0 (the actuator at rest before the run). The numbers are DAE
parameters [omega; rate; k; A], so a new bandwidth compiles nothing; a rate limit of None is +inf.

Latencies and impulse bits act on a sampled controller's held commands (:class:`Delivery`): the
command u_c the lag follows is the quantized value issued ``latency`` s earlier, and the simulator
restarts the integrator where a delayed value arrives.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from tethercontrol.errors import InputError
from tethercontrol.model.plant import Model
from tethercontrol.system.actuator_declarations import RATE_LOOP, Actuator


def lagged_rows(model: Model, actuators: tuple[Actuator, ...]) -> tuple[int, ...]:
    """Positions in ``model.input_names`` of the inputs the actuators drive, in their order."""
    return tuple(model.input_names.index(a.input) for a in actuators)


def accelerated(actuators: tuple[Actuator, ...]) -> tuple[int, ...]:
    """Positions among ``actuators`` of those with an acceleration limit (each has a rate state)."""
    return tuple(k for k, a in enumerate(actuators) if a.acceleration_limit is not None)


def actuator_parameters(actuators: tuple[Actuator, ...]) -> np.ndarray:
    """The DAE's actuator parameters [omega (rad/s); rate limit (N/s, inf where none); and for those
    with an acceleration limit, k = RATE_LOOP omega (rad/s); A (N/s^2)]."""
    rates = [np.inf if a.rate_limit is None else a.rate_limit for a in actuators]
    limited = [actuators[k] for k in accelerated(actuators)]
    loops = [RATE_LOOP * a.bandwidth for a in limited] + [a.acceleration_limit for a in limited]
    return np.array([a.bandwidth for a in actuators] + rates + loops, float)


def lag_rate(command, states, parameters, limited: tuple[int, ...] = ()):
    """[w'; r'] (module docstring) for columns ``command`` u_c (one per actuator), ``states`` [w; r]
    (CasADi or numpy), ``parameters`` [omega; rate; k; A] and ``limited`` (``accelerated``)."""
    count = command.shape[0] if isinstance(command, (ca.SX, ca.MX)) else np.asarray(command).size
    omega, rate = parameters[:count], parameters[count : 2 * count]
    symbolic = isinstance(command, (ca.SX, ca.MX))
    force = states[:count]
    if symbolic:
        wanted = ca.fmin(ca.fmax(omega * (command - force), -rate), rate)
    else:
        wanted = np.clip(omega * (np.asarray(command) - np.asarray(force)), -rate, rate)
    if not limited:
        return wanted
    size = len(limited)
    loop, limit = parameters[2 * count : 2 * count + size], parameters[2 * count + size :]
    r = states[count:]
    if symbolic:
        entries = ca.vertsplit(wanted)
        goal = ca.vertcat(*[entries[k] for k in limited])
        for j, k in enumerate(limited):
            entries[k] = r[j]
        return ca.vertcat(*entries, ca.fmin(ca.fmax(loop * (goal - r), -limit), limit))
    rates = np.array(wanted, float)
    goal = rates[list(limited)]
    rates[list(limited)] = np.asarray(r)
    return np.concatenate([rates, np.clip(loop * (goal - np.asarray(r)), -limit, limit)])


class Delivery:
    """The commands an actuator receives from a sampled controller: each actuator's impulse bit
    quantizes the controller's value at its sample (the remainder carried to the next sample), its
    latency delays it. ``active``: some actuator has either; else the held inputs pass as they are."""

    def __init__(self, model: Model, actuators: tuple[Actuator, ...], controller, sampled_rows, samples, initial):
        chosen = [(k, a) for k, a in enumerate(actuators) if a.latency > 0.0 or a.impulse_bit is not None]
        self.active = bool(chosen)
        sample_time = getattr(controller, "sample_time", None) if len(sampled_rows) else None
        if chosen and sample_time is None:
            k, a = chosen[0]
            field = "latency" if a.latency > 0.0 else "impulse_bit"
            kind = "a continuous controller" if controller is not None else "no controller"
            hint = (
                ": hold it at samples with tc.controllers.sampled(controller, model, sample_time)"
                if controller is not None
                else ""
            )
            raise InputError(f"actuators[{k}].{field}", f"needs a sampled controller (zero-order hold); the run has {kind}{hint}")
        for k, a in chosen:
            if a.impulse_bit is not None and model.input_names.index(a.input) not in sampled_rows:
                raise InputError(f"actuators[{k}].impulse_bit", f"{a.input!r} is not commanded by the sampled controller")
        self._period, self._samples = sample_time, np.asarray(samples, float)
        self._rows = [(model.input_names.index(a.input), a.latency, a.impulse_bit) for _, a in chosen]
        self._carried = np.zeros(len(chosen))  # the impulse [N s] each quantizer owes
        self._pending: dict[float, list[tuple[int, float]]] = {}  # arrival time -> (input row, value)
        self._plant = np.array(initial, float)  # what each actuator has received: the held inputs before the run

    def _arrival(self, t: float, lag: float) -> float:
        """t + lag [s], snapped to a sample time within 1e-9 of the period (k T + n T is not always (k + n) T)."""
        arrival = float(t + lag)
        if self._samples.size:
            near = self._samples[np.argmin(np.abs(self._samples - arrival))]
            if abs(near - arrival) <= 1e-9 * self._period:  # type: ignore[operator]
                return float(near)
        return arrival

    def instants(self, duration: float) -> set[float]:
        """The times [s] a delayed command arrives (each sample plus each latency, before ``duration``)."""
        delayed = {self._arrival(t, lag) for t in self._samples for _, lag, _ in self._rows if lag > 0.0}
        return {t for t in delayed if t < duration}

    def issue(self, t: float, held: np.ndarray) -> None:
        """The controller's inputs ``held`` [N] set at sample ``t`` [s]: quantized, then due at t + latency."""
        for j, (row, lag, bit) in enumerate(self._rows):
            value = float(held[row])
            if bit is not None:
                impulse = value * self._period + self._carried[j]  # type: ignore[operator]
                pulses = np.round(impulse / bit)  # half to even
                self._carried[j] = impulse - pulses * bit
                value = float(pulses * bit / self._period)  # type: ignore[operator]
            self._pending.setdefault(self._arrival(t, lag), []).append((row, value))

    def at(self, t: float, held: np.ndarray) -> np.ndarray:
        """The inputs [N] the actuators receive from ``t`` [s] on: ``held`` where nothing is delayed or
        quantized, else the latest value that has arrived (the held input before the first)."""
        if not self.active:
            return held
        plant = np.array(held, float)
        for row, _, _ in self._rows:
            plant[row] = self._plant[row]
        for row, value in self._pending.pop(float(t), []):
            plant[row] = value
        self._plant = plant
        return plant
