"""Dynamics of the model: closed-form limits, an independent Lagrangian, conservation, exact Jacobians."""

import casadi as ca
import numpy as np
import pytest
import sympy as sp

import tethercontrol as tc
from tethercontrol.model import shapes

from .conftest import random_state


def _linear_frequencies(model, eq):
    lin = tc.linearize(model, eq, damped=False)
    return tc.modal_analysis(lin)


@pytest.mark.parametrize("modes", [tc.Modes(0, 0, 0), tc.Modes(1, 1, 1)])
def test_two_body_stiff_light_tether_librates_at_sqrt3_and_2(modes):
    """Rigid massless dumbbell: in-plane sqrt(3) Omega, out-of-plane 2 Omega (closed form)."""
    system = tc.chain([1.0e4, 500.0], [2.0e4], 1.0e-9, 1.0e12, tc.Orbit(radius=6.9e6), modes)
    model = tc.Model(system)
    modes_found = _linear_frequencies(model, tc.equilibrium(model))
    in_plane = modes_found.of_kind("in-plane libration")[0].frequency_ratio
    out_of_plane = modes_found.of_kind("out-of-plane libration")[0].frequency_ratio
    # Corrections: stretch/length ~ 3 Omega^2 m l / EA ~ 1e-11 and tether/body mass ~ 4e-11.
    assert in_plane == pytest.approx(np.sqrt(3.0), rel=1e-8)
    assert out_of_plane == pytest.approx(2.0, rel=1e-8)


def _sympy_rigid_chain(masses, lengths, rate):
    """Independent derivation: point masses on rigid massless links in the rotating (Hill) frame.

    Positions relative to body 1 are summed link vectors; the centre of mass is subtracted; the
    kinetic energy uses the inertial velocity v + Omega z x R; U = Omega^2/2 sum m (|R|^2 - 3 X^2).
    Returns lambdified M(q) and f(q, qdot) of M qddot = f.
    """
    n = len(lengths)
    th = sp.symbols(f"th1:{n + 1}")
    ph = sp.symbols(f"ph1:{n + 1}")
    thd = sp.symbols(f"thd1:{n + 1}")
    phd = sp.symbols(f"phd1:{n + 1}")
    q = [v for pair in zip(th, ph, strict=False) for v in pair]
    qd = [v for pair in zip(thd, phd, strict=False) for v in pair]
    links = [
        lengths[j] * sp.Matrix([sp.cos(ph[j]) * sp.cos(th[j]), sp.cos(ph[j]) * sp.sin(th[j]), sp.sin(ph[j])]) for j in range(n)
    ]
    points = [sp.zeros(3, 1)]
    for link in links:
        points.append(points[-1] + link)
    total = sum(masses)
    centre = sum((m * p for m, p in zip(masses, points, strict=False)), sp.zeros(3, 1)) / total
    kinetic = 0
    potential = 0
    for m, p in zip(masses, points, strict=False):
        r = p - centre
        v = sum((r.diff(qi) * qdi for qi, qdi in zip(q, qd, strict=False)), sp.zeros(3, 1))
        v_inertial = v + rate * sp.Matrix([-r[1], r[0], 0])
        kinetic += sp.Rational(1, 2) * m * (v_inertial.T * v_inertial)[0]
        potential += sp.Rational(1, 2) * m * rate**2 * ((r.T * r)[0] - 3 * r[0] ** 2)
    lagrangian = kinetic - potential
    momentum = sp.Matrix([lagrangian.diff(v) for v in qd])
    mass = momentum.jacobian(qd)
    forces = sp.Matrix([lagrangian.diff(v) for v in q]) - momentum.jacobian(q) * sp.Matrix(qd)
    return sp.lambdify([q], mass, "numpy"), sp.lambdify([q, qd], forces, "numpy")


