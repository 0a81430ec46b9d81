"""Acceleration limits, latencies and impulse bits of actuators (docs/sensors.md, "Actuators"): the
linear check's loop is python-control's interconnection of plant, Pade delay, second-order element
and gain; a step command through an acceleration and a rate limit gives the parabolic-then-linear
ramp of the closed form; a sampled LQR whose commands arrive three samples late follows the discrete
delayed loop, and its actuators receive exactly the command history shifted; an impulse bit with its
remainder carried delivers the commanded impulse within half a bit.
"""

import re

import control
import numpy as np
import pytest
import scipy.linalg

import tethercontrol as tc
from tethercontrol.errors import InputError
from tethercontrol.system.actuator_declarations import RATE_LOOP

from .test_actuators import ConstantThrust, _same_poles
from .test_actuators import design as design  # noqa: F401 (the retrieval system's continuous LQR design)
from .test_actuators import dumbbell_model as dumbbell_model  # noqa: F401
from .test_lqg import plant as lqg_plant  # noqa: F401 (the fixture the design is built from)


def _element(actuator: tc.Actuator) -> control.StateSpace:
    """One actuator from command to force by python-control: Pade(L, 1), then the lag or the
    second-order element w'' = k (omega (y - w) - w')."""
    omega, k = actuator.bandwidth, RATE_LOOP * actuator.bandwidth
    if actuator.acceleration_limit is None:
        system = control.tf([omega], [1.0, omega])
    else:
        system = control.tf([k * omega], [1.0, k, k * omega])
    if actuator.latency > 0.0:
        system = control.series(control.tf(*control.pade(actuator.latency, 1)), system)
    return control.ss(system)


def _interconnected(lin, gain, actuators) -> np.ndarray:
    by_input = {a.input: a for a in actuators}
    parts = [_element(by_input[name]) if name in by_input else control.ss(control.tf(1.0, 1.0)) for name in lin.input_names]
    plant_ = control.ss(lin.A, lin.B, np.eye(lin.A.shape[0]), 0)
    loop = control.feedback(control.series(control.append(*parts), plant_), gain)
    return np.linalg.eigvals(np.asarray(loop.A))


def test_the_check_with_latencies_and_acceleration_limits_is_the_interconnection(design):  # noqa: F811
    """Measured: the two routes agree to 1.0e-15 of the largest pole; tolerance 1e-12 (round-off of two
    eigendecompositions, as for the plain lags). One pole more per acceleration limit and per latency."""
    actuators = [
        tc.Actuator("tension_1", 0.05, acceleration_limit=1.0, latency=2.0),
        tc.Actuator("thrust_2_z", 0.02, latency=5.0),
        tc.Actuator("thrust_2_y", 0.03, acceleration_limit=0.1),
    ]
    check = design.actuator_check(actuators)
    assert len(check.poles) == design.lin.A.shape[0] + 3 + 2 + 2
    _same_poles(check.poles, _interconnected(design.lin, design.K, actuators), 1e-12)
    entries = check.to_dict()["actuators"]
    assert entries[0]["latency"] == 2.0 and entries[0]["acceleration_limit"] == 1.0 and "latency" not in entries[2]


def test_a_long_latency_destabilises_what_the_lag_alone_leaves_stable(design):  # noqa: F811
    """Behind a lag 100 times faster than the design's fastest pole (|lambda| = 0.128 1/s) the loop
    stays stable; with the Pade delay it turns unstable at |lambda| L = 0.764 (measured by bisection,
    L = 5.97 s): stable at half that latency, unstable at twice it."""
    fastest = float(np.abs(np.linalg.eigvals(design.lin.A - design.lin.B @ design.K)).max())
    fast = 100.0 * fastest
    assert design.actuator_check([tc.Actuator("tension_1", fast)]).stable
    assert design.actuator_check([tc.Actuator("tension_1", fast, latency=0.38 / fastest)]).stable
    assert not design.actuator_check([tc.Actuator("tension_1", fast, latency=1.5 / fastest)]).stable


