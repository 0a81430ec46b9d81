"""Sensors as named outputs of the model: y = h(x, u, t) from the same CasADi model (docs/sensors.md).

Every sensor is one scalar output of the nonlinear model, x = [q; qdot] (model order, SI), u the
absolute inputs [N], frames orbital (docs/conventions.md):

* ``tension_j_lower`` / ``tension_j_upper`` [N]: tether j's tension at its lower (s = 0) / upper
  (s = 1) end, ``Model.tether_tension`` with q'' = M^-1 f(q, q', u) (the strain tension of an
  elastic tether, the constraint force of a rigid one);
* ``reel_length_j`` [m], ``reel_rate_j`` [m/s]: tether j's unstretched length and its rate (tethers
  whose length is a degree of freedom or prescribed, ``length_control`` other than ``fixed``);
* ``position_i_x|y|z`` [m]: body i relative to the centre of mass, orbital frame;
* ``relative_i_k_x|y|z`` [m]: body i relative to body k (a relative GPS), orbital frame;
* ``specific_force_i_x|y|z`` [m/s^2]: what an accelerometer on body i reads, its acceleration less
  gravity, orbital frame: rho'' + 2 Omega x rho' + Omega' x rho + Omega x (Omega x rho) - alpha0
  diag(2, -1, -1) rho + F / M, rho = ``position_i`` (derivatives in the orbital frame,
  q'' = M^-1 f(q, q', u)), Omega = nu' Z, the model's own gravity gradient alpha0 = mu / R^3 and the
  thrusts' resultant F over the system's mass M (the centre of mass's own acceleration less gravity,
  which its prescribed orbit leaves out). m_i times it is the model's non-gravitational force on the
  body: the tethers' pull and its thrust (the perturbations' drag is not in it);
* ``crawler_i`` [m]: the distance crawler body i has travelled towards body i + 1 (its odometer),
  l_i-1(q, t) - l_i-1(0);
* ``los_theta_j`` / ``los_phi_j`` [rad]: the direction angles of tether j's chord (body j to body
  j + 1) as a line of sight sees them, atan2(d_y, d_x) and atan2(d_z, |(d_x, d_y)|).

:func:`output_model` returns h as a CasADi Function; :func:`with_sensors` gives a LinearModel whose C
and D are the exact Jacobians of h at the operating point (Eq. 31's output equation) with
``output_names`` the sensor names. A :class:`Sensor` adds what the measurement chain does: white noise
(standard deviation), a bias, a sample period and a latency; it is declared with the system
(``tethercontrol.system.sensor_declarations``, re-exported here), as are the names a system offers.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import casadi as ca
import numpy as np

from tethercontrol import checks
from tethercontrol.analysis.linear import LinearModel
from tethercontrol.errors import InputError
from tethercontrol.model.plant import Model
from tethercontrol.model.rigid_tension import rigid_tethers
from tethercontrol.system.sensor_declarations import Sensor, available_sensors, parse_sensor_name

__all__ = ["Sensor", "nominal_inputs", "output_model", "sensor_names", "sensor_values", "with_sensors"]


def sensor_names(model: Model) -> tuple[str, ...]:
    """Every sensor name the model offers (module docstring), tethers then bodies.

    Parameters
    ----------
    model
        The nonlinear model.

    Returns
    -------
    tuple of str
        ``tension_j_lower``, ``tension_j_upper``, (``reel_length_j``, ``reel_rate_j``), ``los_theta_j``,
        ``los_phi_j`` per tether, then ``position_i_x|y|z`` per body.
    """
    return available_sensors(model.system)


def _as_sensors(sensors: object, model: Model, field: str = "sensors") -> tuple[Sensor, ...]:
    """``sensors`` (names or :class:`Sensor`, mixed) as Sensors, each a distinct name of the model."""
    if isinstance(sensors, (str, Sensor)) or not isinstance(sensors, Sequence):
        raise InputError(field, f"must be a list of sensor names or Sensors (got {sensors!r:.80})")
    chosen = tuple(
        s if isinstance(s, Sensor) else Sensor(s) if isinstance(s, str) and parse_sensor_name(s) else s for s in sensors
    )
    names = [s.name if isinstance(s, Sensor) else s for s in chosen]
    checks.names(names, field, sensor_names(model), what="sensor")
    return chosen  # type: ignore[return-value]


def _specific_force(model: Model, i: int, x, a, u, t):
    """Body i's (0-based) acceleration less gravity in the orbital frame (module docstring)."""
    n = model.n_q
    system = model.system
    mass = sum(b.mass for b in system.bodies) + sum(tether.density * tether.length for tether in system.tethers)
    thrust = [
        [u[k] for k, name in enumerate(model.input_names) if name.startswith("thrust_") and name.endswith(axis)] for axis in "xyz"
    ]
    resultant = ca.vertcat(*[ca.sum1(ca.vertcat(*column)) if column else 0.0 for column in thrust]) / mass
    v = x[n:]
    rho = model.body_positions(x[:n], t)[:, i]
    rate, alpha0, _ = model.orbit(t)
    spin = ca.vertcat(0.0, 0.0, rate)
    spin_rate = ca.vertcat(0.0, 0.0, ca.jacobian(rate, t))
    # d/dt along the motion: x = [q; v] and t are the symbols, x' = [v; a]
    velocity = ca.jtimes(rho, ca.vertcat(x, t), ca.vertcat(v, ca.MX.zeros(n), 1.0))
    acceleration = ca.jtimes(velocity, ca.vertcat(x, t), ca.vertcat(v, a, 1.0))
    relative = acceleration + 2.0 * ca.cross(spin, velocity) + ca.cross(spin_rate, rho) + ca.cross(spin, ca.cross(spin, rho))
    return relative - alpha0 * ca.vertcat(2.0 * rho[0], -rho[1], -rho[2]) + resultant


