"""The extended Kalman filter (``tc.controllers.with_ekf``): at the operating point it is the
steady-state discrete Kalman filter of ``with_estimator``; in the nonlinear loop through noisy
sensors it finds an initial libration it was not told, reproducibly by seed, behind an LQR or an MPC
(output-feedback MPC); at 0.4 rad it estimates better than the linear filter on the same readings,
and during a deployment it follows the libration that the linear filter loses; bad input is refused
by name.

Plants: the rigid reeled dumbbell of tests/test_lqg.py (theta, phi, length; its sensors every 5 s),
the rigid fixed-length dumbbell of tests/systems.py (theta, phi) left to librate, and a rigid
dumbbell whose tether is paid out by a prescribed law (theta, phi)."""

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.system.profiles import PaperEq32

from .systems import DUMBBELL, RIGID
from .test_lqg import INPUTS, PERIOD, _sensors
from .test_lqg import plant as lqg_plant  # noqa: F401 (the shared module fixture)


@pytest.fixture(scope="module")
def filters(lqg_plant):  # noqa: F811
    model, lin, _ = lqg_plant
    state_feedback = tc.controllers.lqr(lin, INPUTS, sample_time=PERIOD)
    linear = tc.controllers.with_estimator(state_feedback, lin, _sensors())
    return model, lin, state_feedback, linear, tc.controllers.with_ekf(state_feedback, lin, _sensors())


