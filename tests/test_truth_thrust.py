"""Thrust inputs on the bead truth model (tethercontrol.truth.thrust) and the design model's state
computed from the beads (tethercontrol.truth.design_state), against the design model: the round trip
of a bowed, moving state; constant thrust on each axis; an LQR designed on the design model closed
around the beads. Tolerances stated next to the measured values."""

import math

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol import controllers
from tethercontrol.errors import InputError
from tethercontrol.sim.contract import SampledController
from tethercontrol.truth import bead_chain
from tethercontrol.truth.design_state import design_state
from tethercontrol.truth.initial import initial_state
from tethercontrol.truth.thrust import simulate_beads_controlled

ORBIT = tc.Orbit(radius=7000e3)
PERIOD = 2.0 * math.pi / ORBIT.mean_motion


def soft_dumbbell() -> tc.TetheredSystem:
    """1000 kg and 500 kg on 2 km of 1 g/m tether, EA 1 kN (as tests/test_truth_beads.py)."""
    return tc.chain([1000.0, 500.0], [2000.0], 1e-3, 1e3, ORBIT)


def test_design_state_inverts_the_initial_mapping():
    """A bowed, stretched, moving state placed on the beads by the design model's kinematics comes
    back: q to 1e-8 (measured 1.1e-10 m on xi, from ~1e-9 m of round-off in 7e6 m inertial positions),
    q' to 1e-10 (measured 5.9e-13 m/s)."""
    system = soft_dumbbell()
    model = tc.Model(system)
    chain = bead_chain(system, 4)
    q = tc.equilibrium(model).state[: model.n_q] + np.array([0.05, -0.03, 2.0, 5.0, -3.0])
    qdot = np.array([1e-4, 2e-4, 0.01, 0.02, -0.03])
    x = initial_state(model, chain, q, qdot)
    n = chain.n_nodes
    back = design_state(model, chain, x[: 3 * n].reshape(n, 3), x[3 * n :].reshape(n, 3))
    assert np.max(np.abs(back[:5] - q)) < 1e-8
    assert np.max(np.abs(back[5:] - qdot)) < 1e-10


@pytest.mark.parametrize("name", ["thrust_2_y", "thrust_2_x", "thrust_1_z"])
def test_constant_thrust_moves_both_models_alike(name):
    """1 N on one axis for 300 s from the equilibrium: theta_1 moves by 0.044 rad (thrust_2_y), phi_1 by
    0.022 (thrust_1_z), the stretch by 1 m (thrust_2_y). The two models agree to 2e-5 rad (measured
    5.4e-6 rad for theta_1 under thrust_2_y, 3.4e-6 for phi_1 under thrust_1_z) and 1 mm of stretch
    (measured 9.8e-5 m): the direction, the point of application and the frame are the same."""
    system = soft_dumbbell()
    times = np.linspace(0.0, 300.0, 31)
    design = tc.simulate(system, 300.0, inputs={name: 1.0}, t_eval=times, progress=False)
    beads = simulate_beads_controlled(system, 300.0, beads=4, thrust={name: 1.0}, t_eval=times)
    for column, tolerance in (("theta_1", 2e-5), ("phi_1", 2e-5), ("stretch_1", 1e-3)):
        assert np.max(np.abs(beads[column] - design[column])) < tolerance, column
    moved = {"thrust_2_y": ("theta_1", 0.04), "thrust_2_x": ("stretch_1", 0.5), "thrust_1_z": ("phi_1", 0.02)}[name]
    assert abs(design[moved[0]][-1] - design[moved[0]][0]) > moved[1]  # the thrust did move it
    assert beads.input_names[:3] == ("thrust_1_x", "thrust_1_y", "thrust_1_z")
    assert np.all(beads.inputs[:, beads.input_names.index(name)] == 1.0)


@pytest.mark.slow  # about 15 s: the design model's sampled loop and 176 bead integrator calls
def test_lqr_designed_on_the_design_model_damps_the_beads_alike():
    """Full-state LQR on thrust_2_y (sample time 10 s) from theta_1 = 0.1 rad over half an orbit: in the
    design model theta_1 decays to 4.36e-3 rad; closed around the beads (K = 1) it follows within
    2e-4 rad (measured 6.8e-5; 4.36e-3 at the end) and decays below 5e-3 rad as well."""
    system = soft_dumbbell()
    lqr = controllers.lqr(tc.linearize(system), ["thrust_2_y"], sample_time=10.0)
    duration = 0.5 * PERIOD
    times = np.linspace(0.0, duration, 59)
    design = tc.simulate(system, duration, initial={"theta_1": 0.1}, controller=lqr, t_eval=times, progress=False)
    beads = simulate_beads_controlled(system, duration, beads=1, initial={"theta_1": 0.1}, controller=lqr, t_eval=times)
    assert beads.status == "completed"
    assert np.max(np.abs(beads["theta_1"] - design["theta_1"])) < 2e-4
    assert abs(design["theta_1"][-1]) < 5e-3 and abs(beads["theta_1"][-1]) < 5e-3
    held = beads.inputs[:, beads.input_names.index("thrust_2_y")]
    assert np.max(np.abs(held)) > 0.1  # the controller did act


