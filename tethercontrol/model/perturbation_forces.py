"""The system's perturbations (J2 and drag, ``system/perturbations.py``) and a run's distributed load
(``model.distributed_load``) as generalised forces of the assumed-mode model, on its prescribed orbit.

Q(q, q', t) = sum_i (d rho_i / d q)^T F_i over the bodies + sum_j int_0^1 (d r_j(s) / d q)^T f_j(s) ds
over the tethers (Gauss-Legendre, :data:`TETHER_POINTS` points), with rho_i and r_j(s) the model's
body and tether points relative to the centre of mass in the orbital frame (``body_positions``,
``tether_point``) and, at each point, the inertial position R_c + r and velocity V_c + Omega x r + r'
(R_c = (R, 0, 0) and V_c = (R', R nu', 0) of the prescribed Keplerian orbit, Omega = nu' Z):

* J2: m a_J2(R_c + r), a_J2 = -(3 mu J2 R_e^2 / (2 |r|^5)) ((1 - 5 (r.k)^2/|r|^2) r + 2 (r.k) k) (a
  tether element's mass rho l ds), the pole k turned into the orbital frame by the true anomaly;
* drag: -C_D A rho_a |v_r| v_r / 2 on a body, the cross flow -C_D d rho_a |v_n| v_n |r_s| / 2 per
  unit s on a tether (v_r relative to the air turning at w_a about k, v_n its part normal to the
  tether's tangent r_s = dr/ds);
* a distributed load f(r, v, t, tangent, j) [N/m]: f |r_s| per unit s, evaluated in perifocal axes
  (the orbital frame turned by the true anomaly nu about Z: r_pf = R_z(nu) r) and turned back.

Since sum m (d rho / d q) = 0 (the coordinates are relative to the centre of mass), only the
perturbations' differences across the system act: their resultant, which would move the centre of
mass, is what a prescribed orbit leaves out (docs/truth-model.md, Perturbations). The numbers are
folded in as constants, so the Functions are keyed by their values (``perturbation_key``), and a
load by the digest of its Function's serialised form.
"""

from __future__ import annotations

import math
from collections.abc import Hashable

import casadi as ca
import numpy as np

from tethercontrol.model.distributed_load import DistributedLoad, load_per_length
from tethercontrol.model.plant import Model

TETHER_POINTS = 8  # Gauss-Legendre points along each tether: exact for polynomials of degree 15


def perturbation_key(model: Model) -> tuple | None:
    """The numbers the generalised forces fold in (None: the system declares no perturbation)."""
    system = model.system
    if not system.perturbations.any:
        return None
    drag = tuple(b.drag_factor for b in system.bodies) + tuple(t.drag_factor for t in system.tethers)
    return (repr(system.perturbations), system.orbit.pole, system.orbit.surface, drag)


def _orbit_state(model: Model, t: ca.SX, p: ca.DM) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """(R_c, V_c, Omega vector, the pole k) in the orbital frame at time t, and the true anomaly."""
    orbit = model.system.orbit
    rate, _, anomaly = model.functions.expanded("orbit")(t, p)
    semi_latus = orbit.a * (1.0 - orbit.eccentricity**2)
    radius = semi_latus / (1.0 + orbit.eccentricity * ca.cos(anomaly))
    radial_rate = math.sqrt(orbit.mu / semi_latus) * orbit.eccentricity * ca.sin(anomaly)
    pole = np.array(orbit.pole)
    k = ca.vertcat(
        pole[0] * ca.cos(anomaly) + pole[1] * ca.sin(anomaly), -pole[0] * ca.sin(anomaly) + pole[1] * ca.cos(anomaly), pole[2]
    )
    return ca.vertcat(radius, 0.0, 0.0), ca.vertcat(radial_rate, radius * rate, 0.0), ca.vertcat(0.0, 0.0, rate), k, anomaly


def _turn(vector: ca.SX, anomaly: ca.SX, sign: float = 1.0) -> ca.SX:
    """R_z(sign nu) ``vector``: orbital axes to perifocal (sign 1), perifocal to orbital (-1)."""
    c, s = ca.cos(anomaly), sign * ca.sin(anomaly)
    return ca.vertcat(c * vector[0] - s * vector[1], s * vector[0] + c * vector[1], vector[2])


def _j2_acceleration(model: Model, r: ca.SX, k: ca.SX) -> ca.SX:
    orbit = model.system.orbit
    coefficient = orbit.mu * model.system.perturbations.j2 * orbit.surface**2
    distance = ca.norm_2(r)
    along = ca.dot(r, k)
    return -1.5 * coefficient / distance**5 * ((1.0 - 5.0 * along**2 / distance**2) * r + 2.0 * along * k)


