"""Sensors of their own period and latency in the sampled filters (``with_estimator``, ``with_ekf``)
and in the simulator: the readings the simulator presents (fresh every m samples, repeated in
between, read d samples late), the filters unchanged without rates or latencies, the periodic
Kalman gain against an independent Riccati recursion, the empirical error covariance of the linear
filter on a simulated linear plant, the extended filter against the periodic one at the operating
point, the latency in the nonlinear loop (and what ignoring it costs), and the refusals.

Plants: the rigid reeled dumbbell of tests/test_lqg.py (theta, phi, length; controller every 5 s)
and, for the simulator's readings, the rigid 1 km dumbbell of tests/systems.py."""

import dataclasses

import numpy as np
import pytest
import scipy.linalg

import tethercontrol as tc
from tethercontrol.sim.contract import MeasuredController

from .systems import DUMBBELL, RIGID
from .test_lqg import INPUTS, PERIOD, _sensors
from .test_lqg import plant as lqg_plant  # noqa: F401 (the shared module fixture)


def _rated(slow=5, late=(0, 0, 0)):
    """The LQG sensors, the reel length every ``slow`` samples, each ``late[i]`` samples late."""
    sensors = _sensors()
    sensors[2] = dataclasses.replace(sensors[2], sample_period=slow * PERIOD)
    return [dataclasses.replace(s, latency=d * PERIOD) for s, d in zip(sensors, late, strict=True)]


@pytest.fixture(scope="module")
def regulator(lqg_plant):  # noqa: F811
    model, lin, _ = lqg_plant
    return model, lin, tc.controllers.lqr(lin, INPUTS, sample_time=PERIOD)