def _relative(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def test_at_the_operating_point_it_is_the_steady_state_kalman_filter(filters):
    """Fed the operating point's readings for 800 samples (4000 s) the estimate stays there (H = C,
    Phi = A_d) and the Riccati recursion from the default P-_0 converges to with_estimator's P:
    measured 4.3e-11 (P-) and 5.7e-11 (K) relative, limited by the flow's tolerance (its Phi equals
    expm's A_d to 8.1e-10 at 1e-8; 1.2e-12 at tolerance 1e-10); after 200 samples still 5.2e-5.
    Bounds 1e-9 and, for Phi, 1e-8."""
    _, lin, _, linear, ekf = filters
    design = linear.design
    for k in range(800):
        u = ekf.update(k * PERIOD, design.y0)
    nominal = linear.design.lin.inputs  # the LQR's inputs at the operating point
    np.testing.assert_allclose(u, nominal, rtol=0.0, atol=1e-12 * np.abs(nominal).max())
    assert np.abs(ekf.estimate - lin.state).max() <= 1e-12 * np.abs(lin.state).max()
    assert _relative(ekf.predicted_covariance, design.P) < 1e-9
    assert _relative(ekf.gain, design.K_f) < 1e-9
    flow = ekf._flow
    _, sensitivity, _ = flow.sensitivities(flow.to_scaled(lin.state), span=flow.rate * PERIOD, held=ekf._held)
    assert _relative(flow.sensitivity_to_si(sensitivity), design.A_d) < 1e-8
    np.testing.assert_array_equal(ekf.design.Q_d, design.Q_d)
    np.testing.assert_array_equal(ekf.design.R_d, design.R_d)


def test_small_librations_keep_the_gain_near_the_linear_filters(filters):
    """In the nonlinear loop with the sampled LQR from 1e-4 rad over 2000 s (400 samples; noise
    1e-4 rad, 0.1 m; seed 0) the gain and covariance end near with_estimator's steady state:
    measured 1.4e-4 (K) and 1.0e-4 (P-) relative, the estimate moving H and Phi with the noise's
    1e-4 rad; bounds 1e-3 for both."""
    model, _, _, linear, ekf = filters
    result = tc.simulate(model, 2000.0, {"theta_1": 1e-4, "phi_1": 1e-4}, controller=ekf, progress=False, seed=0)
    assert result.status == "completed"
    assert _relative(ekf.gain, linear.design.K_f) < 1e-3
    assert _relative(ekf.predicted_covariance, linear.design.P) < 1e-3


def test_an_unknown_libration_is_found_through_noisy_sensors(filters):
    """From theta = phi = 0.05 rad, which the EKF does not know (it starts at the operating point
    with P-_0 = (0.01 rad)^2 on the angles), in the loop with the sampled LQR over 2000 s: the first
    reading corrects the angles (errors 7.6e-6 and 1.8e-5 rad at t = 0), the rates take a few samples;
    after 100 s (20 samples) the largest angle estimation error is 1.3e-4 rad (readings' noise
    1e-4 rad; bound 3e-4) and the largest libration over the last quarter, 7.7e-3 rad, is below half
    the start.
    The same seed gives the same run bit for bit, another seed another run."""
    model, _, _, _, ekf = filters
    start = {"theta_1": 0.05, "phi_1": 0.05}
    times = np.linspace(0.0, 2000.0, 101)[:-1]  # every 20 s, at samples (the last would hold the previous estimate)
    result = tc.simulate(model, 2000.0, start, controller=ekf, t_eval=times, progress=False, seed=0)
    assert result.status == "completed"
    assert np.abs(result["estimation_error_theta_1"][0]) < 1e-3
    late = times >= 100.0
    error = max(np.abs(result[f"estimation_error_{k}"][late]).max() for k in ("theta_1", "phi_1"))
    assert error < 3e-4, error
    assert max(np.abs(result[k][75:]).max() for k in ("theta_1", "phi_1")) < 0.5 * 0.05
    short = np.linspace(0.0, 200.0, 11)[:-1]
    again = [tc.simulate(model, 200.0, start, controller=ekf, t_eval=short, progress=False, seed=s) for s in (0, 0, 1)]
    np.testing.assert_array_equal(again[0]["estimate_theta_1"], again[1]["estimate_theta_1"])
    np.testing.assert_array_equal(again[0]["theta_1"], again[1]["theta_1"])
    assert np.abs(again[0]["estimate_theta_1"] - again[2]["estimate_theta_1"]).max() > 1e-6


def test_an_mpc_behind_the_ekf_settles_the_unknown_libration_as_from_the_state(filters):
    """Output-feedback MPC: the MPC (horizon 10 samples) fed by the EKF from the same unknown
    0.05 rad start over 2000 s settles the librations as the MPC fed the true state does: largest
    |theta| over the last quarter 7.70e-3 rad against 7.65e-3 (|phi| 6.71e-3 both); bound 1.05x,
    about the estimation error over that amplitude (2 %). The estimate tracks the truth after
    100 s (largest angle error measured 1.3e-4 rad; bound 3e-4, as for the LQR above)."""
    model, lin, _, _, _ = filters
    start = {"theta_1": 0.05, "phi_1": 0.05}
    times = np.linspace(0.0, 2000.0, 101)[:-1]
    mpc = tc.controllers.mpc(lin, INPUTS, sample_time=PERIOD, horizon=10)
    runs = {
        "estimated": tc.controllers.with_ekf(mpc, lin, _sensors()),
        "state": tc.controllers.mpc(lin, INPUTS, sample_time=PERIOD, horizon=10),  # its own: an MPC keeps its warm start
    }
    results = {
        name: tc.simulate(model, 2000.0, start, controller=law, t_eval=times, progress=False, seed=0)
        for name, law in runs.items()
    }
    late = {name: max(np.abs(r[k][75:]).max() for k in ("theta_1", "phi_1")) for name, r in results.items()}
    assert all(r.status == "completed" for r in results.values())
    assert late["estimated"] < 1.05 * late["state"], late
    after = times >= 100.0
    error = max(np.abs(results["estimated"][f"estimation_error_{k}"][after]).max() for k in ("theta_1", "phi_1"))
    assert error < 3e-4, error


class _Hold(tc.SampledController):
    """No control: thrust_2_y held at 0 N, so every filter sees the same free libration."""

    input_names = ("thrust_2_y",)
    sample_time = PERIOD

    def compute(self, t, x):
        return [0.0]


def test_at_large_librations_the_ekf_beats_the_linear_filter():
    """The rigid 1 km dumbbell librating freely at 0.4 rad in and out of plane for 4000 s, read by
    both filters (los_theta_1, los_phi_1, 1e-4 rad every 5 s; the same readings: seed 0, no control).
    rms estimation errors over the second half, at the samples, EKF against the linear filter:
    measured theta 4.5e-5 vs 1.8e-4 rad, phi 4.5e-5 vs 1.4e-4 rad, theta' 1.0e-6 vs 1.1e-5 rad/s,
    phi' 1.1e-6 vs 8.1e-6 rad/s: the linear prediction misses the libration's nonlinearity. Bounds:
    the EKF at most half the linear filter's, and its angle error below the noise (1e-4 rad)."""
    model = tc.Model(tc.loads_system(DUMBBELL + RIGID))
    lin = tc.linearize(model)
    sensors = [tc.Sensor("los_theta_1", noise=1e-4), tc.Sensor("los_phi_1", noise=1e-4)]
    times = np.linspace(0.0, 4000.0, 201)[:-1]
    rms = {}
    for name, wrap in (("ekf", tc.controllers.with_ekf), ("linear", tc.controllers.with_estimator)):
        result = tc.simulate(
            model, 4000.0, {"theta_1": 0.4, "phi_1": 0.4}, controller=wrap(_Hold(), lin, sensors), t_eval=times, progress=False
        )
        assert result.status == "completed"
        rms[name] = {k: np.sqrt(np.mean(result[f"estimation_error_{k}"][100:] ** 2)) for k in lin.state_names}
    for state in lin.state_names:
        assert rms["ekf"][state] < 0.5 * rms["linear"][state], (state, rms)
    assert max(rms["ekf"]["theta_1"], rms["ekf"]["phi_1"]) < 1e-4


def test_bad_input_is_named(filters):
    _, lin, state_feedback, linear, _ = filters
    continuous = tc.controllers.lqr(lin, INPUTS)
    size = lin.A.shape[0]

    def build(controller=state_feedback, sensors=None, **options):
        return tc.controllers.with_ekf(controller, lin, _sensors() if sensors is None else sensors, **options)

    cases = [
        ("lin", lambda: tc.controllers.with_ekf(state_feedback, lin.model, _sensors())),
        ("controller", lambda: build(continuous)),
        ("controller", lambda: build(linear)),
        ("sensors[0].noise", lambda: build(sensors=_sensors(noise=0.0))),
        ("sensors[0].sample_period", lambda: build(sensors=_sensors(period=np.pi * PERIOD))),
        ("sensors", lambda: build(sensors=_sensors()[1:2])),
        ("noise['theta_9']", lambda: build(noise={"theta_9": 1.0})),
        ("initial", lambda: build(initial=[0.1])),
        ("initial['theta_9']", lambda: build(initial={"theta_9": 0.1})),
        ("initial['theta_1']", lambda: build(initial={"theta_1": float("nan")})),
        ("covariance", lambda: build(covariance=np.eye(size - 1))),
        ("covariance", lambda: build(covariance=-np.eye(size))),
        ("covariance", lambda: build(covariance=np.triu(np.ones((size, size))))),
        ("tolerance", lambda: build(tolerance=0.0)),
    ]
    for field, make in cases:
        with pytest.raises(tc.InputError) as error:
            make()
        assert error.value.field == field, field
    ekf = build(initial={"theta_1": 0.01}, covariance=2.0 * np.eye(size))
    assert ekf.design.initial_state[0] == 0.01 and ekf.predicted_covariance[0, 0] == 2.0


def test_during_a_deployment_the_ekf_follows_the_libration_the_linear_filter_loses():
    """A rigid tether paid out from 1 km to 6 km in 3000 s (Eq. 32's law, prescribed) between 5000 kg
    and 500 kg, from theta = phi = 0.05 rad, which neither filter knows: the sampled LQR on
    thrust_2_y, thrust_2_z (weights 100 1/N^2, designed at t = 0 by ``tc.linearize_at``: the system
    has no equilibrium) behind the EKF and behind the linear filter of the same linear model, sensors
    los_theta_1, los_phi_1 (1e-4 rad every 5 s, seed 0), 4000 s. The Coriolis force of the payout
    swings theta to -0.20 rad, and the EKF, whose prediction is the time-dependent nonlinear flow,
    follows it: its largest angle error after 100 s is 1.3e-4 rad (bound 3e-4, as for the fixed
    tether above). The linear filter, whose prediction is the 1 km tether's linear model, errs by
    2.5e-3 rad, 19 times as much (bound: at least 10 times). The tether ends at 6 km (to 1e-9 m)."""
    profile = PaperEq32(final_length=6.0e3, duration=3000.0)
    tether = tc.Tether(1.0e3, 0.0, 1.0e9, tc.Modes(0, 0, 0), "prescribed", profile, "lower")
    model = tc.Model(tc.TetheredSystem((tc.Body(5000.0), tc.Body(500.0)), (tether,), tc.Orbit(radius=6.778e6)))
    lin = tc.linearize_at(model, np.zeros(model.n_q))
    inputs = ["thrust_2_y", "thrust_2_z"]
    sensors = [tc.Sensor("los_theta_1", noise=1e-4), tc.Sensor("los_phi_1", noise=1e-4)]
    times = np.arange(0.0, 4000.0, 20.0)  # at samples
    after = times >= 100.0
    largest = {}
    for name, wrap in (("ekf", tc.controllers.with_ekf), ("linear", tc.controllers.with_estimator)):
        law = wrap(tc.controllers.lqr(lin, inputs, sample_time=5.0, weights=dict.fromkeys(inputs, 100.0)), lin, sensors)
        result = tc.simulate(model, 4000.0, {"theta_1": 0.05, "phi_1": 0.05}, controller=law, t_eval=times, progress=False)
        assert result.status == "completed"
        assert abs(result.lengths[-1, 0] - 6.0e3) < 1e-9
        largest[name] = max(np.abs(result[f"estimation_error_{k}"][after]).max() for k in ("theta_1", "phi_1"))
        if name == "ekf":
            assert result["theta_1"].min() < -0.15  # the payout's swing, which the linear model does not hold
    assert largest["ekf"] < 3e-4, largest
    assert largest["linear"] > 10.0 * largest["ekf"], largest
