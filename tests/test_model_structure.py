"""Structure of the model: centre of mass, mass matrix, energy terms each against direct quadrature."""

import dataclasses
import functools
import math

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.model import shapes
from tethercontrol.system.profiles import PaperEq32

from .conftest import random_state

QUAD = 48  # Gauss points for the direct (independent) tether integrals in these tests


def _systems():
    orbit = tc.Orbit(radius=6828.0e3)
    multi_mode = tc.Modes(2, 2, 3)
    deploy = tc.Tether(1.0e3, 6.0e-3, 61575.2, tc.Modes(2, 1, 1), "prescribed", PaperEq32(3.0e3, 2000.0, 100.0), "lower")
    reel_up = tc.Tether(2.0e3, 6.0e-3, 61575.2, tc.Modes(1, 2, 1), "tension", None, "upper")
    yield "tecs", tc.presets.tecs(initial=None)
    yield "multi-mode", tc.chain([500.0, 2.0e4, 800.0], [4.0e3, 6.0e3], 5.0e-3, 5.0e4, orbit, multi_mode)
    yield (
        "variable",
        tc.TetheredSystem(
            (tc.Body(1.0e4), tc.Body(3.0e5), tc.Body(5.0e3), tc.Body(2.0e3)),
            (tc.Tether(5.0e3, 6.0e-3, 61575.2), deploy, reel_up),
            orbit,
        ),
    )
    yield "held", tc.presets.table2_two_body(2, segments=3)
    yield (
        "elliptic",
        tc.chain([1.0e3, 400.0], [5.0e3], 5.0e-3, 5.0e4, tc.Orbit(semi_major_axis=7.6e6, eccentricity=0.15, true_anomaly=0.4)),
    )


SYSTEMS = dict(_systems())


@pytest.fixture(scope="module", params=sorted(SYSTEMS))
def case(request):
    system = SYSTEMS[request.param]
    return request.param, system, tc.Model(system)


def _state(model, seed):
    rng = np.random.default_rng(seed)
    q, qdot = random_state(model, rng)
    for j, sl in enumerate(model.coordinates.tethers):
        if sl.length is not None:
            q[sl.length] = model.system.tethers[j].length * 1.2
        if sl.xi:
            q[sl.xi[0]] += 20.0
    return q, qdot


def _tether_samples(model, q, t, nodes):
    """Positions of Gauss points along every tether: shape (len(nodes), 3, n_tethers)."""
    return np.array([np.array(model.tether_point(q, t, s)) for s in nodes])


def _first_moment(system, model, q, t):
    """Body positions and sum m_i R_i + sum rho_j int R_t dx over the finite bodies and every tether,
    by direct quadrature of the tether points."""
    nodes, weights = shapes.gauss_legendre_01(QUAD)
    positions = np.array(model.body_positions(q, t))
    masses = np.array(model.masses(q, t)).ravel()
    lengths = np.array(model.lengths(q, t)).ravel()
    finite = np.isfinite([b.mass for b in system.bodies])
    moment = positions[:, finite] @ masses[finite]
    points = _tether_samples(model, q, t, nodes)
    for j, tether in enumerate(system.tethers):
        moment += tether.density * lengths[j] * np.einsum("k,kd->d", weights, points[:, :, j])
    return positions, moment


HELD_TWIN_MASS = 1.0e6  # kg: a finite stand-in for the held body (shifts the rest by ~10 m)


@functools.cache
def _finite_twin(name):
    """The system ``name`` with its held body given HELD_TWIN_MASS, and its model."""
    system = SYSTEMS[name]
    bodies = tuple(dataclasses.replace(b, mass=HELD_TWIN_MASS) if math.isinf(b.mass) else b for b in system.bodies)
    twin = dataclasses.replace(system, bodies=bodies)
    return twin, tc.Model(twin)


def _assert_first_moment_vanishes(system, model, q, t):
    positions, moment = _first_moment(system, model, q, t)
    # Quadrature of the sine modes at 48 points is exact to ~1e-14 relative.
    assert np.linalg.norm(moment) / (np.abs(positions).max() * system.total_mass) < 1e-12


def test_centre_of_mass_at_origin(case):
    """Eq. (2): sum m_i R_i + sum rho_j int R_t dx = 0 for random q, from direct quadrature of the
    points. A held (infinite) body is Eq. (2)'s limit: it sits at the origin, and the same q with a
    finite mass in its place is the same configuration translated by -(first moment of the rest) /
    (total mass), the twin's own first moment vanishing."""
    name, system, model = case
    held = system.infinite_body
    for seed in range(3):
        q, _ = _state(model, seed)
        t = 700.0
        if held is None:
            _assert_first_moment_vanishes(system, model, q, t)
            continue
        positions, moment = _first_moment(system, model, q, t)
        twin, twin_model = _finite_twin(name)
        assert np.all(positions[:, held - 1] == 0.0)
        _assert_first_moment_vanishes(twin, twin_model, q, t)
        shift = np.array(twin_model.body_positions(q, t)) - positions
        error = np.abs(shift + moment[:, None] / twin.total_mass).max()
        print(f"{name}: held body at the origin; twin shift {np.abs(shift).max():.3e} m, off by {error:.1e} m")
        # Round-off of positions ~2e4 m (4e-12 m an ulp): measured 5e-12 m at most, asserted with 3x.
        assert error < 1.5e-11


