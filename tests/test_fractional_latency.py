"""Latencies that are not a whole number of samples in the linear filter (``with_estimator``): a
reading taken delta after sample k - d is C Phi(delta) x_k-d + (C Gamma(delta) + D) u_k-d, exactly
so under the zero-order hold; the filter built on it is exact on its own model (its error decays to
round-off where the rounded latency's does not), and it runs in the nonlinear loop."""

import dataclasses

import numpy as np
import pytest
import scipy.integrate

import tethercontrol as tc
from tethercontrol.controllers.estimation import zero_order_hold
from tethercontrol.controllers.output_feedback import read_between

from .test_lqg import INPUTS, _sensors
from .test_lqg import PERIOD as LQG_PERIOD
from .test_lqg import plant as lqg_plant  # noqa: F401 (the retrieval system's rigid model)

PERIOD = 50.0  # s
LATENCIES = (20.0, 85.0, 0.0)  # s: 0.4 T (d = 1, delta = 30 s), 1.7 T (d = 2, delta = 15 s), none


@pytest.fixture(scope="module")
def regulator(lqg_plant):  # noqa: F811
    model, lin, _ = lqg_plant
    return model, lin, tc.controllers.lqr(lin, INPUTS, sample_time=PERIOD)


def _late(latencies) -> list:
    return [dataclasses.replace(s, sample_period=None, latency=lag) for s, lag in zip(_sensors(), latencies, strict=True)]


def test_a_reading_between_samples_is_the_held_flow_from_the_sample_before(regulator):
    """C' x_k + D' u_k against the readings of the linear model integrated by scipy (RK45 at rtol
    1e-12) from x_k under the held u_k for delta = 30 s: measured 1.8e-13 of the reading; tolerance
    1e-9 (the integrator's)."""
    _, lin, feedback = regulator
    measured = tc.with_sensors(feedback.design.lin, _sensors())
    c, d = read_between(measured, (30.0, 0.0, 30.0))
    x0, u0 = np.array([2e-3, -1e-3, 5.0, 1e-5, 2e-6, 1e-3]), np.array([3.0, 0.2, -0.1])
    flow = scipy.integrate.solve_ivp(lambda t, x: measured.A @ x + measured.B @ u0, (0.0, 30.0), x0, rtol=1e-12, atol=1e-15)
    late = measured.C @ flow.y[:, -1] + measured.D @ u0
    for i in (0, 2):
        assert abs(c[i] @ x0 + d[i] @ u0 - late[i]) <= 1e-9 * abs(late[i])
    np.testing.assert_array_equal(c[1], measured.C[1])  # delta = 0: the plain row


def _latency_instant(k: int, i: int) -> float:
    """The time [s] sensor i's reading for sample k was taken: LATENCIES[i] before it."""
    return k * PERIOD - LATENCIES[i]


def _noiseless_errors(controller, measured, samples: int, taken=_latency_instant, period=PERIOD) -> np.ndarray:
    """|x^ - x| of theta, phi, length at every sample of the exact zero-order-hold linear loop (sample
    time ``period`` [s]), sensor i's reading for sample k noise-free and taken at ``taken(k, i)``
    [s] (at t = 0 where that is earlier)."""
    a_d, b_d = zero_order_hold(measured.A, measured.B, period)
    x = np.array([5e-3, 5e-3, 0.0, 0.0, 0.0, 0.0])
    states, inputs, errors = [], [], []
    for k in range(samples):
        y = np.empty(measured.C.shape[0])
        for i in range(y.size):
            j, delta = divmod(max(0.0, taken(k, i)), period)
            j = int(j)
            if j == k:  # read at the sample: the state now, the input held before it
                y[i] = measured.C[i] @ x + measured.D[i] @ (inputs[-1] if inputs else np.zeros(3))
            else:  # delta after sample j, under the input held from it
                phi, gamma = zero_order_hold(measured.A, measured.B, delta) if delta > 0 else (np.eye(6), np.zeros((6, 3)))
                held = inputs[j] if delta > 0 else (inputs[j - 1] if j else np.zeros(3))
                y[i] = measured.C[i] @ (phi @ states[j] + gamma @ held) + measured.D[i] @ held
        u = controller.update(k * period, y + controller.design.y0) - measured.inputs
        errors.append(np.abs(controller.estimate - x)[:3])
        states.append(x)
        inputs.append(u)
        x = a_d @ x + b_d @ u
    return np.array(errors)