def test_a_step_through_acceleration_and_rate_limits_is_a_parabola_then_a_ramp(dumbbell_model):  # noqa: F811
    """0.5 N commanded from rest, omega = 0.02 rad/s, rate limit R = 1e-3 N/s, acceleration limit
    A = 1e-5 N/s^2, rate loop k = 10 omega: the wanted rate is R (omega (0.5 - w) > R up to w = 0.45 N),
    so w = A t^2 / 2 until r = R - A / k at t1 = 95 s, then r = R - (A / k) e^(-k (t - t1)) and
    w = w1 + R (t - t1) - (A / k^2) (1 - e^(-k (t - t1))). Measured within 2.3e-8 N over 400 s at the
    default tolerances (1e-8); tolerance 1e-6 N (as for the plain lag). The second differences stay
    within A, the first within R."""
    acceleration, rate, omega = 1e-5, 1e-3, 0.02
    actuator = tc.Actuator("thrust_2_y", omega, rate_limit=rate, acceleration_limit=acceleration)
    times = np.linspace(0.0, 400.0, 401)
    run = tc.simulate(dumbbell_model, 400.0, None, ConstantThrust(), t_eval=times, progress=False, actuators=[actuator])
    k = RATE_LOOP * omega
    t1 = (rate - acceleration / k) / acceleration
    after = np.clip(run.t - t1, 0.0, None)
    ramp = acceleration * t1**2 / 2 + rate * after - acceleration / k**2 * -np.expm1(-k * after)
    expected = np.where(run.t <= t1, acceleration * run.t**2 / 2, ramp)
    np.testing.assert_allclose(run["thrust_2_y"], expected, rtol=0, atol=1e-6)
    assert np.abs(np.diff(run["thrust_2_y"], 2)).max() <= acceleration * (1 + 1e-3)
    assert np.abs(np.diff(run["thrust_2_y"])).max() <= rate * (1 + 1e-6)


class Recording(tc.SampledController):
    """A sampled controller's commands, kept as issued: (t, u) per sample."""

    def __init__(self, inner):
        self.inner, self.input_names, self.sample_time = inner, inner.input_names, inner.sample_time
        self.state_names = inner.state_names
        self.issued: list[tuple[float, np.ndarray]] = []

    def compute(self, t, x):
        u = self.inner.compute(t, x)
        self.issued.append((t, np.array(u, float)))
        return u


