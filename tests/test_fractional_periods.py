"""Sensor periods that are a ratio p / q of the controller's sample time (``sim.reading_pattern``):
the modular pattern against a brute-force search for each sample's newest reading, the simulator
handing over exactly those readings, the linear filter exact on its own model where the periods
rounded to whole samples are not, and the EKF converging to the linear filter's periodic gain.

Plants: the rigid reeled dumbbell of tests/test_lqg.py (theta, phi, length; the controller every
50 s as in tests/test_fractional_latency.py) and, for the simulator's readings, the rigid 1 km
dumbbell of tests/systems.py."""

import dataclasses
import math

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.sim.reading_pattern import ReadingPattern

from .systems import DUMBBELL, RIGID
from .test_fractional_latency import PERIOD, _noiseless_errors
from .test_fractional_latency import regulator as regulator  # noqa: F401 (the shared module fixture)
from .test_lqg import _sensors
from .test_lqg import plant as lqg_plant  # noqa: F401
from .test_sensor_rates import _Recording

# theta every 1.5 T, 20 s late; phi every 2 T / 3 (faster than the controller); the length every 2.5 T
RATES = ((1.5, 20.0), (2.0 / 3.0, 0.0), (2.5, 0.0))  # (period / T, latency [s])


def _newest(period: float, latency: float, t: float, clamped: bool = True) -> float:
    """The time [s] the newest reading at t [s] was taken, by search: the largest j P - L with
    j P <= t (the sensor's clock reads at j P - L and delivers L later); where ``clamped``, 0 where
    that is negative (the plant at rest before the run)."""
    j = 0
    while (j + 1) * period <= t * (1.0 + 1e-12):
        j += 1
    return max(0.0, j * period - latency) if clamped else j * period - latency


def _rated(rates=RATES) -> list:
    return [
        dataclasses.replace(s, sample_period=ratio * PERIOD, latency=lag)
        for s, (ratio, lag) in zip(_sensors(), rates, strict=True)
    ]


@pytest.mark.parametrize(
    ("ratio", "latency"), [(1.5, 0.0), (1.5, 7.0), (2.0 / 3.0, 3.0), (0.25, 0.0), (3.0, 25.0), (1.0, 0.0), (7.0 / 3.0, 40.0)]
)
def test_the_pattern_gives_each_sample_its_newest_reading(ratio, latency):
    """Over 4 hyper-periods of samples (T = 10 s): fresh exactly where the brute-force search's
    reading instant changes (a reading due before t = 0 is fresh too, and gets the plant at t = 0),
    the age t_k minus that instant (to 1e-9 s: the ratio's float), d T - delta with delta in [0, T),
    and no fresh reading older than ``depth`` samples."""
    sample_time = 10.0
    pattern = ReadingPattern.of([tc.Sensor("los_theta_1", sample_period=ratio * sample_time, latency=latency)], sample_time)
    previous = None
    for k in range(4 * pattern.hyper_period):
        t = k * sample_time
        taken = _newest(ratio * sample_time, latency, t, clamped=False)
        fresh, age = pattern.at(k)
        assert bool(fresh[0]) == (previous is None or taken != previous), k
        if fresh[0]:
            assert abs(age[0] - (t - taken)) <= 1e-9, (k, age, t - taken)
            _, delays, offsets = pattern.phase(k)
            assert abs(delays[0] * sample_time - offsets[0] - age[0]) <= 1e-9 and 0.0 <= offsets[0] < sample_time
            assert delays[0] <= pattern.depth
        previous = taken


def test_the_simulator_hands_each_sample_the_newest_reading():
    """Noise 0, the rigid dumbbell librating from 0.03 rad for 400 s (40 samples of 10 s):
    los_theta_1 every 15 s, 4 s late, biased 1e-3 rad; los_phi_1 every 20/3 s. Each sample's reading
    is h(x) + bias at the brute-force instant (the same CasADi output: 1e-12 rad of round-off)."""
    model = tc.Model(tc.loads_system(DUMBBELL + RIGID))
    periods, latencies = (15.0, 20.0 / 3.0), (4.0, 0.0)
    sensors = [
        tc.Sensor("los_theta_1", bias=1e-3, sample_period=15.0, latency=4.0),
        tc.Sensor("los_phi_1", sample_period=20.0 / 3.0),
    ]
    controller = _Recording(sensors)
    instants = {_newest(p, lag, 10.0 * k) for k in range(40) for p, lag in zip(periods, latencies, strict=True)}
    times = np.unique(np.concatenate([np.arange(0.0, 401.0, 10.0), sorted(instants)]))
    result = tc.simulate(model, 400.0, {"theta_1": 0.03, "phi_1": 0.02}, controller=controller, t_eval=times, progress=False)
    assert result.status == "completed" and len(controller.given) == 40

    def true(name, t):
        k = int(np.argmin(np.abs(result.t - t)))
        assert abs(result.t[k] - t) <= 1e-9
        return float(np.array(tc.output_model(model, [name])(result.state[k], result.inputs[k], t, 0.0)[0]).ravel()[0])

    for t, y in controller.given:
        for i, (name, bias) in enumerate((("los_theta_1", 1e-3), ("los_phi_1", 0.0))):
            assert y[i] == pytest.approx(true(name, _newest(periods[i], latencies[i], t)) + bias, abs=1e-12), (t, name)