def test_rigid_massless_three_body_matches_independent_lagrangian():
    masses, lengths = [1.0e5, 5.0e3, 1.0e4], [3.0e3, 7.0e3]
    orbit = tc.Orbit(radius=6.9e6)
    system = tc.chain(masses, lengths, 0.0, 1.0e5, orbit, tc.Modes(0, 0, 0))
    model = tc.Model(system)
    mass_fn, force_fn = _sympy_rigid_chain(masses, lengths, orbit.mean_motion)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-1.0, 1.0, model.n_q)
        qdot = rng.uniform(-2e-3, 2e-3, model.n_q)
        expected_m, expected_f = np.array(mass_fn(q), float), np.array(force_fn(q, qdot), float).ravel()
        got_m = np.array(model.mass_matrix(q, 0.0))
        got_f = np.array(model.forces(q, qdot, model.zero_input(), 0.0, 0.0)).ravel()
        np.testing.assert_allclose(got_m, expected_m, rtol=1e-11, atol=1e-11 * np.abs(expected_m).max())
        np.testing.assert_allclose(got_f, expected_f, rtol=1e-9, atol=1e-10 * np.abs(expected_f).max())


def _hamiltonian_rate(model, q, qdot, c):
    """dH/dt = dH/dq qdot + dH/dqdot qddot along the model's own flow (AD gradients of H)."""
    qs, qds = ca.SX.sym("q", model.n_q), ca.SX.sym("qd", model.n_q)
    grad = ca.Function("g", [qs, qds], [ca.jacobian(model.hamiltonian(qs, qds, 0.0), ca.vertcat(qs, qds))])
    gradient = np.array(grad(q, qdot)).ravel()
    qddot = model.acceleration(q, qdot, None, 0.0, c)
    terms = np.concatenate([gradient[: model.n_q] * qdot, gradient[model.n_q :] * qddot])
    return terms.sum(), np.abs(terms).max()


def test_hamiltonian_is_conserved_by_the_undamped_flow(tecs_model, tecs_equilibrium):
    rng = np.random.default_rng(11)
    for _ in range(5):
        q, qdot = random_state(tecs_model, rng, tecs_equilibrium.state[: tecs_model.n_q])
        rate, scale = _hamiltonian_rate(tecs_model, q, qdot, 0.0)
        assert abs(rate) < 1e-10 * scale


def _strain_rate_rayleigh(model, q, qdot):
    """D = (1/2) sum_j EA_j int (d eps/dt)^2 dx with eps = u' + (v'^2 + w'^2)/2 (docs/model.md, Eq. 21
    as strain-rate damping), from the shape-function slopes at Gauss points: independent of the
    model's Gram-matrix form. Fixed lengths, so d eps/dt = U'_dot + V' V'_dot + W' W'_dot."""
    nodes, weights = shapes.gauss_legendre_01(48)  # smooth integrand: exact to round-off
    slopes = {"xi": shapes.longitudinal_slope, "eta": shapes.transverse_slope, "nu": shapes.transverse_slope}
    total = 0.0
    for tether, layout in zip(model.system.tethers, model.coordinates.tethers, strict=True):
        rate = np.zeros_like(nodes)
        for kind, slope in slopes.items():
            index = list(getattr(layout, kind))
            rows = slope(nodes, len(index)).T / tether.length  # d/dx of the shape functions
            rate += rows @ qdot[index] * (1.0 if kind == "xi" else rows @ q[index])
        total += 0.5 * tether.axial_stiffness * tether.length * weights @ rate**2
    return total


def test_damping_dissipates_exactly_the_rayleigh_function(tecs_model, tecs_equilibrium):
    """With Eq. (21) damping dH/dt = -2 c D <= 0, D the strain-rate Rayleigh function computed
    independently of the model's damping forces (:func:`_strain_rate_rayleigh`)."""
    rng = np.random.default_rng(12)
    c = 0.9
    for _ in range(5):
        q, qdot = random_state(tecs_model, rng, tecs_equilibrium.state[: tecs_model.n_q])
        rate, scale = _hamiltonian_rate(tecs_model, q, qdot, c)
        expected = -2.0 * c * _strain_rate_rayleigh(tecs_model, q, qdot)
        print(f"dH/dt {rate:.6e}, -2cD {expected:.6e}, relative {abs(rate / expected - 1):.1e}, terms up to {scale:.1e}")
        assert rate < 0.0
        # dH/dt is a sum of terms up to ~3e3 that cancel to ~1e-2: round-off ~1e-16 * 3e3 / 1e-2 ~ 3e-11
        # relative, the measured largest (3.2e-11); asserted with 3x.
        assert rate == pytest.approx(expected, rel=1e-10)


