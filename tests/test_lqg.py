"""LQG (tethercontrol.controllers.estimation) on a rigid reeled dumbbell: separation of the linear
closed loop, the Kalman covariance against scipy's Riccati solver, the nonlinear loop through noisy
sensors against the full-state LQR, and the checks."""

import dataclasses

import numpy as np
import pytest
import scipy.linalg

import tethercontrol as tc

PERIOD = 5.0  # s, the sensors' sample period
INPUTS = ["tension_1", "thrust_2_y", "thrust_2_z"]


def _sensors(period=PERIOD, **change):
    sensors = [
        tc.Sensor("los_theta_1", noise=1e-4, sample_period=period),  # rad
        tc.Sensor("los_phi_1", noise=1e-4, sample_period=period),  # rad
        tc.Sensor("reel_length_1", noise=0.1, sample_period=period),  # m
    ]
    return [dataclasses.replace(sensors[0], **change), *sensors[1:]]


@pytest.fixture(scope="module")
def plant():
    """retrieval_two_body's 20 km reeled tether, rigid: theta, phi, length (6 states)."""
    base = tc.presets.retrieval_two_body()
    system = dataclasses.replace(base, tethers=(dataclasses.replace(base.tethers[0], modes=tc.Modes(0, 0, 0)),))
    model = tc.Model(system)
    lin = tc.linearize(model)
    return model, lin, tc.controllers.lqg(lin, INPUTS, _sensors())


def test_closed_loop_poles_are_the_regulator_and_filter_poles(plant):
    """Separation: eig [[A, -B K], [L C, A - B K - L C]] = eig(A - B K) u eig(A - L C). Measured: the
    largest difference 2.4e-15 of the largest |lambda| (110 Omega_c); tolerance 1e-8."""
    _, lin, controller = plant
    design = controller.design
    a, b, c = design.lin.A, design.lin.B, design.lin.C
    k, gain = design.K, design.L
    loop = np.block([[a, -b @ k], [gain @ c, a - b @ k - gain @ c]])  # plant x, estimate x^
    np.testing.assert_array_equal(loop, design.closed_loop_matrix())
    together = np.sort_complex(np.linalg.eigvals(loop))
    apart = np.sort_complex(np.concatenate([np.linalg.eigvals(a - b @ k), np.linalg.eigvals(a - gain @ c)]))
    scale = np.abs(together).max()
    assert np.abs(together - apart).max() / scale < 1e-8
    assert together.real.max() < 0.0


def test_kalman_covariance_is_the_riccati_solution(plant):
    """P against scipy's solve_continuous_are of (A^T, C^T, G W G^T, R) with W the documented default
    (scale^2 Omega_c^3) and R = sigma^2 T; L = P C^T R^-1. python-control's lqe may call that same
    solver (measured: identical to the last bit), so P is also checked on the equation itself: the
    residual A P + P A^T - P C^T R^-1 C P + G W G^T over its largest term, and P symmetric positive
    definite with A - L C stable (the stabilising solution). Measured residual 3e-14; tolerances 1e-8."""
    _, lin, controller = plant
    design = controller.design
    n = lin.model.n_q
    omega = lin.orbital_rate
    w = np.diag([(0.01 if name.startswith(("theta", "phi")) else 1.0) ** 2 * omega**3 for name in lin.model.coordinate_names])
    r = np.diag([1e-4**2 * PERIOD, 1e-4**2 * PERIOD, 0.1**2 * PERIOD])
    g = np.vstack([np.zeros((n, n)), np.eye(n)])
    np.testing.assert_allclose(design.W, w, rtol=1e-15)
    np.testing.assert_allclose(design.R, r, rtol=1e-15)
    p = scipy.linalg.solve_continuous_are(design.lin.A.T, design.lin.C.T, g @ w @ g.T, r)
    assert np.abs(design.P - p).max() / np.abs(p).max() < 1e-8
    gain = p @ design.lin.C.T @ np.linalg.inv(r)
    assert np.abs(design.L - gain).max() / np.abs(gain).max() < 1e-8
    a, c, q = design.lin.A, design.lin.C, design.P
    terms = [a @ q, q @ a.T, q @ c.T @ np.linalg.solve(r, c @ q), g @ w @ g.T]
    residual = terms[0] + terms[1] - terms[2] + terms[3]
    assert np.abs(residual).max() / max(np.abs(t).max() for t in terms) < 1e-8
    assert np.abs(q - q.T).max() <= 1e-12 * np.abs(q).max() and np.linalg.eigvalsh(0.5 * (q + q.T)).min() > 0.0
    assert np.linalg.eigvals(a - design.L @ c).real.max() < 0.0