def test_the_filter_is_exact_on_its_own_model_where_the_rounded_periods_are_not(regulator):  # noqa: F811
    """The loop of the exact zero-order-hold linear model (T = 50 s), readings noise-free at the
    brute-force instants of ``RATES`` (theta every 75 s and 20 s late, phi every 33.3 s, the length
    every 125 s: a hyper-period of 30 samples), from 5e-3 rad in theta and phi. After 150 samples the
    filter told the true periods has phi to 3.6e-23 rad (round-off: its model is the plant's), theta
    to 1.4e-6 rad and the length to 5.2e-4 m (still decaying); told the periods rounded to whole
    samples (2 T, T, 3 T), 1.3e-10 rad, 2.7e-4 rad and 0.11 m (measured). Bounds: phi 1e-15 against
    more than 1e-11; theta and the length at least 20 times closer (measured 200 times)."""
    _, lin, feedback = regulator
    aware = tc.controllers.with_estimator(feedback, lin, _rated())
    assert aware.design.filter.hyper_period == 30 and aware.design.pattern.depth == 1
    rounded = tc.controllers.with_estimator(feedback, lin, _rated(((2.0, 20.0), (1.0, 0.0), (3.0, 0.0))))
    measured = aware.design.lin

    def taken(k, i):
        ratio, lag = RATES[i]
        return _newest(ratio * PERIOD, lag, k * PERIOD)

    exact, off = (_noiseless_errors(c, measured, 151, taken)[150] for c in (aware, rounded))
    assert exact[1] < 1e-15 < 1e-11 < off[1], (exact, off)
    assert 20.0 * exact[0] < off[0] and 20.0 * exact[2] < off[2], (exact, off)


def test_the_ekf_at_the_operating_point_follows_the_periodic_filter(regulator):  # noqa: F811
    """Fed the operating point's readings for 2 hyper-periods beyond 600 samples, the EKF, which reads
    the flow between samples with its sensitivity, has the linear filter's gain K[k mod 30] (from the
    matrix exponential) at every phase: measured 1.7e-10 relative at the worst phase; bound 1e-8 (the
    flow's tolerance, as for the fractional latencies). Before the lifted P[0] was refined by the
    recursion it was 6.6e-6 at phase 0 (the lifted equation of 30 samples solved to 3.8e-5)."""
    _, lin, feedback = regulator
    sensors = _rated()
    linear = tc.controllers.with_estimator(feedback, lin, sensors).design
    ekf = tc.controllers.with_ekf(feedback, lin, sensors)
    gaps = []
    for k in range(660):
        ekf.update(k * PERIOD, linear.y0)
        if k >= 600:
            reference = linear.filter.K[k % 30]
            gaps.append(np.abs(ekf.gain - reference).max() / np.abs(reference).max())
    assert max(gaps) < 1e-8, max(gaps)


def test_a_period_must_be_a_ratio_of_the_sample_time():
    """pi T has none with q <= 1000 to 1e-9; 1.001 T is 1001 / 1000."""
    with pytest.raises(tc.InputError) as error:
        ReadingPattern.of([tc.Sensor("los_phi_1"), tc.Sensor("los_theta_1", sample_period=math.pi)], 1.0, "controller.sensors")
    assert error.value.field == "controller.sensors[1].sample_period"
    assert ReadingPattern.of([tc.Sensor("los_theta_1", sample_period=1.001)], 1.0).ratios == ((1001, 1000),)


def test_in_the_nonlinear_loop_the_readings_of_their_own_periods_are_followed(regulator):  # noqa: F811
    """The sampled LQR behind the filter of ``RATES`` in the nonlinear loop, from 5e-3 rad over 6000 s
    (seed 0): the simulator and the filter place every reading alike, so the rms angle errors after
    2000 s stay near the readings' noise (1e-4 rad): measured 2.0e-4 (theta, fresh every 75 s and 20
    s late) and 9.8e-5 rad (phi); bound 2.5e-4 rad, as for the fractional latencies. The filter
    told the periods rounded (2 T, T, 3 T), on the same readings, takes length readings up to 100 s
    old for fresh ones: its length estimate is 84 m off when the tether goes slack at 754 s
    (measured; told the rounded periods and read at them, it completes)."""
    model, lin, feedback = regulator
    results = {}
    for told, rates in (("aware", RATES), ("rounded", ((2.0, 20.0), (1.0, 0.0), (3.0, 0.0)))):
        controller = tc.controllers.with_estimator(feedback, lin, _rated(rates))
        controller.sensors = tuple(_rated())  # the simulator reads at the true periods either way
        times = np.arange(0.0, 6000.0, PERIOD)
        start = {"theta_1": 5e-3, "phi_1": 5e-3}
        if told == "aware":
            results[told] = tc.simulate(model, 6000.0, start, controller=controller, t_eval=times, progress=False)
        else:
            with pytest.warns(RuntimeWarning, match="tether 1 went slack"):
                results[told] = tc.simulate(model, 6000.0, start, controller=controller, t_eval=times, progress=False)
    aware = results["aware"]
    assert aware.status == "completed" and results["rounded"].status == "slack"
    late = aware.t >= 2000.0
    rms = [np.sqrt(np.mean(aware[f"estimation_error_{k}"][late] ** 2)) for k in ("theta_1", "phi_1")]
    assert max(rms) < 2.5e-4, rms


def test_a_hyper_period_too_long_for_the_linear_filter_points_to_the_ekf(regulator):  # noqa: F811
    """Periods 1.001 T and T: a hyper-period of 1001 samples; with_estimator refuses (naming
    ``sensors``), with_ekf takes it."""
    _, lin, feedback = regulator
    sensors = _rated(((1.001, 0.0), (1.0, 0.0), (1.0, 0.0)))
    with pytest.raises(tc.InputError) as error:
        tc.controllers.with_estimator(feedback, lin, sensors)
    assert error.value.field == "sensors" and "with_ekf" in str(error.value)
    assert tc.controllers.with_ekf(feedback, lin, sensors).design.pattern.hyper_period == 1001
