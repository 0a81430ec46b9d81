"""Distributed loads on the bead model's tethers (tethercontrol.truth.loads, docs/truth-model.md):
how a load reaches the nodes, that time reaches it, an electrodynamic tether's orbit decay against
the mean-force estimate, a load with thrust and a controller, and bad loads refused. Tolerances from the measured agreement, margins
stated at each."""

import math

import casadi as ca
import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.errors import InputError
from tethercontrol.system.orbit import EARTH_EQUATORIAL_RADIUS
from tethercontrol.truth import bead_chain, simulate_beads
from tethercontrol.truth.loads import loaded_ode
from tethercontrol.truth.simulate import prepared_run

ORBIT = tc.Orbit(radius=7000e3)


def dumbbell(orbit: tc.Orbit = ORBIT) -> tc.TetheredSystem:
    """1000 kg and 500 kg on 2 km of 1 g/m tether, EA 1 kN (the soft dumbbell of test_truth_beads)."""
    return tc.chain([1000.0, 500.0], [2000.0], 1e-3, 1e3, orbit)


def accelerations(function: ca.Function, t: float, x: np.ndarray, p: np.ndarray) -> np.ndarray:
    n = len(x) // 2
    return np.array(function(t, x, [], p, [])[0]).ravel()[n:].reshape(-1, 3)


def test_a_uniform_load_adds_its_resultant_half_to_each_end_of_every_segment():
    """A constant f per unit length: every node's force changes by f (L_below + L_above) / 2 with the
    stretched lengths of its segments, to round-off (1e-12 of the load's acceleration on the beads)."""
    start = prepared_run(dumbbell(), 10.0, 3, {"theta_1": 0.1}, None, None)
    chain, x = start.chain, start.x
    f = np.array([0.0, -2e-3, 1e-3])  # N/m
    loaded, _ = loaded_ode(chain, lambda r, v, t, tangent, tether: ca.DM(f))
    plain, _ = loaded_ode(chain, lambda r, v, t, tangent, tether: ca.DM.zeros(3))
    p = chain.parameters()
    difference = (accelerations(loaded, 0.0, x, p) - accelerations(plain, 0.0, x, p)) * chain.masses[:, None]
    r = x[: 3 * chain.n_nodes].reshape(-1, 3)
    lengths = np.linalg.norm(np.diff(r, axis=0), axis=1)
    shares = 0.5 * (np.concatenate([[0.0], lengths]) + np.concatenate([lengths, [0.0]]))
    assert np.allclose(difference, shares[:, None] * f, rtol=0.0, atol=1e-12 * np.abs(f).max() * lengths.max())
    assert np.allclose(difference.sum(axis=0), f * lengths.sum(), rtol=1e-12)


def test_the_load_sees_the_time_the_integration_is_at():
    """A load growing as F1 t / l along y: the centre of mass gains int F1 t L(t) / l dt / M more
    velocity than without it (L the stretched length the load acts on, from the run's nodes; the
    trapezoid rule on 41 points). Over 20 s that holds to 3.9e-5 relative, Verlet and Adams alike
    (the trapezoid on L's oscillation, and gravity's response to the push, (Omega T)^2 / 12 =
    1.3e-5); asserted 1e-4. A load that saw t = 0 throughout would give nothing, one that saw the
    step's start time 1/steps less."""
    system, duration, push = dumbbell(), 20.0, 0.05
    length = system.tethers[0].length

    def load(r, v, t, tangent, tether):
        return ca.vertcat(0.0, push * t / length, 0.0)

    times = np.linspace(0.0, duration, 41)
    for method in ("verlet", "adams"):
        runs = [simulate_beads(system, duration, beads=3, t_eval=times, method=method, load=f) for f in (load, None)]
        masses = runs[0].chain.masses
        velocity = [np.einsum("n,tnk->tk", masses, run.velocities)[-1] / masses.sum() for run in runs]
        stretched = np.linalg.norm(np.diff(runs[0].positions, axis=1), axis=2).sum(axis=1)
        force = push * times * stretched / length
        expected = np.sum(0.5 * (force[1:] + force[:-1]) * np.diff(times)) / masses.sum()
        gained = velocity[0] - velocity[1]
        assert gained[1] == pytest.approx(expected, rel=1e-4)
        assert abs(gained[0]) < 1e-3 * expected and abs(gained[2]) < 1e-9 * expected


