"""A continuous law at samples (``tc.controllers.sampled``): Rupp's reel law held every T seconds
tends to the continuous loop to first order in T, and, held, it takes an extended Kalman filter in
front of it: through a reel deployment from 1 to 6 km the EKF follows the librations, the length and
its rate, where the linear filter of the start's model loses them and the deployment with them."""

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.errors import InputError
from tethercontrol.system.profiles import PaperEq32

DURATION = 4000.0  # s
START = {"theta_1": 0.05, "phi_1": 0.05}  # rad
TIMES = np.arange(0.0, DURATION, 20.0)  # at the samples of every period below


@pytest.fixture(scope="module")
def reel():
    """A rigid 1 km tether on a tension-controlled reel between 5000 kg and 500 kg, and Rupp's law
    paying it out to 6 km in 3000 s along Eq. (32)'s profile."""
    tether = tc.Tether(1.0e3, 0.0, 1.0e9, tc.Modes(0, 0, 0), "tension", None, "lower")
    model = tc.Model(tc.TetheredSystem((tc.Body(5000.0), tc.Body(500.0)), (tether,), tc.Orbit(radius=6.778e6)))
    law = tc.controllers.rupp(model, ["tension_1"], profile=PaperEq32(final_length=6.0e3, duration=3000.0))
    return model, law


def _run(model, controller):
    result = tc.simulate(model, DURATION, START, controller=controller, t_eval=TIMES, progress=False)
    assert result.status == "completed"
    return result


def test_the_held_law_tends_to_the_continuous_one_to_first_order(reel):
    """Largest differences from the continuous loop over 4000 s: length 13.3 m and theta 1.14e-3 rad
    at T = 5 s, 6.65 m and 5.73e-4 rad at T = 2.5 s (measured ratios 2.003 and 1.993). Bounds: ratio
    1.9-2.1, and the T = 2.5 s length within 10 m."""
    model, law = reel
    continuous = _run(model, law)
    gaps = []
    for period in (5.0, 2.5):
        held = _run(model, tc.controllers.sampled(law, model, period))
        gaps.append(
            (np.abs(held.lengths[:, 0] - continuous.lengths[:, 0]).max(), np.abs(held["theta_1"] - continuous["theta_1"]).max())
        )
    for coarse, fine in zip(*gaps, strict=True):
        assert 1.9 <= coarse / fine <= 2.1
    assert gaps[1][0] < 10.0


def test_through_a_reel_deployment_the_ekf_follows_what_the_linear_filter_loses(reel):
    """The held law (T = 5 s) behind the EKF and behind the linear filter of the 1 km tether's linear
    model (``tc.linearize_at``: no equilibrium while deploying), sensors los_theta_1, los_phi_1 (1e-4
    rad), reel_length_1 (0.1 m), reel_rate_1 (0.01 m/s), seed 0, from 0.05 rad, which neither filter
    knows. The deployment swings theta to -0.65 rad. Largest errors after 100 s, measured: the EKF's
    1.4e-4 rad (angles), 0.105 m and 2.0e-3 m/s; the linear filter's 2.9e-3 rad, 36 m and 0.71 m/s.
    The EKF's deployment ends 0.02 m from the full-state held run's (6672.6 m), the linear filter's
    469 m beyond it. Bounds: 3e-4 rad, 0.3 m, 5e-3 m/s and 0.5 m; the linear filter's angle error at
    least 10 times the EKF's and its end at least 100 m off."""
    model, law = reel
    held = tc.controllers.sampled(law, model, 5.0)
    lin = tc.linearize_at(model, np.array([0.0, 0.0, 1.0e3]))
    sensors = [
        tc.Sensor("los_theta_1", noise=1e-4),
        tc.Sensor("los_phi_1", noise=1e-4),
        tc.Sensor("reel_length_1", noise=0.1),
        tc.Sensor("reel_rate_1", noise=0.01),
    ]
    full_state = _run(model, held).lengths[-1, 0]
    after = TIMES >= 100.0
    errors, ends = {}, {}
    for name, wrap in (("ekf", tc.controllers.with_ekf), ("linear", tc.controllers.with_estimator)):
        result = _run(model, wrap(held, lin, sensors))
        errors[name] = {k: np.abs(result[f"estimation_error_{k}"][after]).max() for k in lin.state_names if k != "theta_1_dot"}
        ends[name] = abs(result.lengths[-1, 0] - full_state)
    ekf, linear = errors["ekf"], errors["linear"]
    assert max(ekf["theta_1"], ekf["phi_1"]) < 3e-4 and ekf["length_1"] < 0.3 and ekf["length_1_dot"] < 5e-3, ekf
    assert ends["ekf"] < 0.5
    assert max(linear["theta_1"], linear["phi_1"]) > 10.0 * max(ekf["theta_1"], ekf["phi_1"]) and ends["linear"] > 100.0


def test_what_sampled_refuses(reel):
    model, law = reel
    with pytest.raises(InputError, match=r"^sample_time: "):
        tc.controllers.sampled(law, model, 0.0)
    with pytest.raises(InputError, match=r"^controller: must be a ContinuousController"):
        tc.controllers.sampled(tc.controllers.sampled(law, model, 5.0), model, 5.0)
    lin = tc.linearize_at(model, np.array([0.0, 0.0, 1.0e3]))
    actuated = tc.controllers.lqr(lin, ["thrust_2_y"], actuators=[tc.Actuator("thrust_2_y", 0.1)])
    with pytest.raises(InputError, match=r"^controller: reads its actuators' states"):
        tc.controllers.sampled(actuated, model, 5.0)
    from .test_measured_control import SYSTEM  # the rigid dumbbell: no length coordinate

    with pytest.raises(InputError, match=r"^controller: designed on a model with 6 states"):
        tc.controllers.sampled(tc.controllers.lqr(lin, ["thrust_2_y"]), SYSTEM, 5.0)


def test_a_held_law_takes_an_actuator_latency_the_continuous_one_cannot(reel):
    """A latency needs a zero-order hold: the continuous law is refused with the way out named, and
    the held one (T = 5 s) runs through a 10 s latency. The reel receives each sample's command 10 s
    after it was issued: at the outputs t = 20, 25, 30, 35 s (each the end of a hold) the command in
    effect is, bit for bit, the law's at the state of t - 15 s, the samples 5, 10, 15, 20 s."""
    model, law = reel
    late = [tc.Actuator("tension_1", 1.0, latency=10.0)]
    with pytest.raises(
        InputError, match=r"^actuators\[0\]\.latency: .*tc\.controllers\.sampled\(controller, model, sample_time\)"
    ):
        tc.simulate(model, 100.0, START, controller=law, actuators=late, progress=False)
    held = tc.controllers.sampled(law, model, 5.0)
    times = np.arange(0.0, 60.0, 5.0)
    run = tc.simulate(model, 60.0, START, controller=held, actuators=late, t_eval=times, progress=False)
    assert run.status == "completed"
    issued = np.concatenate([held.compute(t, run.state[k]) for k, t in enumerate(times[1:5], start=1)])
    np.testing.assert_array_equal(run["command_tension_1"][4:8], issued)