def _air(model: Model, r: ca.SX, v: ca.SX, k: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(rho_a [kg/m^3], the velocity relative to the air [m/s]) at inertial r, v (orbital axes)."""
    air = model.system.perturbations.atmosphere
    heights, logs = air.log_table()
    density = ca.exp(ca.pw_lin(ca.norm_2(r) - model.system.orbit.surface, ca.DM(heights), ca.DM(logs)))
    return density, v - air.air_rate * ca.cross(k, r)


def generalised_forces(model: Model, q: ca.SX, v: ca.SX, t: ca.SX, load: DistributedLoad | None = None) -> ca.SX:
    """Q [N or N m per coordinate] of the system's perturbations and ``load`` at (q, q', t) (module
    docstring), SX."""
    system, functions = model.system, model.functions
    p = ca.DM(model.p)
    centre, velocity, spin, k, anomaly = _orbit_state(model, t, p)
    air = system.perturbations.atmosphere
    q_t, v_t = ca.vertcat(q, t), ca.vertcat(v, 1.0)
    forces = ca.SX.zeros(model.n_q)
    positions = functions.expanded("body_positions")(q, t, p)
    masses = functions.expanded("masses")(q, t, p)
    for i, body in enumerate(system.bodies):
        rho = positions[:, i]
        if math.isinf(body.mass):
            continue
        r, rate = centre + rho, velocity + ca.cross(spin, rho) + ca.jtimes(rho, q_t, v_t)
        force = masses[i] * _j2_acceleration(model, r, k) if system.perturbations.j2 else ca.SX.zeros(3)
        if air is not None and body.drag_factor:
            density, relative = _air(model, r, rate, k)
            force -= body.drag_factor * density * ca.norm_2(relative) * relative
        forces += ca.mtimes(ca.jacobian(rho, q).T, force)
    nodes, weights = np.polynomial.legendre.leggauss(TETHER_POINTS)
    lengths = functions.expanded("lengths")(q, t, p)
    point = functions.expanded("tether_point")
    for s, weight in zip(0.5 * (nodes + 1.0), 0.5 * weights, strict=True):
        s_sym = ca.SX.sym("s")
        points = point(q, t, s_sym, p)
        tangents = ca.substitute(ca.jacobian(ca.vec(points), s_sym), s_sym, s)
        points = ca.substitute(points, s_sym, s)
        for j, tether in enumerate(system.tethers):
            rho, tangent = points[:, j], tangents[3 * j : 3 * j + 3]
            r, rate = centre + rho, velocity + ca.cross(spin, rho) + ca.jtimes(rho, q_t, v_t)
            force = tether.density * lengths[j] * _j2_acceleration(model, r, k) if system.perturbations.j2 else ca.SX.zeros(3)
            if air is not None and tether.drag_factor:
                density, relative = _air(model, r, rate, k)
                normal = relative - ca.dot(relative, tangent) / ca.dot(tangent, tangent) * tangent
                force -= tether.drag_factor * density * ca.norm_2(normal) * normal * ca.norm_2(tangent)
            if load is not None:
                stretched = ca.norm_2(tangent)
                here = _turn(r, anomaly), _turn(rate, anomaly), t, _turn(tangent / stretched, anomaly)
                force += _turn(load_per_length(load, *here, j + 1), anomaly, -1.0) * stretched
            forces += weight * ca.mtimes(ca.jacobian(rho, q).T, force)
    return forces


def perturbation_function(model: Model, load: DistributedLoad | None = None) -> ca.Function | None:
    """``perturbations(q, qdot, t) -> Q`` (SX) of the system's perturbations and ``load``, built once
    per structure, perturbation numbers and load object (a compiled form keys a load by ``digest``);
    None when there is neither."""
    key = perturbation_key(model)
    if key is None and load is None:
        return None

    def build() -> ca.Function:
        q, v, t = ca.SX.sym("q", model.n_q), ca.SX.sym("qdot", model.n_q), ca.SX.sym("t")
        forces = generalised_forces(model, q, v, t, load)
        return ca.Function("perturbations", [q, v, t], [forces], ["q", "qdot", "t"], ["Q"])

    if not isinstance(load, Hashable):  # e.g. a callable object that defines __eq__ only: built each call
        return build()
    return model.functions.cached(("perturbations", key, tuple(model.p), load), build)