def test_an_electrodynamic_tether_decays_at_the_mean_lorentz_force():
    """1 A up a vertical 5 km tether in an aligned dipole at 51.6 deg: the field normal to a circular
    orbit is B0 (R/r)^3 cos i everywhere, so the along-track force is -I l B0 (R/r)^3 cos i and
    da/dt = 2 F / (m n). Over two orbits the osculating a of the bead run falls by that to 0.17 %
    (1,425.7 m against 1,428.2 m: the libration of about 2 deg the current drives, and the
    stretch); asserted 0.5 %."""
    orbit = tc.Orbit(radius=EARTH_EQUATORIAL_RADIUS + 700e3, inclination=math.radians(51.6))
    system = tc.chain([1000.0, 100.0], [5000.0], 2e-3, 2e5, orbit)
    pole, current, b0 = ca.DM(orbit.pole), 1.0, 3.12e-5

    def lorentz(r, v, t, tangent, tether):
        radius = ca.norm_2(r)
        unit = r / radius
        field = -b0 * (EARTH_EQUATORIAL_RADIUS / radius) ** 3 * (3.0 * ca.dot(pole, unit) * unit - pole)
        return current * ca.cross(tangent, field)

    duration = 2.0 * 2.0 * math.pi / orbit.mean_motion
    result = simulate_beads(system, duration, beads=4, t_eval=np.linspace(0.0, duration, 201), load=lorentz)
    m = result.chain.masses
    r = np.einsum("n,tnk->tk", m, result.positions) / m.sum()
    v = np.einsum("n,tnk->tk", m, result.velocities) / m.sum()
    a = 1.0 / (2.0 / np.linalg.norm(r, axis=1) - np.sum(v * v, axis=1) / orbit.mu)
    force = current * 5000.0 * b0 * (EARTH_EQUATORIAL_RADIUS / orbit.a) ** 3 * math.cos(orbit.inclination)
    expected = -2.0 * force / (m.sum() * orbit.mean_motion) * duration
    assert a[-1] - a[0] == pytest.approx(expected, rel=5e-3)


@pytest.mark.parametrize(
    ("load", "words"),
    [
        (3.0, "must be a callable"),
        (lambda r, v, t, tangent, tether: [1.0, 2.0, 3.0][r[0]], "failed on CasADi SX"),
        (lambda r, v, t, tangent, tether: ca.vertcat(0.0, math.sqrt(r[0]), 0.0), "not finite at the initial state"),
        (lambda r, v, t, tangent, tether: ca.vertcat(1.0, 2.0), "3-vector"),
    ],
)
def test_bad_loads_name_the_argument(load, words):
    with pytest.raises(InputError) as error:
        simulate_beads(dumbbell(), 10.0, beads=2, load=load)
    assert error.value.field == "load" and words in str(error.value)


def test_the_load_reaches_the_bead_model_through_tc_simulate():
    def nothing(r, v, t, tangent, tether):
        return ca.DM.zeros(3)

    system = dumbbell()
    result = tc.simulate(system, 10.0, truth="beads", beads=2, load=nothing)
    assert result.status == "completed"
    assert bead_chain(system, 2).n_nodes == 4


def test_a_load_and_thrust_add_up():
    """A uniform load of 2e-3 N/m along y with 0.1 N of thrust_2_y, under a sampled LQR on
    thrust_2_z (T = 5 s), through ``tc.simulate(..., truth="beads", load=, inputs=, controller=)``:
    over 20 s the centre of mass gains what the load alone and the thrust alone give it, each beside
    the same loop without either: measured to 6.3e-8 of the two together (their small effects on
    each other through the motion; bound 1e-6). The controller acts (thrust_2_z not zero)."""
    system, duration = dumbbell(), 20.0
    times = np.linspace(0.0, duration, 21)
    controller = tc.controllers.lqr(tc.linearize(tc.Model(system)), ["thrust_2_z"], sample_time=5.0)

    def load(r, v, t, tangent, tether):
        return ca.vertcat(0.0, 2e-3, 0.0)

    def gained(run) -> np.ndarray:
        masses = run.chain.masses
        velocity = np.einsum("n,tnk->tk", masses, run.velocities) / masses.sum()
        return velocity[-1] - velocity[0]

    start = {"theta_1": 0.1}
    options = dict(truth="beads", beads=3, t_eval=times, controller=controller)
    both = tc.simulate(system, duration, start, load=load, inputs={"thrust_2_y": 0.1}, **options)
    thrust = tc.simulate(system, duration, start, inputs={"thrust_2_y": 0.1}, **options)
    loaded = tc.simulate(system, duration, start, load=load, **options)
    neither = tc.simulate(system, duration, start, **options)
    expected = gained(thrust) + gained(loaded) - gained(neither)
    assert np.abs(gained(both) - expected).max() < 1e-6 * np.abs(expected - gained(neither)).max()
    assert np.abs(both["thrust_2_z"]).max() > 0.0