def _output(model: Model, name: str, x, a, u, t, c):
    """The MX expression of one sensor at the symbols x, u, t, c (q'' = a; names checked before)."""
    kind, number, rest = parse_sensor_name(name)  # type: ignore[misc]
    n = model.n_q
    q, v = x[:n], x[n:]
    if kind == "specific_force":
        return _specific_force(model, number - 1, x, a, u, t)["xyz".index(rest)]
    if kind == "crawler":
        return model.lengths(q, t)[number - 2] - model.system.tethers[number - 2].length
    if kind == "tension":
        # An elastic tether's tension is its strain (q alone); a rigid one's the constraint force (q'').
        rigid = number - 1 in rigid_tethers(model.structure)
        row = (model.tether_tension(q, v, a, u, t, c) if rigid else model.tension(q, t))[number - 1, :]
        return row[0] if rest == "lower" else row[row.numel() - 1]
    if kind == "reel_length":
        return model.lengths(q, t)[number - 1]
    if kind == "reel_rate":
        lengths = model.lengths(q, t)
        # dl/dt = dl/dq q' + dl/dt (a prescribed law's explicit time dependence)
        return ca.jtimes(lengths, ca.vertcat(x, t), ca.vertcat(v, ca.MX.zeros(n), 1.0))[number - 1]
    positions = model.body_positions(q, t)
    if kind == "position":
        return positions["xyz".index(rest), number - 1]
    if kind == "relative":
        other, axis = rest.split("_")
        return positions["xyz".index(axis), number - 1] - positions["xyz".index(axis), int(other) - 1]
    chord = positions[:, number] - positions[:, number - 1]
    if kind == "los_theta":
        return ca.atan2(chord[1], chord[0])
    return ca.atan2(chord[2], ca.sqrt(chord[0] ** 2 + chord[1] ** 2))


