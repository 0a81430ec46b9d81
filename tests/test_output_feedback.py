"""Output feedback for sampled controllers (``tc.controllers.with_estimator``): a discrete Kalman
filter on the zero-order-hold Eq. (31) model in front of a sampled LQR or an MPC, on the rigid
reeled dumbbell of tests/test_lqg.py (theta, phi, length), measuring its chord angles and reel length."""

import control
import numpy as np
import pytest
import scipy.linalg

import tethercontrol as tc

from .test_lqg import INPUTS, PERIOD, _sensors
from .test_lqg import plant as lqg_plant  # noqa: F401 (the shared module fixture)

START = {"theta_1": 0.02, "phi_1": 0.02}  # rad
DURATION = 3000.0  # s


@pytest.fixture(scope="module")
def wrapped(lqg_plant):  # noqa: F811
    model, lin, _ = lqg_plant
    state_feedback = tc.controllers.lqr(lin, INPUTS, sample_time=PERIOD)
    return model, lin, state_feedback, tc.controllers.with_estimator(state_feedback, lin, _sensors())


def test_the_filter_is_the_discrete_kalman_filter_of_the_held_model(wrapped):
    """P solves the discrete Riccati equation (residual measured 2.4e-13 of its largest entry; bound
    1e-11), the predictor gain A_d K_f equals python-control's dlqe (an independent route; measured
    3.6e-16 relative, bound 1e-12), and the estimation error contracts from sample to sample
    (spectral radius measured 0.979)."""
    _, _, _, controller = wrapped
    d = controller.design
    a, c, q, r, p = d.A_d, d.lin.C, d.Q_d, d.R_d, d.P
    residual = a @ p @ a.T - p - a @ p @ c.T @ np.linalg.solve(c @ p @ c.T + r, c @ p @ a.T) + q
    assert np.abs(residual).max() < 1e-11 * np.abs(p).max()
    gain, _, _ = control.dlqe(a, np.eye(a.shape[0]), c, q, r)
    np.testing.assert_allclose(a @ d.K_f, gain, rtol=0.0, atol=1e-12 * np.abs(gain).max())
    assert np.abs(np.linalg.eigvals(d.error_matrix())).max() < 1.0
    np.testing.assert_allclose(d.Q_d, d.Q_d.T, atol=0.0)
    assert np.all(scipy.linalg.eigvalsh(d.Q_d) >= -1e-12 * np.abs(d.Q_d).max())


def test_librations_decay_through_the_sensors_and_the_estimate_follows(wrapped):
    """From 0.02 rad over 3000 s: the estimated loop settles the librations as the full-state
    sampled LQR does (largest |theta|, |phi| over the last quarter: measured 5.3e-3 and 2.6e-4 rad
    through the sensors, 1.1e-3 and 8.6e-4 rad from the state; bound half the start for both), and
    the estimate of theta tracks the truth (largest error over the last quarter measured 6.5e-5 rad,
    the LQG's 7.2e-5; bound 3e-4, seed 0)."""
    model, _, state_feedback, controller = wrapped
    times = np.linspace(0.0, DURATION, 101)
    runs = {
        name: tc.simulate(model, DURATION, START, controller=law, t_eval=times, progress=False)
        for name, law in [("estimated", controller), ("state", state_feedback)]
    }
    for result in runs.values():
        assert result.status == "completed"
        assert max(np.abs(result[k][75:]).max() for k in ("theta_1", "phi_1")) < 0.5 * 0.02
    assert np.abs(runs["estimated"]["estimation_error_theta_1"][75:]).max() < 3e-4


def test_an_mpc_runs_through_the_sensors(wrapped):
    model, lin, _, _ = wrapped
    mpc = tc.controllers.mpc(lin, INPUTS, sample_time=PERIOD, horizon=10)
    controller = tc.controllers.with_estimator(mpc, lin, _sensors())
    result = tc.simulate(model, 600.0, START, controller=controller, progress=False)
    assert result.status == "completed" and "estimate_theta_1" in result.signals


def test_bad_input_is_named(wrapped):
    _, lin, state_feedback, controller = wrapped
    continuous = tc.controllers.lqr(lin, INPUTS)
    cases = [
        ("controller", lambda: tc.controllers.with_estimator(continuous, lin, _sensors())),
        ("controller", lambda: tc.controllers.with_estimator(controller, lin, _sensors())),
        ("sensors[0].noise", lambda: tc.controllers.with_estimator(state_feedback, lin, _sensors(noise=0.0))),
        ("sensors[0].sample_period", lambda: tc.controllers.with_estimator(state_feedback, lin, _sensors(period=np.pi * PERIOD))),
        ("sensors", lambda: tc.controllers.with_estimator(state_feedback, lin, _sensors()[1:2])),
    ]
    for field, build in cases:
        with pytest.raises(tc.InputError) as error:
            build()
        assert error.value.field == field, field