def test_the_filter_is_exact_on_its_own_model_where_the_rounded_latency_is_not(regulator):
    """The loop of the exact zero-order-hold linear model, readings noise-free 20 s, 85 s and 0 s
    late, from 5e-3 rad in theta and phi. After 100 samples the filter told the true latencies has
    phi to 7.8e-18 rad (round-off: its model is the plant's), theta to 7.0e-6 and the length to
    2.6e-3 m; told the latencies rounded to whole samples (0 s, 100 s), 1.6e-8 rad, 1.7e-5 rad,
    8.3e-3 m (measured). Bounds: phi 1e-12 against more than 1e-10; theta and the length at least
    twice as close."""
    _, lin, feedback = regulator
    aware = tc.controllers.with_estimator(feedback, lin, _late(LATENCIES))
    assert aware.design.pattern.delays == (1, 2, 0) and aware.design.pattern.offsets == (30.0, 15.0, 0.0)
    rounded = tc.controllers.with_estimator(feedback, lin, _late([round(lag / PERIOD) * PERIOD for lag in LATENCIES]))
    measured = aware.design.lin
    exact, off = (_noiseless_errors(c, measured, 101)[100] for c in (aware, rounded))
    assert exact[1] < 1e-12 < 1e-10 < off[1], (exact, off)
    assert 2.0 * exact[0] < off[0] and 2.0 * exact[2] < off[2], (exact, off)


def test_in_the_nonlinear_loop_the_late_readings_are_followed(regulator):
    """The sampled LQR behind the filter, readings 20 s and 85 s late, from 5e-3 rad over 6000 s
    (seed 0): the rms angle errors after 2000 s stay at the readings' noise (1e-4 rad): measured
    1.4e-4 (theta) and 1.75e-4 rad (phi), where the same loop without latencies gives 1.0e-4 and
    8.8e-5 (the older readings see the state less well); bound 2.5e-4 rad. The libration has decayed
    there, so what the latency's model buys is below the noise: the exactness above is its test."""
    model, lin, feedback = regulator
    controller = tc.controllers.with_estimator(feedback, lin, _late(LATENCIES))
    times = np.arange(0.0, 6000.0, PERIOD)
    result = tc.simulate(model, 6000.0, {"theta_1": 5e-3, "phi_1": 5e-3}, controller=controller, t_eval=times, progress=False)
    assert result.status == "completed"
    late = result.t >= 2000.0
    rms = [np.sqrt(np.mean(result[f"estimation_error_{k}"][late] ** 2)) for k in ("theta_1", "phi_1")]
    assert max(rms) < 2.5e-4, rms


def test_the_ekf_at_the_operating_point_follows_the_linear_filter_between_samples(regulator):
    """Fed the operating point's readings (20 s, 85 s and 0 s late) for 250 samples, the EKF, which
    reads the flow from x_k-d over delta with its sensitivity, converges to the linear filter's
    gain, which reads C Phi(delta) from the matrix exponential: measured 2.4e-11 relative from
    sample 200 on (the flow's tolerance), where the gain of the latencies rounded to whole samples is
    24 % off; bound 1e-8."""
    _, lin, feedback = regulator
    sensors = _late(LATENCIES)
    linear = tc.controllers.with_estimator(feedback, lin, sensors).design
    ekf = tc.controllers.with_ekf(feedback, lin, sensors)
    assert ekf.design.pattern.offsets == (30.0, 15.0, 0.0)
    for k in range(250):
        ekf.update(k * PERIOD, linear.y0)
    gap = np.abs(ekf.gain - linear.K_f).max() / np.abs(linear.K_f).max()
    assert gap < 1e-8, gap


def test_in_the_nonlinear_loop_the_ekf_reads_between_samples(lqg_plant):  # noqa: F811
    """The EKF behind the sampled LQR every 5 s (tests/test_lqg.py's), every reading 3.5 s late
    (0.7 T), from an unknown 0.05 rad over 1500 s (seed 0): rms angle errors after 100 s, measured
    4.8e-5 and 5.7e-5 rad told the latency, 7.9e-5 and 7.8e-5 told it rounded to one sample (5 s),
    1.0e-4 and 1.2e-4 told none. Bounds: below 1e-4 rad (the readings' noise), and the rounded
    filter's better angle at least 1.2 times the aware filter's worse."""
    model, lin, _ = lqg_plant
    feedback = tc.controllers.lqr(lin, INPUTS, sample_time=LQG_PERIOD)
    late = [dataclasses.replace(s, latency=0.7 * LQG_PERIOD) for s in _sensors()]
    rms = {}
    for name, told in (("aware", late), ("rounded", [dataclasses.replace(s, latency=LQG_PERIOD) for s in _sensors()])):
        controller = tc.controllers.with_ekf(feedback, lin, told)
        controller.sensors = tuple(late)  # the simulator delays the readings 3.5 s either way
        times = np.linspace(0.0, 1500.0, 101)[:-1]
        result = tc.simulate(model, 1500.0, {"theta_1": 0.05, "phi_1": 0.05}, controller=controller, t_eval=times, progress=False)
        assert result.status == "completed"
        rms[name] = [np.sqrt(np.mean(result[f"estimation_error_{k}"][result.t >= 100.0] ** 2)) for k in ("theta_1", "phi_1")]
    assert max(rms["aware"]) < 1e-4, rms
    assert min(rms["rounded"]) > 1.2 * max(rms["aware"]), rms