def output_model(model: Model, sensors: Sequence[str | Sensor], *, jacobians: bool = True) -> ca.Function:
    """h as a CasADi Function: ``(x, u, t, c) -> (y, C, D)``, one row per sensor, noise and bias
    excluded; C = dy/dx and D = dy/du (exact, by CasADi); ``(x, u, t, c) -> y`` alone without
    ``jacobians`` (a reading: the Jacobians cost most of a call).

    Parameters
    ----------
    model
        The nonlinear model (its parameters are bound in).
    sensors
        Sensor names or :class:`Sensor` objects (module docstring).

    Returns
    -------
    casadi.Function
        Inputs x = [q; qdot] (SI), u (absolute inputs, model order) [N], t [s], c (Rayleigh
        coefficient of Eq. 21) [s]; outputs y (each sensor's SI unit), C and D.
    """
    checks.instance(model, "model", Model, "a Model (tc.Model(system))")
    chosen = _as_sensors(sensors, model)
    n = model.n_q
    x, u, t, c = ca.MX.sym("x", 2 * n), ca.MX.sym("u", model.n_u), ca.MX.sym("t"), ca.MX.sym("c")
    q, v = x[:n], x[n:]
    rigid = rigid_tethers(model.structure)
    accelerated = any(
        s.name.startswith("specific_force") or (s.name.startswith("tension") and parse_sensor_name(s.name)[1] - 1 in rigid)
        for s in chosen
    )
    a = ca.solve(model.mass_matrix(q, t), model.forces(q, v, u, t, c)) if accelerated else None
    y = ca.vertcat(*[_output(model, s.name, x, a, u, t, c) for s in chosen])
    outputs = [y, ca.jacobian(y, x), ca.jacobian(y, u)] if jacobians else [y]
    function = ca.Function("sensors", [x, u, t, c], outputs, ["x", "u", "t", "c"], ["y", "C", "D"][: len(outputs)])
    # Without q'' (a rigid tether's tension, an accelerometer: a linear solve) h expands to SX: 60x
    # faster to call on TECS.
    return function if a is not None else function.expand()


def nominal_inputs(lin: LinearModel) -> np.ndarray:
    """The model's full input vector at ``lin``'s operating point: the equilibrium's nominal inputs
    (zero without an equilibrium), with ``lin``'s own inputs at their ``u0``."""
    model = lin.model
    u = np.array(lin.equilibrium.inputs, float) if lin.equilibrium is not None else np.zeros(model.n_u)
    for name, value in zip(lin.input_names, lin.inputs, strict=True):
        u[model.input_names.index(name)] = value
    return u


def sensor_values(lin: LinearModel, sensors: Sequence[str | Sensor]) -> np.ndarray:
    """h at ``lin``'s operating point (x0, u0, t0, c): the sensors' noise-free, bias-free readings [SI]."""
    checks.instance(lin, "lin", LinearModel, "a LinearModel (tc.linearize)")
    function = output_model(lin.model, sensors)
    return np.array(function(lin.state, nominal_inputs(lin), lin.t0, lin.damping_coefficient)[0]).ravel()


def with_sensors(lin: LinearModel, sensors: Sequence[str | Sensor]) -> LinearModel:
    """``lin`` with the sensors as its outputs: C = dh/dx and D = dh/du at the operating point.

    Parameters
    ----------
    lin
        The linear model (``tc.linearize`` or ``tc.linearize_at``; inputs may be a selection).
    sensors
        Sensor names or :class:`Sensor` objects.

    Returns
    -------
    LinearModel
        The same A, B and operating point; C (sensors x states) and D (sensors x ``lin``'s inputs)
        exact CasADi Jacobians [SI]; ``output_names`` the sensor names.
    """
    checks.instance(lin, "lin", LinearModel, "a LinearModel (tc.linearize)")
    chosen = _as_sensors(sensors, lin.model)
    _, c_full, d_full = output_model(lin.model, chosen)(lin.state, nominal_inputs(lin), lin.t0, lin.damping_coefficient)
    columns = [lin.model.input_names.index(name) for name in lin.input_names]
    names = tuple(s.name for s in chosen)
    return dataclasses.replace(lin, C=np.array(c_full), D=np.array(d_full)[:, columns], output_names=names)