def _richardson_jacobian(fun, z, relative_step=1e-2):
    """Central differences with one Richardson step (error O(h^4)), column by column."""
    columns = []
    for k, h in enumerate(np.maximum(np.abs(z), 1.0) * relative_step):
        e = np.zeros_like(z)
        e[k] = 1.0

        def diff(step, e=e):
            return (fun(z + step * e) - fun(z - step * e)) / (2 * step)

        columns.append((4.0 * diff(h / 2) - diff(h)) / 3.0)
    return np.column_stack(columns)


def test_exact_jacobians_match_central_differences():
    """Exact Jacobians of f and M (CasADi AD) vs central differences, for a system with every feature,
    and A, B of Eq. (30) assembled from them vs the model's own linearisation.

    The state derivative itself is not differenced: M^-1 amplifies round-off (cond(M) ~ 1e7 here)
    beyond what central differences can resolve, so the test differences the equations M, f instead.
    """
    deploy = tc.Tether(2.0e3, 6.0e-3, 61575.2, tc.Modes(1, 2, 1), "tension")
    system = tc.TetheredSystem(
        (tc.Body(1.0e4), tc.Body(3.0e5), tc.Body(4.0e3)),
        (tc.Tether(5.0e3, 6.0e-3, 61575.2, tc.Modes(2, 1, 1)), deploy),
        tc.Orbit(semi_major_axis=7.0e6, eccentricity=0.05),
    )
    model = tc.Model(system)
    n, m = model.n_q, model.n_u
    rng = np.random.default_rng(5)
    q, qdot = random_state(model, rng)
    q[model.coordinates.index("length_2")] = 2.1e3
    q[model.coordinates.index("xi_1_1")] += 30.0
    q[model.coordinates.index("xi_2_1")] += 10.0
    u = rng.uniform(-10.0, 10.0, m)
    t, c = 1234.0, 0.5
    z = np.concatenate([q, qdot, u])

    qs, qds, us = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("u", m)
    accel = ca.SX.sym("a", n)
    force = model.forces(qs, qds, us, t, c)
    inertia = ca.mtimes(model.mass_matrix(qs, t), accel)
    exact = ca.Function("J", [qs, qds, us, accel], [ca.jacobian(force, ca.vertcat(qs, qds, us)), ca.jacobian(inertia, qs)])
    qddot = model.acceleration(q, qdot, u, t, c)
    df_exact, dm_exact = (np.array(v) for v in exact(q, qdot, u, qddot))

    df_fd = _richardson_jacobian(lambda zz: np.array(model.forces(zz[:n], zz[n : 2 * n], zz[2 * n :], t, c)).ravel(), z)
    dm_fd = _richardson_jacobian(lambda qq: np.array(model.mass_matrix(qq, t)) @ qddot, q)
    # Richardson differences at h = 1e-2 |z|: truncation O(h^4) and round-off ~1e-12; measured ~1e-8.
    for exact_j, approx_j in ((df_exact, df_fd), (dm_exact, dm_fd)):
        scale = np.abs(exact_j).max(axis=0, keepdims=True) + 1e-300
        assert np.all(np.abs(exact_j - approx_j) <= 1e-6 * scale)

    mass = np.array(model.mass_matrix(q, t))
    lin = tc.linearize_at(model, q, qdot, u, t, c)
    lower_q = np.linalg.solve(mass, df_exact[:, :n] - dm_exact)
    lower_qdot = np.linalg.solve(mass, df_exact[:, n : 2 * n])
    expected_a = np.block([[np.zeros((n, n)), np.eye(n)], [lower_q, lower_qdot]])
    expected_b = np.vstack([np.zeros((n, m)), np.linalg.solve(mass, df_exact[:, 2 * n :])])
    np.testing.assert_allclose(lin.A, expected_a, rtol=1e-7, atol=1e-9 * np.abs(expected_a).max())
    np.testing.assert_allclose(lin.B, expected_b, rtol=1e-7, atol=1e-9 * np.abs(expected_b).max())