def test_a_sampled_lqr_with_a_latency_of_three_samples_is_the_discrete_delayed_loop(dumbbell_model):  # noqa: F811
    """The dumbbell's discrete LQR (T = 500 s, thrust weights 1e8: poles near Omega) on thrust_2_y,
    thrust_2_z through lags of 0.05 rad/s, with latency 3 T, from 1e-3 rad over 40,000 s. The
    actuators receive each command 3 T after its sample (``command_*`` is exactly the issued history
    shifted; before t = 3 T the held 0 N). At the samples theta and phi follow the zero-order-hold
    discretisation of [plant; lags] with three delay stages (|eigenvalue| 0.953; the same design
    without the latency differs by 6 % of the peaks). Measured, relative to each peak: theta 7.0e-5,
    phi 2.2e-4, a tenth of it at a tenth of the amplitude (the model's nonlinearity); tolerances 2e-4
    and 5e-4, far below the latency's own effect."""
    lin = tc.linearize(dumbbell_model)
    inputs, period, stages, omega, duration = ["thrust_2_y", "thrust_2_z"], 500.0, 3, 0.05, 40000.0
    inner = tc.controllers.lqr(lin, inputs, sample_time=period, weights=dict.fromkeys(inputs, 1e8))
    controller = Recording(inner)
    actuators = [tc.Actuator(name, omega, latency=stages * period) for name in inputs]
    times = np.arange(0.0, duration + 1.0, period / 5)
    start = {"theta_1": 1e-3, "phi_1": 5e-4}
    options = {"t_eval": times, "progress": False, "rtol": 1e-10, "atol": 1e-12}
    run = tc.simulate(dumbbell_model, duration, start, controller, actuators=actuators, **options)

    issued = np.array([u for _, u in controller.issued])
    # At a change time the output holds the value before it (the chunk's end), as at every sample.
    latest = (np.ceil((run.t - stages * period) / period - 1e-9) - 1).astype(int)
    nominal = lin.inputs[[lin.input_names.index(name) for name in inputs]]
    expected = np.where(latest[:, None] >= 0, issued[np.clip(latest, 0, None)], nominal)
    np.testing.assert_array_equal(np.column_stack([run[f"command_{name}"] for name in inputs]), expected)

    n = lin.A.shape[0]
    columns = [lin.input_names.index(name) for name in inputs]
    lag = np.diag([omega, omega])
    continuous = np.block([[lin.A, lin.B[:, columns], np.zeros((n, 2))], [np.zeros((2, n)), -lag, lag], [np.zeros((2, n + 4))]])
    step = scipy.linalg.expm(continuous * period)
    phi, gamma = step[: n + 2, : n + 2], step[: n + 2, n + 2 :]
    z, queue, predicted = np.concatenate([run.state[0] - lin.state, np.zeros(2)]), [np.zeros(2)] * stages, []
    for _ in range(int(duration / period)):
        predicted.append(z[:n].copy())
        command = -inner.design.K @ z[:n]
        z = phi @ z + gamma @ queue[-1]
        queue = [command, *queue[:-1]]
    predicted = np.array(predicted)
    at_samples = run.state[np.isin(run.t, np.arange(0.0, duration, period))] - lin.state
    for k, tolerance in ((0, 2e-4), (1, 5e-4)):
        peak = np.abs(predicted[:, k]).max()
        assert np.abs(at_samples[:, k] - predicted[:, k]).max() <= tolerance * peak


class Pulses(tc.SampledController):
    """Commands ``values(t)`` [N] on thrust_2_y every ``sample_time`` s."""

    input_names = ("thrust_2_y",)

    def __init__(self, values, sample_time):
        self.values, self.sample_time = values, sample_time

    def compute(self, t, x):
        return np.array([self.values(t)])


def test_an_impulse_bit_carries_its_remainder_and_delivers_the_commanded_impulse(dumbbell_model):  # noqa: F811
    """A bit b = 0.01 N s at T = 10 s under a command 3.7e-3 sin(t / 50) N over 100 samples: the thruster
    is given whole bits each period (n b / T), and its impulse up to every sample is the commanded one
    within b / 2 (the carried remainder, exact in the arithmetic: tolerance 1e-12 N s for round-off)."""
    bit, period, count = 0.01, 10.0, 100
    controller = Pulses(lambda t: 3.7e-3 * np.sin(t / 50.0), period)
    actuator = tc.Actuator("thrust_2_y", 10.0, impulse_bit=bit)
    times = np.arange(0.0, count * period, period) + period / 2  # mid-period: the value given that period
    run = tc.simulate(dumbbell_model, count * period, None, controller, t_eval=times, progress=False, actuators=[actuator])
    given = run["command_thrust_2_y"][1:] * period  # [N s] per period (t = 0 is added to the outputs)
    pulses = given / bit
    np.testing.assert_allclose(pulses, np.round(pulses), rtol=0, atol=1e-9)
    commanded = 3.7e-3 * np.sin(np.arange(count) * period / 50.0) * period
    assert np.abs(np.cumsum(given) - np.cumsum(commanded)).max() <= bit / 2 + 1e-12
    assert np.abs(pulses).max() >= 1 and np.count_nonzero(pulses) < count  # quantized, not passed through


