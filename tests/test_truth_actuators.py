"""Thruster actuators on the bead truth model (tethercontrol.truth.actuator_law and the actuated loop
of tethercontrol.truth.thrust): the closed-form lag against the actuator's ODE, the same command
schedule through both models' actuators, and loops closed through them. Tolerances stated next to the
measured values."""

import math

import numpy as np
import pytest
import scipy.integrate

import tethercontrol as tc
from tethercontrol import controllers
from tethercontrol.errors import InputError
from tethercontrol.sim.actuation import actuator_parameters, lag_rate
from tethercontrol.truth.actuator_law import ActuatorLaws

ORBIT = tc.Orbit(radius=7000e3)
PERIOD = 2.0 * math.pi / ORBIT.mean_motion
START = {"theta_1": 0.03, "phi_1": 0.01}
THRUSTERS = (
    tc.Actuator("thrust_2_y", 0.2, rate_limit=0.05, latency=5.0),
    tc.Actuator("thrust_2_z", 0.2, impulse_bit=1e-3),
)


def soft_dumbbell() -> tc.TetheredSystem:
    """1000 kg and 500 kg on 2 km of 1 g/m tether, EA 1 kN (as tests/test_truth_thrust.py)."""
    return tc.chain([1000.0, 500.0], [2000.0], 1e-3, 1e3, ORBIT)


@pytest.mark.parametrize(
    "rate_limit, acceleration_limit",
    [(None, None), (0.05, None), (1.0, None), (None, 0.05), (0.2, 0.05), (1.0, 0.5)],
)
def test_the_closed_form_element_solves_the_actuators_ode(rate_limit, acceleration_limit):
    """Ten held commands of up to 3 N, 10 s each, from rest at 0.5 N: the pieces at 50 points of
    every interval equal the simulator's own actuator ODE (``sim.actuation.lag_rate``, integrated by
    scipy's DOP853 at rtol 1e-12) to 1e-9 N and the second-order element's rate to 1e-9 N/s. Measured,
    the first-order lag: 2.7e-12 N pure, 1.1e-11 and 1.5e-11 N at rate limits of 0.05 and 1 N/s; the
    second-order element (parabolas, a ramp's approach and the two modes in turn, 22-23 pieces in the
    ten intervals): 3.3e-10, 4.9e-11 and 2.6e-11 N with A = 0.05 N/s^2 alone, with R = 0.2 N/s and
    with R = 1 N/s, A = 0.5 N/s^2. Those fall to 5.6e-11, 7e-13 and 4.4e-12 N with DOP853 at rtol
    1e-13: they are the reference's own error."""
    actuator = tc.Actuator("thrust_2_y", 0.3, rate_limit=rate_limit, acceleration_limit=acceleration_limit)
    names = ("thrust_2_x", "thrust_2_y")
    lags = ActuatorLaws((actuator,), names, np.array([0.0, 0.5]))
    parameters = actuator_parameters((actuator,))
    limited = () if acceleration_limit is None else (0,)
    rng = np.random.default_rng(1)
    state = [0.5] if acceleration_limit is None else [0.5, 0.0]
    regimes = 0
    for k in range(10):
        command = rng.uniform(-3.0, 3.0)
        regimes += len(lags.plan(10.0 * k, 10.0 * (k + 1), np.array([0.1, command])))
        times = np.linspace(10.0 * k, 10.0 * (k + 1), 50)
        exact = scipy.integrate.solve_ivp(
            lambda t, f, c=command: lag_rate(np.array([c]), f, parameters, limited), (times[0], times[-1]), state,
            method="DOP853", t_eval=times, rtol=1e-12, atol=1e-12,
        )  # fmt: skip
        forces = lags.at(times)
        assert np.max(np.abs(forces[:, 1] - exact.y[0])) < 1e-9
        if limited:
            assert np.max(np.abs(lags.at(times, rate=True)[:, 1] - exact.y[1])) < 1e-9
        assert np.all(forces[:, 0] == 0.1)  # an input without an actuator is the command itself
        lags.advance(times[-1])
        state = list(exact.y[:, -1])
        assert lags.forces[1] == pytest.approx(state[0], abs=1e-9)
    assert regimes > 10 or (rate_limit is None and acceleration_limit is None)  # the clips did engage


def both_models(controller, actuators, duration: float = 0.5 * PERIOD, outputs: int = 59, rtol: float = 1e-8):
    """(design, beads): ``controller`` through ``actuators`` from START in the design model (at
    ``rtol`` = atol) and on 4 beads per tether, outputs equally spaced."""
    system = soft_dumbbell()
    times = np.linspace(0.0, duration, outputs)
    options = {"initial": START, "controller": controller, "t_eval": times, "actuators": actuators}
    return tc.simulate(system, duration, progress=False, rtol=rtol, atol=rtol, **options), tc.simulate(
        system, duration, truth="beads", beads=4, **options
    )