def test_the_sampled_loop_tends_to_the_continuous_one_and_a_long_period_is_refused(plant):
    """The loop as the controller runs it (zero-order-hold plant, held filter, one sample of delay)
    differs from exp(M T), M the continuous loop, at second order in T: halving T quarters the
    largest difference (measured ratios 4.0). At the 5 s period its spectral radius is 0.9933; at
    10 s it is 1.66 and lqg refuses the period (the nonlinear loop went slack at 25 s there)."""
    _, lin, controller = plant
    design = controller.design
    loop = design.closed_loop_matrix()
    errors = []
    for period in (0.2, 0.1, 0.05):
        sampled = dataclasses.replace(design, sample_time=period).sampled_closed_loop_matrix()
        errors.append(np.abs(sampled - scipy.linalg.expm(loop * period)).max())
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((3.6 < ratios) & (ratios < 4.4)), ratios
    assert np.abs(np.linalg.eigvals(design.sampled_closed_loop_matrix())).max() < 1.0
    with pytest.raises(tc.InputError) as err:
        tc.controllers.lqg(lin, INPUTS, _sensors(period=10.0))
    assert err.value.field == "sensors[0].sample_period"


def test_librations_decay_through_noisy_sensors(plant):
    """From theta = phi = 0.02 rad over 3000 s (0.55 orbit): the LQG through the sensors (noise 1e-4
    rad, 0.1 m, every 5 s) against the full-state discrete LQR on the same inputs. Measured: the
    largest |theta|, |phi| over the last quarter are 5.2e-3 and 2.6e-4 rad (LQR: 1.1e-3, 8.6e-4)."""
    model, lin, controller = plant
    initial = {"theta_1": 0.02, "phi_1": 0.02}
    times = np.linspace(0.0, 3000.0, 101)
    results = {
        name: tc.simulate(model, 3000.0, initial, controller=law, t_eval=times, progress=False)
        for name, law in [("lqg", controller), ("lqr", tc.controllers.lqr(lin, INPUTS, sample_time=PERIOD))]
    }
    tail = {name: [np.abs(r[k][75:]).max() for k in ("theta_1", "phi_1")] for name, r in results.items()}
    for name, result in results.items():
        assert result.status == "completed", name
        assert max(tail[name]) < 0.5 * 0.02, name
    assert max(tail["lqg"]) < 10.0 * max(tail["lqr"])


def test_lqg_checks_name_the_field(plant):
    _, lin, _ = plant
    cases = [
        ("sensors[0].noise", _sensors(noise=0.0)),
        ("sensors[0].sample_period", _sensors(period=None)),
        ("sensors[0].latency", _sensors(latency=0.5)),
        ("sensors[1].sample_period", [_sensors(period=2.0)[0], *_sensors()[1:]]),
        ("sensors", _sensors()[1:2]),  # phi alone: the unstable length mode is not seen
        ("sensors", "los_phi_1"),
    ]
    for field, sensors in cases:
        with pytest.raises(tc.InputError) as err:
            tc.controllers.lqg(lin, INPUTS, sensors)
        assert err.value.field == field, field
    with pytest.raises(tc.InputError) as err:
        tc.controllers.lqg(lin, INPUTS, _sensors(), noise={"psi_1": 1.0})
    assert err.value.field == "noise['psi_1']"
