"""A distributed load in the assumed-mode model (``tc.simulate(..., load=)``, generalised forces on
the prescribed orbit, tethercontrol.model.perturbation_forces): a uniform load on a straight tether
against half its resultant on each end body, the librations a Lorentz load drives against the
independent bead model, and bad loads refused. Tolerances from the measured agreement, margins
stated at each."""

import math

import casadi as ca
import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.model.perturbation_forces import perturbation_function
from tethercontrol.system.orbit import EARTH_EQUATORIAL_RADIUS
from tethercontrol.truth import simulate_beads

from .test_perturbation_forces import BASE, ORBIT, PERIOD

UNIFORM = np.array([2e-4, -1e-4, 3e-4])  # N/m, perifocal axes


def uniform(r, v, t, tangent, tether):
    return ca.DM(UNIFORM)


def test_a_uniform_load_on_a_straight_tether_is_half_its_resultant_on_each_end():
    """The rigid dumbbell (no tether modes, its tether straight) at theta 0.3, phi 0.2 rad, a third of
    an orbit in: the load's generalised force equals (l / 2) (J_1 + J_2)^T R_z(nu)^T f, J_i the end
    bodies' position Jacobians and R_z(nu) the orbital frame's turn into perifocal axes: measured
    1.3e-16 relative (round-off: the Gauss rule is exact on the straight tether); bound 1e-12."""
    system = tc.chain([1000.0, 500.0], [2000.0], 1e-3, 1e3, ORBIT, modes=tc.Modes(0, 0, 0))
    model = tc.Model(system)
    q, t = np.array([0.3, 0.2]), PERIOD / 3.0
    forces = np.array(perturbation_function(model, uniform)(q, np.zeros(model.n_q), t)).ravel()
    anomaly = float(model.orbit(t)[2])
    turn = np.array([[math.cos(anomaly), -math.sin(anomaly), 0.0], [math.sin(anomaly), math.cos(anomaly), 0.0], [0.0, 0.0, 1.0]])
    qs = ca.SX.sym("q", model.n_q)
    bodies = ca.vec(model.functions.expanded("body_positions")(qs, t, ca.DM(model.p)))  # [rho_1; rho_2]
    j = np.array(ca.Function("j", [qs], [ca.jacobian(bodies, qs)])(q))
    j1, j2 = j[0:3], j[3:6]
    positions = np.array(model.body_positions(q, t))
    length = np.linalg.norm(positions[:, 1] - positions[:, 0])
    expected = 0.5 * length * (j1 + j2).T @ (turn.T @ UNIFORM)
    assert np.abs(forces - expected).max() <= 1e-12 * np.abs(expected).max(), (forces, expected)


def lorentz(current: float, tilt: float):
    """I t x B [N/m] of ``current`` [A] along the tether in a dipole of 3.12e-5 T at the surface's
    equator, its axis ``tilt`` [rad] from the orbit's rotation pole (fixed in inertial axes)."""
    pole = np.array(ORBIT.pole)
    side = np.cross(pole, [1.0, 0.0, 0.0]) if abs(pole[0]) < 0.9 else np.cross(pole, [0.0, 1.0, 0.0])
    axis = ca.DM(math.cos(tilt) * pole + math.sin(tilt) * side / np.linalg.norm(side))

    def load(r, v, t, tangent, tether):
        radius = ca.norm_2(r)
        unit = r / radius
        field = -3.12e-5 * (EARTH_EQUATORIAL_RADIUS / radius) ** 3 * (3.0 * ca.dot(axis, unit) * unit - axis)
        return current * ca.cross(tangent, field)

    return load


def test_a_lorentz_load_drives_the_librations_the_bead_model_sees():
    """2 A up the soft dumbbell's 2 km tether at 0.9 rad inclination, the dipole tilted 0.2 rad, one
    orbit from the stationkeeping equilibrium: the load swings theta to 6.1e-3 and phi to 1.2e-2 rad,
    and the design model's follow the bead model's (4 beads) to 3.1e-3 and 5.9e-4 of those peaks
    (the beads' orbit is braked by the load's resultant, which the prescribed orbit leaves out, as for
    drag: 2.1e-3 to 3.4e-3 there). Asserted at twice that. Applied in the orbital axes instead of
    perifocal ones (the frames' turn by the true anomaly left out) the same load gives 3 % and 100 %."""
    load = lorentz(2.0, 0.2)
    times = np.linspace(0.0, PERIOD, 401)
    design = tc.simulate(BASE, PERIOD, t_eval=times, progress=False, load=load)
    beads = simulate_beads(BASE, PERIOD, beads=4, t_eval=times, load=load)
    for name, moved, measured in (("theta_1", 5e-3, 3.1e-3), ("phi_1", 1e-2, 5.9e-4)):
        peak = np.max(np.abs(beads[name]))
        assert peak > moved, name
        assert np.max(np.abs(design[name] - beads[name])) < 2.0 * measured * peak, name


@pytest.mark.parametrize(
    ("load", "words"),
    [
        (3.0, "must be a callable"),
        (lambda r, v, t, tangent, tether: ca.vertcat(1.0, 2.0), "3-vector"),
        (lambda r, v, t, tangent, tether: [1.0, 2.0, 3.0][r[0]], "failed on CasADi SX"),
    ],
)
def test_bad_loads_name_the_argument(load, words):
    with pytest.raises(tc.InputError) as error:
        tc.simulate(BASE, 10.0, progress=False, load=load)
    assert error.value.field == "load" and words in str(error.value)