def _relative(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


# --- the simulator's readings ------------------------------------------------------------------


class _Recording(MeasuredController):
    """Holds thrust_2_y at 0 and keeps every (t, y) it is given."""

    input_names = ("thrust_2_y",)
    sample_time = 10.0  # s

    def __init__(self, sensors):
        self.sensors = tuple(sensors)
        self.given = []

    def update(self, t, y):
        self.given.append((t, np.array(y)))
        return np.zeros(1)


def test_a_slow_sensor_is_fresh_every_m_samples_and_repeated_in_between():
    """Noise 0, the rigid dumbbell librating from 0.03 rad for 400 s (40 samples of 10 s):
    los_theta_1 every 3 samples and 1 sample late, los_phi_1 every sample. At the samples k = 0 mod 3
    theta's reading is h(x(t_k - 10 s)) + bias (the same CasADi output; 1e-12 rad of round-off; the
    reading at t = 0 where that is earlier), at the others it is the last one again, bit for bit;
    phi's is its own at every sample; the recorded measured_los_theta_1 holds theta's fresh reading."""
    model = tc.Model(tc.loads_system(DUMBBELL + RIGID))
    sensors = [tc.Sensor("los_theta_1", bias=1e-3, sample_period=30.0, latency=10.0), tc.Sensor("los_phi_1")]
    controller = _Recording(sensors)
    times = np.arange(0.0, 400.0 + 1.0, 5.0)
    result = tc.simulate(model, 400.0, {"theta_1": 0.03, "phi_1": 0.02}, controller=controller, t_eval=times, progress=False)
    assert result.status == "completed" and len(controller.given) == 40

    def true(name, t):
        k = int(np.flatnonzero(result.t == t)[0])
        return float(np.array(tc.output_model(model, [name])(result.state[k], result.inputs[k], t, 0.0)[0]).ravel()[0])

    for k, (t, y) in enumerate(controller.given):
        if k % 3 == 0:
            assert y[0] == pytest.approx(true("los_theta_1", max(0.0, t - 10.0)) + 1e-3, abs=1e-12)
        else:
            assert y[0] == controller.given[k - 1][1][0]
        assert y[1] == pytest.approx(true("los_phi_1", t), abs=1e-12)
    k = int(np.flatnonzero(result.t == 105.0)[0])  # the latest theta reading then: taken at 80 s (sample 90 s)
    assert result["measured_los_theta_1"][k] == pytest.approx(true("los_theta_1", 80.0) + 1e-3, abs=1e-12)


# --- the linear filter -----------------------------------------------------------------------


def test_without_rates_or_latencies_the_linear_filter_is_unchanged(regulator):
    """Every period T (set or unset), no latency: P and K_f are the discrete Riccati solution and its
    gain as computed before the rates (bit for bit: the same scipy call), and 60 samples of random
    readings give the estimates of the former update (y - y0 - D du - C x^-, x^ = x^- + K_f(...),
    x^-+ = A_d x^ + B_d du), to 1e-13 relative (measured 0 at every sample: the same operations)."""
    _, lin, feedback = regulator
    sensors = _sensors()
    for given in (sensors, [dataclasses.replace(s, sample_period=None) for s in sensors]):
        d = tc.controllers.with_estimator(feedback, lin, given).design
        p = scipy.linalg.solve_discrete_are(d.A_d.T, d.lin.C.T, d.Q_d, d.R_d)
        np.testing.assert_array_equal(d.P, p)
        np.testing.assert_array_equal(d.K_f, p @ d.lin.C.T @ np.linalg.inv(d.lin.C @ p @ d.lin.C.T + d.R_d))
        assert d.pattern.periods == (1, 1, 1) and d.pattern.delays == (0, 0, 0)
    controller = tc.controllers.with_estimator(feedback, lin, sensors)
    d = controller.design
    rng = np.random.default_rng(3)
    predicted, held = np.zeros(d.A_d.shape[0]), np.zeros(len(INPUTS))
    for k in range(60):
        y = d.y0 + np.array([1e-4, 1e-4, 0.1]) * rng.standard_normal(3) * 10.0
        controller.update(k * PERIOD, y)
        estimate = predicted + d.K_f @ (y - d.y0 - d.lin.D @ held - d.lin.C @ predicted)
        np.testing.assert_allclose(controller.estimate, estimate, rtol=1e-13, atol=1e-13 * np.abs(estimate).max())
        held = np.asarray(feedback.compute(k * PERIOD, lin.state + estimate), float) - d.lin.inputs
        predicted = d.A_d @ estimate + d.B_d @ held


def _recursion(a, c, q, r, fresh, delays, samples):
    """An independent route: the sequential Kalman covariance recursion on the state augmented with
    its past values (built here), from P = 0 for ``samples`` samples; the last hyper-period's P[j]."""
    n, extra = a.shape[0], max(delays)
    size = n * (extra + 1)
    big_a = np.zeros((size, size))
    big_a[:n, :n] = a
    for b in range(1, extra + 1):
        big_a[b * n : (b + 1) * n, (b - 1) * n : b * n] = np.eye(n)
    big_c = np.zeros((c.shape[0], size))
    for i, d in enumerate(delays):
        big_c[i, d * n : (d + 1) * n] = c[i]
    big_q = scipy.linalg.block_diag(q, np.zeros((size - n, size - n)))
    p, phases = np.zeros((size, size)), []
    hyper = fresh.shape[0]
    for k in range(samples):
        if k >= samples - hyper:
            phases.append(p.copy())
        rows = fresh[k % hyper]
        if rows.any():
            cf = big_c[rows]
            s = cf @ p @ cf.T + r[np.ix_(rows, rows)]
            p = p - p @ cf.T @ np.linalg.solve(s, cf @ p)
        p = big_a @ p @ big_a.T + big_q
        p = 0.5 * (p + p.T)
    return np.array(phases)


@pytest.mark.parametrize("late", [(0, 0, 0), (1, 1, 2)])
def test_a_slow_sensor_gives_the_periodic_riccati_solution(regulator, late):
    """Chord angles every 5 s, the reel length every 25 s (5 samples), without and with latencies
    (angles 1 sample, length 2 samples late): the filter's P[j] (phase-0 from the lifted Riccati
    equation, the others by the recursion) equals the sequential covariance recursion run from P = 0
    for 4000 samples, phase by phase: measured 1.2e-12 (no latency) and 4.2e-12 (latency) of the
    largest entry; bound 1e-10 (the recursion converges like the error's spectral radius per
    hyper-period, 0.899 measured for both: 800 hyper-periods leave round-off). The hyper-period
    closes, P[4] -> P[0] (measured 5.5e-14 and 3.8e-12; bound 1e-10), and the gain of a sample
    without the reel length has a zero column there."""
    _, lin, feedback = regulator
    d = tc.controllers.with_estimator(feedback, lin, _rated(late=late)).design
    f = d.filter
    assert d.pattern.periods == (1, 1, 5) and d.pattern.delays == late and f.hyper_period == 5
    reference = _recursion(d.A_d, d.lin.C, d.Q_d, d.R_d, f.fresh, late, 4000)
    assert _relative(f.P, reference) < 1e-10, _relative(f.P, reference)
    p = f.P[4]
    closed = f.A @ (p - f.K[4] @ f.C[4] @ p) @ f.A.T + f.Q
    assert _relative(closed, f.P[0]) < 1e-10
    assert np.all(f.K[1:, :, 2] == 0.0) and np.abs(f.K[0, :, 2]).max() > 0.0
    assert np.abs(np.linalg.eigvals(d.error_matrix())).max() < 1.0
    np.testing.assert_array_equal(d.P, f.P[0])
    frame, data = d.to_dataframe(), d.to_dict()
    assert frame.shape == d.K_f.shape and data["periods"] == [1, 1, 5] and data["delays"] == list(late)
    assert list(frame.index[-1:]) == (["length_1_dot[k-2]"] if max(late) else ["length_1_dot"])


def test_the_linear_filter_errors_have_the_periodic_covariance(regulator):
    """The filter (reel length every 5 samples and 2 late, angles 1 late, a lower-tension load cell
    1 late, 0.1 N, through D) in a loop with the sampled LQR on the linear held model itself, the
    readings presented as the simulator does (fresh at k = 0 mod m, taken d samples before, under the
    inputs held then), 40,000 samples of process and reading noise (seed 1): the a-priori error of
    each coordinate at the phase-0 samples has P[0]'s variance, measured ratios 0.979-1.003; bound
    +-15 % (8000 samples correlated over about 20: some 400 independent ones, a 7 % standard error on
    a variance)."""
    _, lin, feedback = regulator
    sensors = [*_rated(late=(1, 1, 2)), tc.Sensor("tension_1_lower", noise=0.1, latency=PERIOD)]
    controller = tc.controllers.with_estimator(feedback, lin, sensors)
    d = controller.design
    periods, delays = np.array(d.pattern.periods), np.array(d.pattern.delays)
    n, count = d.A_d.shape[0], 40_000
    rng = np.random.default_rng(1)
    w = rng.multivariate_normal(np.zeros(n), d.Q_d, size=count)
    v = rng.standard_normal((count, len(sensors))) * np.sqrt(np.diag(d.R_d))
    x, states, inputs = np.zeros(n), [], []
    held, errors = np.zeros(len(INPUTS)), []
    for k in range(count):
        states.append(x.copy())
        inputs.append(held.copy())  # held before sample k
        taken = np.maximum(0, (k // periods) * periods - delays)
        y = d.y0 + np.array([d.lin.C[i] @ states[j] + d.lin.D[i] @ inputs[j] + v[j, i] for i, j in enumerate(taken)])
        if k % 5 == 0 and k > 1000:
            errors.append(x - controller._predicted[:n])
        u = controller.update(k * PERIOD, y)
        held = u - d.lin.inputs
        x = d.A_d @ x + d.B_d @ held + w[k]
    ratio = np.var(np.array(errors), axis=0) / np.diag(d.P[:n, :n])
    assert np.all(np.abs(ratio - 1.0) < 0.15), ratio


# --- the extended filter ---------------------------------------------------------------------


def test_the_ekf_at_the_operating_point_follows_the_periodic_filter(regulator):
    """Fed the operating point's readings for 600 samples with the reel length every 5 samples and 2
    late, the angles 1 late: the EKF's augmented gain at a phase-0 and a phase-2 sample equals
    with_estimator's K[j] (measured 6.7e-11 and 7.3e-11 relative), and its prediction from the
    phase-2 sample P[3] (3.6e-11): the flow's tolerance, as without rates (test_extended_kalman.py);
    bound 1e-9."""
    _, lin, feedback = regulator
    sensors = _rated(late=(1, 1, 2))
    linear = tc.controllers.with_estimator(feedback, lin, sensors).design.filter
    ekf = tc.controllers.with_ekf(feedback, lin, sensors)
    y0 = tc.controllers.with_estimator(feedback, lin, sensors).design.y0
    for k in range(603):
        ekf.update(k * PERIOD, y0)
        if k in (600, 603 - 1):
            phase = k % 5
            assert ekf.gain.shape == linear.K[phase].shape
            assert _relative(ekf.gain, linear.K[phase]) < 1e-9, (k, _relative(ekf.gain, linear.K[phase]))
    # after sample 602 (phase 2) the prediction is phase 3's a-priori covariance
    assert _relative(ekf.predicted_covariance, linear.P[3]) < 1e-9
    assert np.abs(ekf.estimate - lin.state).max() <= 1e-12 * np.abs(lin.state).max()


def _latency_runs(model, lin, feedback, delay, aware, seed=0, duration=1500.0):
    late = [dataclasses.replace(s, latency=delay * PERIOD) for s in _sensors()]
    controller = tc.controllers.with_ekf(feedback, lin, late if aware else _sensors())
    controller.sensors = tuple(late)  # the simulator delays the readings either way
    times = np.linspace(0.0, duration, int(duration / 15.0) + 1)[:-1]
    return tc.simulate(
        model, duration, {"theta_1": 0.05, "phi_1": 0.05}, controller=controller, t_eval=times, progress=False, seed=seed
    )


@pytest.mark.parametrize(("delay", "measured"), [(1, (3.8e-5, 4.8e-5, 1.5e-4, 1.7e-4)), (2, (4.2e-5, 5.0e-5, 3.1e-4, 3.3e-4))])
def test_latency_in_the_nonlinear_loop(regulator, delay, measured):
    """The EKF in the loop with the sampled LQR from an unknown 0.05 rad libration over 1500 s,
    readings 1 or 2 samples (5 or 10 s) late (noise 1e-4 rad, 0.1 m; seed 0): modelling the latency,
    the rms angle errors after 100 s stay at the readings' noise (measured, theta and phi, aware then
    ignoring the latency, in ``measured``; bound 1e-4 rad; the largest, measured 1.3e-4 and 1.2e-4
    rad, below 3e-4 rad); a filter that takes the late readings for fresh ones does measurably worse
    (its better angle against the aware filter's worse: measured 3.2 and 6.3 times; bound twice).
    The same seed repeats the run bit for bit, another seed gives another."""
    model, lin, feedback = regulator
    rms = {}
    for aware in (True, False):
        result = _latency_runs(model, lin, feedback, delay, aware)
        assert result.status == "completed"
        late = result.t >= 100.0
        rms[aware] = [np.sqrt(np.mean(result[f"estimation_error_{k}"][late] ** 2)) for k in ("theta_1", "phi_1")]
        if aware:
            assert max(np.abs(result[f"estimation_error_{k}"][late]).max() for k in ("theta_1", "phi_1")) < 3e-4
    assert max(rms[True]) < 1e-4, rms
    assert min(rms[False]) > 2.0 * max(rms[True]), rms
    if delay == 2:
        again = [_latency_runs(model, lin, feedback, delay, True, seed=s, duration=150.0) for s in (0, 0, 1)]
        np.testing.assert_array_equal(again[0]["estimate_theta_1"], again[1]["estimate_theta_1"])
        np.testing.assert_array_equal(again[0]["theta_1"], again[1]["theta_1"])
        assert np.abs(again[0]["estimate_theta_1"] - again[2]["estimate_theta_1"]).max() > 1e-6


def test_a_slow_reel_length_in_the_nonlinear_loop(regulator):
    """The EKF behind the sampled LQR from an unknown 0.05 rad libration over 1500 s (seed 0), the
    reel length read every 25 s (5 samples) instead of every 5 s: the angle errors stay at the
    readings' noise (rms after 100 s measured 3.5e-5 and 4.2e-5 rad, as with every sample; bound
    1e-4) and the length error grows as fewer readings reach it (rms 0.059 m against 0.037 m; bounds:
    more than 1.2 times and below 0.1 m, the reading's noise)."""
    model, lin, feedback = regulator
    times = np.linspace(0.0, 1500.0, 101)[:-1]
    rms = {}
    for slow in (1, 5):
        controller = tc.controllers.with_ekf(feedback, lin, _rated(slow=slow))
        result = tc.simulate(
            model, 1500.0, {"theta_1": 0.05, "phi_1": 0.05}, controller=controller, t_eval=times, progress=False, seed=0
        )
        assert result.status == "completed"
        late = result.t >= 100.0
        rms[slow] = {k: np.sqrt(np.mean(result[f"estimation_error_{k}"][late] ** 2)) for k in ("theta_1", "phi_1", "length_1")}
    assert max(rms[5]["theta_1"], rms[5]["phi_1"]) < 1e-4, rms
    assert 1.2 * rms[1]["length_1"] < rms[5]["length_1"] < 0.1, rms


# --- refusals --------------------------------------------------------------------------------


def test_a_period_that_is_no_ratio_of_the_sample_time_is_refused(regulator):
    """A period pi T or sqrt(2) T has no ratio p / q (q <= 1000) to 1e-9: its readings would fall at
    a new phase of every sample. (Both filters take any latency: tests/test_fractional_latency.py;
    periods of p T / q: tests/test_fractional_periods.py.)"""
    model, lin, feedback = regulator
    sensors = _sensors()
    cases = [[*sensors[:2], dataclasses.replace(sensors[2], sample_period=ratio * PERIOD)] for ratio in (np.pi, np.sqrt(2.0))]
    for wrap in (tc.controllers.with_estimator, tc.controllers.with_ekf):
        for given in cases:
            with pytest.raises(tc.InputError) as error:
                wrap(feedback, lin, given)
            assert error.value.field == "sensors[2].sample_period", wrap
            assert "is not a ratio p / q (q <= 1000) of the controller's sample time 5 s" in str(error.value)
    controller = tc.controllers.with_estimator(feedback, lin, sensors)
    controller.sensors = (dataclasses.replace(sensors[0], sample_period=np.pi * PERIOD), *sensors[1:])
    with pytest.raises(tc.InputError) as error:
        tc.simulate(model, 100.0, controller=controller, progress=False)
    assert error.value.field == "controller.sensors[0].sample_period"
    with pytest.raises(tc.InputError) as error:  # lqg's continuous filter still wants one period and no latency
        tc.controllers.lqg(lin, INPUTS, _rated())
    assert error.value.field == "sensors[2].sample_period"
