"""A rigid tether's tension is the constraint force that holds its length (rigid_tension.py)."""

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.system.profiles import PaperEq32

ORBIT = tc.Orbit(radius=6.9e6)
RATE = ORBIT.mean_motion


def test_massless_rigid_chain_at_equilibrium_carries_what_is_above_it():
    """Vertical equilibrium: tether j holds the gravity-gradient pull 3 Omega^2 m_i x_i of every body
    above it (x from the centre of mass); a massless link is uniform."""
    masses, lengths = [1.0e5, 5.0e3, 1.0e4], [3.0e3, 7.0e3]
    eq = tc.equilibrium(tc.chain(masses, lengths, 0.0, 1.0e5, ORBIT, tc.Modes(0, 0, 0)))
    x = np.array([0.0, 3.0e3, 1.0e4])
    x -= np.dot(masses, x) / sum(masses)
    expected = [3 * RATE**2 * np.dot(masses[j + 1 :], x[j + 1 :]) for j in range(2)]
    np.testing.assert_allclose(eq.tension, expected, rtol=1e-10)
    np.testing.assert_allclose(eq.tension_upper, expected, rtol=1e-10)


def test_massive_rigid_dumbbell_has_the_static_tension_at_both_ends():
    """A rigid tether of density rho along the vertical: T(x) = 3 Omega^2 (m_2 x_2 + rho (x_2^2 - x^2)/2)."""
    m1, m2, rho, length = 1.0e4, 500.0, 5.0e-3, 2.0e4
    eq = tc.equilibrium(tc.chain([m1, m2], [length], rho, 1.0e5, ORBIT, tc.Modes(0, 0, 0)))
    centre = (m2 * length + rho * length**2 / 2) / (m1 + m2 + rho * length)
    x1, x2 = -centre, length - centre
    assert eq.tension[0] == pytest.approx(3 * RATE**2 * (m2 * x2 + rho * (x2**2 - x1**2) / 2), rel=1e-10)
    assert eq.tension_upper[0] == pytest.approx(3 * RATE**2 * m2 * x2, rel=1e-10)


def test_librating_rigid_dumbbell_tension_matches_the_closed_form():
    """Planar, massless, fixed length: the radial balance of the reduced mass m* gives
    T = m* l [(Omega + theta')^2 + Omega^2 (3 cos^2 theta - 1)], at any state."""
    m1, m2, length = 1.0e4, 500.0, 2.0e4
    model = tc.Model(tc.chain([m1, m2], [length], 0.0, 1.0e5, ORBIT, tc.Modes(0, 0, 0)))
    reduced = m1 * m2 / (m1 + m2)
    for theta, rate in ((0.3, 2e-4), (-0.6, -5e-4), (1.0, 0.0)):
        q, qdot = np.array([theta, 0.0]), np.array([rate, 0.0])
        qddot = model.acceleration(q, qdot)
        tension = np.array(model.tether_tension(q, qdot, qddot, model.zero_input(), 0.0, 0.0))
        expected = reduced * length * ((RATE + rate) ** 2 + RATE**2 * (3 * np.cos(theta) ** 2 - 1))
        np.testing.assert_allclose(tension, expected, rtol=1e-10)


def test_deploying_rigid_dumbbell_tension_matches_the_closed_form():
    """A massless rigid tether paid out by Eq. (32): the radial balance now carries -l'',
    T = m* [l (Omega + theta')^2 + Omega^2 l (3 cos^2 theta - 1) - l''], with l, l'' from the law."""
    m1, m2 = 1.0e4, 500.0
    profile = PaperEq32(final_length=6.0e3, duration=2000.0, start=100.0)
    tether = tc.Tether(2.0e3, 0.0, 1.0e5, tc.Modes(0, 0, 0), "prescribed", profile, "lower")
    model = tc.Model(tc.TetheredSystem((tc.Body(m1), tc.Body(m2)), (tether,), ORBIT))
    reduced = m1 * m2 / (m1 + m2)
    for t, theta, rate in ((600.0, 0.2, 1e-4), (1100.0, -0.4, -3e-4), (1900.0, 0.7, 2e-4)):
        q, qdot = np.array([theta, 0.0]), np.array([rate, 0.0])
        qddot = model.acceleration(q, qdot, None, t)
        tension = np.array(model.tether_tension(q, qdot, qddot, model.zero_input(), t, 0.0))
        length, _, length_acceleration = (v[0] for v in profile.evaluate(t, 2.0e3))
        expected = reduced * (length * (RATE + rate) ** 2 + RATE**2 * length * (3 * np.cos(theta) ** 2 - 1) - length_acceleration)
        np.testing.assert_allclose(tension, expected, rtol=1e-9)


def test_simulation_detects_a_rigid_tether_going_slack():
    """A massless rigid dumbbell swung backwards (theta' = -1.8 Omega): its constraint force follows the
    closed form along the run and reaches zero where the simulation reports the tether slack."""
    m1, m2, length = 1.0e4, 500.0, 2.0e4
    system = tc.chain([m1, m2], [length], 0.0, 1.0e5, ORBIT, tc.Modes(0, 0, 0))
    with pytest.warns(RuntimeWarning, match="went slack"):
        run = tc.simulate(system, 6000.0, initial=np.array([0.0, 0.0, -1.8 * RATE, 0.0]), progress=False, rtol=1e-10, atol=1e-10)
    assert run.status == "slack"
    scale = m1 * m2 / (m1 + m2) * length * RATE**2  # the reduced mass's gravity-gradient pull
    theta, rate = run["theta_1"], run["theta_1_dot"]
    expected = m1 * m2 / (m1 + m2) * length * ((RATE + rate) ** 2 + RATE**2 * (3 * np.cos(theta) ** 2 - 1))
    np.testing.assert_allclose(run.tension[:, 0, 0], expected, rtol=0, atol=1e-12 * scale)
    assert run.tension_min[:-1].min() > 0.0
    assert abs(run.tension_min[-1, 0]) < 1e-6 * scale  # located by bisection in time
