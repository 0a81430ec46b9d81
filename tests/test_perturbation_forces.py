"""J2 and drag as generalised forces of the assumed-mode model on its prescribed orbit
(tethercontrol.model.perturbation_forces, docs/truth-model.md, Perturbations): J2 against minus the
gradient of its potential, drag against the independent bead model, the trailing angle held.
Tolerances from the measured agreement, margins stated at each."""

import dataclasses
import math

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.model.perturbation_forces import TETHER_POINTS, perturbation_function
from tethercontrol.system.perturbations import EARTH_J2
from tethercontrol.truth import simulate_beads

ORBIT = tc.Orbit(radius=6.9e6, inclination=0.9, argument_of_latitude=0.2)
BASE = tc.chain([1000.0, 500.0], [2000.0], 1e-3, 1e3, ORBIT)  # the soft dumbbell at 522 km
PERIOD = 2.0 * math.pi / ORBIT.mean_motion


def air(rotating: bool) -> tc.Atmosphere:
    return tc.Atmosphere(density=1e-10, altitude=5.2e5, scale_height=6e4, rotating=rotating)


def j2_potential(model: tc.Model, q: np.ndarray, t: float) -> float:
    """sum m V_J2(R_c + r) over the bodies and the tether's Gauss points [J], V_J2 = mu J2 R^2
    (3 (r.k)^2 / r^2 - 1) / (2 r^3), the pole k turned into the orbital frame by the true anomaly."""
    orbit = model.system.orbit
    anomaly = float(model.orbit(t)[2])
    x_axis, y_axis = np.array([math.cos(anomaly), math.sin(anomaly), 0.0]), np.array([-math.sin(anomaly), math.cos(anomaly), 0.0])
    pole = np.array(orbit.pole)
    k = np.array([pole @ x_axis, pole @ y_axis, pole[2]])
    centre = np.array([orbit.a, 0.0, 0.0])

    def potential(r: np.ndarray) -> float:
        d = np.linalg.norm(r)
        return orbit.mu * EARTH_J2 * orbit.surface**2 * (3.0 * (r @ k) ** 2 / d**2 - 1.0) / (2.0 * d**3)

    bodies = np.array(model.body_positions(q, t))
    masses = np.array(model.masses(q, t)).ravel()
    energy = sum(masses[i] * potential(centre + bodies[:, i]) for i in range(bodies.shape[1]))
    nodes, weights = np.polynomial.legendre.leggauss(TETHER_POINTS)
    tether = model.system.tethers[0]
    for s, w in zip(0.5 * (nodes + 1.0), 0.5 * weights, strict=True):
        point = np.array(model.tether_point(q, t, s))[:, 0]
        energy += w * tether.density * tether.length * potential(centre + point)
    return energy


def test_j2_is_minus_the_gradient_of_its_potential():
    """At a librating, stretched state a third of an orbit on (the pole turned by the true anomaly),
    Q_J2 = -dV/dq by central differences (steps 3e-4 rad and 0.3 m) to 6e-7 of the largest component:
    the differences' round-off floor, V being 1.4e6 J of which the torques are the 1e-6 that varies
    (at steps 3e-3 rad and 3 m the truncation gives 5e-6). Asserted at 3e-6. The J2 torques are
    O(1 N m) on a 2 km dumbbell, O(J2) of the gravity gradient's."""
    system = dataclasses.replace(BASE, perturbations=tc.Perturbations(j2=EARTH_J2))
    model = tc.Model(system)
    q = tc.equilibrium(model).state[: model.n_q] + np.array([0.05, -0.03, 0.4, 1.5, -0.8])
    t = PERIOD / 3.0
    forces = np.array(perturbation_function(model)(q, np.zeros(model.n_q), t)).ravel()
    steps = np.array([3e-4, 3e-4, 0.3, 0.3, 0.3])
    gradient = np.array(
        [
            (j2_potential(model, q + h * e, t) - j2_potential(model, q - h * e, t)) / (2 * h)
            for h, e in zip(steps, np.eye(5), strict=True)
        ]
    )
    assert np.max(np.abs(forces + gradient)) < 3e-6 * np.abs(forces).max()
    assert 0.1 < abs(forces[0]) < 10.0


@pytest.mark.parametrize(
    ("case", "changes", "measured"),
    [
        ("body drag, still air", {"bodies": (tc.Body(1000.0, drag_area=4.0), tc.Body(500.0)), "air": False}, 2.2e-3),
        ("body drag, turning air", {"bodies": (tc.Body(1000.0, drag_area=4.0), tc.Body(500.0)), "air": True}, 2.1e-3),
        ("tether drag, turning air", {"tethers": (dataclasses.replace(BASE.tethers[0], diameter=1e-3),), "air": True}, 3.4e-3),
    ],
)
def test_drag_drives_the_librations_the_bead_model_sees(case, changes, measured):
    """One orbit from the stationkeeping equilibrium at 0.9 rad inclination, drag the only
    perturbation: the design model's theta and phi follow the bead model's (4 beads) to ``measured``
    of their largest value (in-plane 0.2-0.34 %: the beads' orbit decays and the density rises with
    it, which the prescribed orbit leaves out; out of plane, under turning air, 0.2 %). Asserted at
    twice that."""
    rotating = changes.pop("air")
    system = dataclasses.replace(BASE, perturbations=tc.Perturbations(atmosphere=air(rotating)), **changes)
    times = np.linspace(0.0, PERIOD, 401)
    design = tc.simulate(system, PERIOD, t_eval=times, progress=False)
    beads = simulate_beads(system, PERIOD, beads=4, t_eval=times)
    names = ("theta_1", "phi_1") if rotating else ("theta_1",)
    for name in names:
        peak = np.max(np.abs(beads[name]))
        assert peak > 5e-5  # the drag moved it
        assert np.max(np.abs(design[name] - beads[name])) < 2.0 * measured * peak, (case, name)


def test_the_design_model_holds_the_trailing_angle():
    """Still air on a lower body of 10 m^2 (the trailing dumbbell of test_truth_perturbations): started
    at the moment balance's 0.0199 rad the design model stays within 2.2e-4 of it over an orbit (its
    orbit does not decay); without the drag it swings to -0.0199. Asserted within 1e-3."""
    from tests.test_truth_perturbations import moment_balance, trailing_system

    system = trailing_system()
    period = 2.0 * math.pi / system.orbit.mean_motion
    start = moment_balance(system, simulate_beads(system, 1.0, beads=2, t_eval=[0.0, 1.0]))[0]
    design = tc.simulate(system, period, initial={"theta_1": start}, t_eval=np.linspace(0.0, period, 201), progress=False)
    assert np.max(np.abs(design["theta_1"] - start)) < 1e-3 * start
    still = dataclasses.replace(system, perturbations=tc.Perturbations(), bodies=(tc.Body(1000.0), tc.Body(500.0)))
    free = tc.simulate(still, period, initial={"theta_1": start}, t_eval=np.linspace(0.0, period, 201), progress=False)
    assert free["theta_1"].min() < -0.9 * start