class Schedule(tc.SampledController):
    """Commands that depend on time alone, so that both models' actuators receive the same ones."""

    input_names = ("thrust_2_y", "thrust_2_z")
    sample_time = 10.0

    def compute(self, t, x):
        return np.array([0.4 * math.sin(2.0 * math.pi * t / 700.0) + (0.3 if t >= 400.0 else 0.0), 0.02 * math.cos(t / 90.0)])


SECOND_ORDER = (
    tc.Actuator("thrust_2_y", 0.2, rate_limit=0.05, acceleration_limit=0.004, latency=5.0),
    tc.Actuator("thrust_2_z", 0.2, acceleration_limit=1e-4, impulse_bit=1e-3),
)


@pytest.mark.parametrize(
    "actuators, rtol, agreement", [(THRUSTERS, 1e-8, 1e-6), (SECOND_ORDER, 1e-10, 2e-8)], ids=["lags", "second_order"]
)
def test_the_same_commands_through_both_models_actuators_give_the_same_forces(actuators, rtol, agreement):
    """A 1200 s command schedule through a rate-limited, 5 s late lag on thrust_2_y and an impulse-bit
    lag on thrust_2_z, outputs every 5 s: the commands received are the same to the bit (the shared
    Delivery), and the forces the beads feel equal the design simulator's integrated actuator states
    to 1e-6 N (measured 1.3e-7 N for thrust_2_y, 4.0e-8 for thrust_2_z: the IDAS tolerance of its run)
    of forces up to 0.7 N; the librations then agree to 2e-5 rad (measured 4.9e-6). The same through
    second-order elements (acceleration limits 4e-3 and 1e-4 N/s^2, which change the forces by up to
    0.12 and 0.013 N against unlimited ones), the design model at rtol 1e-10: forces within 2e-8 N
    (measured 4.2e-9 and 7.5e-9; at rtol 1e-8 they are 8.7e-8 and 6.0e-7, the design run's error),
    librations 4.9e-6 rad."""
    design, beads = both_models(Schedule(), actuators, 1200.0, 241, rtol)
    for actuator in actuators:
        name, k = actuator.input, design.input_names.index(actuator.input)
        np.testing.assert_array_equal(beads[f"command_{name}"], design[f"command_{name}"])
        assert np.max(np.abs(beads.inputs[:, k] - design.inputs[:, k])) < agreement, name
    y = design.input_names.index("thrust_2_y")
    assert np.max(np.abs(design.inputs[:, y])) > 0.5  # the schedule did act, ramping at 0.05 N/s
    for name in ("theta_1", "phi_1"):
        assert np.max(np.abs(beads[name] - design[name])) < 2e-5, name


def test_an_lqr_closed_through_the_actuators_runs_on_the_beads_alike():
    """The sampled LQR on thrust_2_y/z (T = 10 s) through the same actuators from theta_1 = 0.03,
    phi_1 = 0.01 over half an orbit: on 4 beads per tether theta_1 follows the design loop within
    5e-5 rad (measured 1.7e-5; without the actuators 3.9e-6) and phi_1 within 5e-6 (measured 1.8e-6);
    the commands differ as the two plants' elastic states do (stretch, bow), a few per cent."""
    lqr = controllers.lqr(tc.linearize(soft_dumbbell()), ["thrust_2_y", "thrust_2_z"], sample_time=10.0)
    design, beads = both_models(lqr, THRUSTERS)
    assert np.max(np.abs(beads["theta_1"] - design["theta_1"])) < 5e-5
    assert np.max(np.abs(beads["phi_1"] - design["phi_1"])) < 5e-6
    assert abs(beads["theta_1"][-1]) < 2e-3


@pytest.mark.parametrize("acceleration_limit", [None, 3e-3])
def test_a_design_on_the_actuator_states_reads_them_on_the_beads(acceleration_limit):
    """An LQR designed on the model with the lags' states (``lqr(..., actuators=)``) is given
    x = [q; q'; forces] (and the forces' rates, with an acceleration limit) on the beads, as in the
    design model: theta_1 follows the design loop within 5e-5 rad (measured 3.2e-6 for the lags; 1.1e-5
    for second-order elements limited to 3e-3 N/s^2, which the loop meets: the forces differ from the
    unlimited element's by up to 0.67 N). Both loops end at 1.3e-3 rad."""
    lags = tuple(tc.Actuator(name, 0.05, acceleration_limit=acceleration_limit) for name in ("thrust_2_y", "thrust_2_z"))
    lqr = controllers.lqr(tc.linearize(soft_dumbbell()), ["thrust_2_y", "thrust_2_z"], sample_time=10.0, actuators=lags)
    design, beads = both_models(lqr, lags)
    assert np.max(np.abs(beads["theta_1"] - design["theta_1"])) < 5e-5
    assert abs(beads["theta_1"][-1]) < 0.1 * START["theta_1"]


def test_what_the_beads_cannot_take_is_refused_naming_it():
    system = soft_dumbbell()
    with pytest.raises(InputError) as error:
        tc.simulate(
            system,
            10.0,
            inputs={"thrust_2_y": 0.1},
            truth="beads",
            beads=1,
            actuators=[tc.Actuator("thrust_2_y", 1.0, latency=2.0)],
        )
    assert error.value.field == "actuators[0].latency"