def test_mass_matrix_symmetric_positive_definite(case):
    _, _, model = case
    for seed in range(5):
        q, _ = _state(model, seed)
        mass = np.array(model.mass_matrix(q, 321.0))
        assert np.allclose(mass, mass.T, rtol=0, atol=1e-12 * np.abs(mass).max())
        assert np.linalg.eigvalsh(0.5 * (mass + mass.T)).min() > 0.0


def _direct_energies(model, q, qdot, t):
    """Kinetic, gravity-gradient and elastic energy by direct quadrature over material points.

    Material velocities come from central differences of positions following each material point
    (s moves at (alpha - s) l'/l along a tether that is being reeled); the frame rotates at Omega(t).
    """
    system = model.system
    nodes, weights = shapes.gauss_legendre_01(QUAD)
    rate, alpha0, _ = (float(v) for v in model.orbit(t))
    step = 1e-4
    lengths = np.array(model.lengths(q, t)).ravel()
    length_rates = (
        np.array(model.lengths(q + step * qdot, t + step)).ravel() - np.array(model.lengths(q - step * qdot, t - step)).ravel()
    ) / (2 * step)
    masses = np.array(model.masses(q, t)).ravel()

    def inertial(position, velocity):
        return velocity + rate * np.array([-position[1], position[0], 0.0])

    def grav(r):
        return r @ r - 3.0 * r[0] ** 2

    positions = np.array(model.body_positions(q, t))
    velocities = (
        np.array(model.body_positions(q + step * qdot, t + step)) - np.array(model.body_positions(q - step * qdot, t - step))
    ) / (2 * step)
    kinetic = gravity = 0.0
    for i, body in enumerate(system.bodies):
        if math.isinf(body.mass):
            continue
        v = inertial(positions[:, i], velocities[:, i])
        kinetic += 0.5 * masses[i] * v @ v
        gravity += 0.5 * alpha0 * masses[i] * grav(positions[:, i])
    elastic = 0.0
    for j, tether in enumerate(system.tethers):
        alpha = tether.reel_alpha
        length, ldot = lengths[j], length_rates[j]
        for s, w in zip(nodes, weights, strict=False):
            sdot = (alpha - s) * ldot / length
            here = np.array(model.tether_point(q, t, s))[:, j]
            ahead = np.array(model.tether_point(q + step * qdot, t + step, s + step * sdot))[:, j]
            behind = np.array(model.tether_point(q - step * qdot, t - step, s - step * sdot))[:, j]
            v = inertial(here, (ahead - behind) / (2 * step))
            kinetic += 0.5 * tether.density * length * w * v @ v
            gravity += 0.5 * alpha0 * tether.density * length * w * grav(here)
        sl = model.coordinates.tethers[j]
        xi, eta, nu = q[list(sl.xi)], q[list(sl.eta)], q[list(sl.nu)]
        du = shapes.longitudinal_slope(nodes, len(xi)).T @ xi / length
        dv = shapes.transverse_slope(nodes, len(eta)).T @ eta / length
        dw = shapes.transverse_slope(nodes, len(nu)).T @ nu / length
        density = (du + 0.5 * (dv**2 + dw**2)) ** 2 - du**2 * (dv**2 + dw**2)  # Eq. (13) integrand
        elastic += 0.5 * tether.axial_stiffness * length * weights @ density
    return kinetic, gravity, elastic


def test_each_energy_term_against_direct_quadrature(case):
    """T (Eq. 9), U_g (Eq. 12), U_e (Eq. 13) of the structured model vs point-by-point quadrature."""
    name, _, model = case
    for seed in range(2):
        q, qdot = _state(model, seed)
        t = 650.0
        kinetic, gravity, elastic = (float(v) for v in model.energies(q, qdot, t))
        direct = _direct_energies(model, q, qdot, t)
        # Central differences with step 1e-4 s: truncation ~ step^2 |x'''| -> ~1e-9 relative here.
        assert kinetic == pytest.approx(direct[0], rel=1e-7), name
        assert gravity == pytest.approx(direct[1], rel=1e-10), name
        assert elastic == pytest.approx(direct[2], rel=1e-10), name


def test_deployer_mass_follows_eq32():
    system = tc.presets.tecs_deployment(initial=None)
    model = tc.Model(system)
    q = np.zeros(model.n_q)
    for t in (0.0, 1400.0, 2800.0, 5600.0, 9000.0):
        length, _, _ = PaperEq32(10.0e3, 5600.0).evaluate(t, 1.0e3)
        masses = np.array(model.masses(q, t)).ravel()
        assert masses[1] == pytest.approx(3.0e5 - 6.0e-3 * (length[0] - 1.0e3), rel=1e-14)
        assert sum(masses) + sum(6.0e-3 * np.array(model.lengths(q, t)).ravel()) == pytest.approx(system.total_mass, rel=1e-14)