def test_a_command_below_half_a_bit_delivers_nothing_and_a_steady_one_its_duty_cycle(dumbbell_model):  # noqa: F811
    """One sample at 0.4 b / T, then nothing: the thruster never fires (the force stays exactly 0 N).
    A steady 0.3 b / T fires about every third period: 30 bits in 100 periods, within one."""
    bit, period = 0.01, 10.0
    once = Pulses(lambda t: 0.4 * bit / period if t == 0.0 else 0.0, period)
    actuator = tc.Actuator("thrust_2_y", 1.0, impulse_bit=bit)
    run = tc.simulate(dumbbell_model, 200.0, None, once, progress=False, actuators=[actuator])
    assert not np.any(run["thrust_2_y"]) and not np.any(run["command_thrust_2_y"])
    steady = Pulses(lambda t: 0.3 * bit / period, period)
    times = np.arange(0.0, 1000.0, period) + period / 2
    run = tc.simulate(dumbbell_model, 1000.0, None, steady, t_eval=times, progress=False, actuators=[actuator])
    fired = np.round(run["command_thrust_2_y"][1:] * period / bit)
    assert set(np.unique(fired)) == {0.0, 1.0} and abs(fired.sum() - 30) <= 1


@pytest.mark.parametrize(
    ("arguments", "field"),
    [
        ({"acceleration_limit": 0.0}, "acceleration_limit"),
        ({"latency": -1.0}, "latency"),
        ({"impulse_bit": -0.1}, "impulse_bit"),
        ({"input": "tension_1", "impulse_bit": 0.1}, "impulse_bit"),
    ],
)
def test_an_actuator_names_its_bad_new_field(arguments, field):
    with pytest.raises(InputError, match=rf"^{field}: "):
        tc.Actuator(**({"input": "thrust_2_y", "bandwidth": 1.0} | arguments))


def test_latencies_and_impulse_bits_need_a_sampled_controller(dumbbell_model):  # noqa: F811
    continuous = tc.controllers.lqr(tc.linearize(dumbbell_model), ["thrust_2_y"])
    with pytest.raises(InputError, match=re.escape("actuators[0].latency: needs a sampled controller")):
        tc.simulate(
            dumbbell_model, 10.0, None, continuous, progress=False, actuators=[tc.Actuator("thrust_2_y", 1.0, latency=1.0)]
        )
    with pytest.raises(InputError, match=re.escape("actuators[0].impulse_bit: needs a sampled controller")):
        tc.simulate(dumbbell_model, 10.0, progress=False, actuators=[tc.Actuator("thrust_2_y", 1.0, impulse_bit=0.1)])
    with pytest.raises(InputError, match=re.escape("actuators[0].impulse_bit: 'thrust_2_z' is not commanded")):
        tc.simulate(
            dumbbell_model,
            10.0,
            None,
            ConstantThrust(),
            progress=False,
            actuators=[tc.Actuator("thrust_2_z", 1.0, impulse_bit=0.1)],
        )


def test_design_lqr_checks_a_latency_and_its_continuous_run_refuses_it(dumbbell_model):  # noqa: F811
    """The continuous design's check has the Pade state (a 2 s delay behind a 1 rad/s lag under a pole
    at 1.36 1/s: unstable, and warned); its nonlinear run cannot hold a delay and says so; the sampled
    design runs it."""
    inputs, actuator = ["thrust_2_y", "thrust_2_z"], tc.Actuator("thrust_2_y", 1.0, latency=2.0)
    with pytest.warns(RuntimeWarning, match="the loop is UNSTABLE"):
        study = tc.design_lqr(dumbbell_model, inputs, actuators=[actuator])
    assert len(study.actuator_check.poles) == study.lin.A.shape[0] + 2
    with pytest.raises(InputError, match=re.escape("actuators[0].latency: needs a sampled controller")):
        study.run(100.0, compare=False)
    sampled = tc.design_lqr(dumbbell_model, inputs, sample_time=10.0, actuators=[actuator], duration=100.0, compare=False)
    assert sampled.actuator_check is None and sampled.runs["LQR"].status == "completed"