@pytest.mark.parametrize("beads", [2, 4, 20])
def test_the_same_lqr_around_several_beads_per_tether_follows_the_design_loop(beads):
    """The LQR above from theta_1 = 0.1 rad over 5000 s, closed around K = 2, 4 and 20 beads: theta_1
    follows the design loop within 3.0e-5, 1.2e-5 and 1.1e-5 rad (bound 1e-4 rad) and ends settled
    (4.5e-4 rad at 5000 s, the design loop's 4.6e-4). The state the controller is given is the
    beads' projection on the design model's shapes in the mass metric (``design_state``): with equal
    weights per node the light beads' vibrations, which those shapes cannot represent, entered the
    libration rates (theta_1' off by 50 % after 1000 s at K = 2), and the same loop diverged (theta_1
    -1.25 rad at 5000 s)."""
    system = soft_dumbbell()
    lqr = controllers.lqr(tc.linearize(system), ["thrust_2_y"], sample_time=10.0)
    times = np.linspace(0.0, 5000.0, 51)
    design = tc.simulate(system, 5000.0, initial={"theta_1": 0.1}, controller=lqr, t_eval=times, progress=False)
    run = simulate_beads_controlled(system, 5000.0, beads=beads, initial={"theta_1": 0.1}, controller=lqr, t_eval=times)
    assert run.status == "completed"
    assert np.max(np.abs(run["theta_1"] - design["theta_1"])) < 1e-4
    assert abs(run["theta_1"][-1]) < 1e-3


def test_a_continuous_lqr_held_at_samples_runs_on_the_beads():
    """A continuous LQR on thrust_2_y, held every 10 s by ``tc.controllers.sampled``, from theta_1 =
    0.1 rad over 5000 s around K = 4 beads: theta_1 follows the design model's run of the same held
    law within 1.7e-5 rad (measured; bound 1e-4 rad), where holding the law moves it by 5.4e-4 rad
    from the continuous loop (the sampling's own effect, measured here to be told apart)."""
    system = soft_dumbbell()
    model = tc.Model(system)
    continuous = controllers.lqr(tc.linearize(model), ["thrust_2_y"])
    held = controllers.sampled(continuous, model, 10.0)
    times, start = np.linspace(0.0, 5000.0, 51), {"theta_1": 0.1}
    design = tc.simulate(model, 5000.0, start, controller=held, t_eval=times, progress=False)
    ideal = tc.simulate(model, 5000.0, start, controller=continuous, t_eval=times, progress=False)
    run = tc.simulate(system, 5000.0, start, controller=held, t_eval=times, progress=False, truth="beads", beads=4)
    assert run.status == "completed"
    assert np.max(np.abs(run["theta_1"] - design["theta_1"])) < 1e-4
    assert np.max(np.abs(design["theta_1"] - ideal["theta_1"])) > 2e-4


def test_bad_inputs_name_the_argument():
    system = soft_dumbbell()
    with pytest.raises(InputError, match="thrust"):
        simulate_beads_controlled(system, 10.0, beads=1, thrust={"thrust_3_x": 1.0})
    with pytest.raises(InputError, match="thrust"):
        simulate_beads_controlled(system, 10.0, beads=1, thrust={"thrust_1_x": math.nan})
    for inputs, states in ((("tension_1",), None), (("thrust_2_y",), ("theta_1", "theta_2"))):
        law = Fixed()
        law.input_names, law.state_names = inputs, states
        with pytest.raises(InputError, match="controller"):
            simulate_beads_controlled(system, 10.0, beads=1, controller=law)
    with pytest.raises(InputError, match="controller"):
        simulate_beads_controlled(system, 10.0, beads=1, controller=lambda t, x: 0.0)


class Fixed(SampledController):
    input_names = ("thrust_2_y",)
    sample_time = 5.0

    def compute(self, t, x):
        return np.zeros(len(self.input_names))
