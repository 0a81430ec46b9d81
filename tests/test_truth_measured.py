"""Measured controllers on the bead truth model (tethercontrol.truth.sensing and the measured loop of
tethercontrol.truth.thrust): the sensors read on the beads against the design model's h at the same
state, and a Kalman-filtered LQR designed on the design model closed around the beads against the same
loop in the design model. Tolerances stated next to the measured values."""

import dataclasses
import math

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol import controllers
from tethercontrol.analysis.sensors import output_model, sensor_names
from tethercontrol.errors import InputError
from tethercontrol.system.perturbations import EARTH_J2
from tethercontrol.truth import bead_chain
from tethercontrol.truth.frames import centre_of_mass, orbital_frame
from tethercontrol.truth.initial import initial_state
from tethercontrol.truth.sensing import bead_outputs
from tethercontrol.truth.thrust import simulate_beads_controlled

ORBIT = tc.Orbit(radius=7000e3)
PERIOD = 2.0 * math.pi / ORBIT.mean_motion


def soft_dumbbell() -> tc.TetheredSystem:
    """1000 kg and 500 kg on 2 km of 1 g/m tether, EA 1 kN (as tests/test_truth_thrust.py)."""
    return tc.chain([1000.0, 500.0], [2000.0], 1e-3, 1e3, ORBIT)


def test_the_beads_read_what_the_design_model_reads_at_the_same_state():
    """A bowed (eta 5 m, nu -3 m), stretched, moving state placed on K beads by the design model's
    kinematics (``truth.initial``), every sensor the system offers read both ways, no noise:

    * the lines of sight are the chord's angles in both: equal to 1e-12 rad (measured 2.7e-15);
    * body positions about the centre of mass converge at second order in K (the trapezoid rule of
      the tether's first moment): the error falls 3.6x and 3.8x from K = 8 to 16 to 32 (bound 3.3x;
      measured 4.5e-6 m at K = 32);
    * end tensions: the bead's end segment carries the mean strain of a piece l / (K + 1) long, the
      design model the strain at the end of its expansion to fourth order: the gap falls 20x from
      K = 4 to 32 (bound 10x) to 1.6e-4 of the 3.4 N tension (bound 3e-4)."""
    system = soft_dumbbell()
    model = tc.Model(system)
    names = [name for name in sensor_names(model) if not name.startswith("specific_force")]  # theirs: a test below
    sensors = [tc.Sensor(name) for name in names]
    q = tc.equilibrium(model).state[: model.n_q] + np.array([0.05, -0.03, 2.0, 5.0, -3.0])
    qdot = np.array([1e-4, 2e-4, 0.01, 0.02, -0.03])
    design = np.array(output_model(model, sensors)(np.concatenate([q, qdot]), np.zeros(model.n_u), 0.0, 0.0)[0]).ravel()
    gaps = {}
    for beads in (4, 8, 16, 32):
        chain = bead_chain(system, beads)
        gaps[beads] = np.abs(bead_outputs(chain, sensors, 0.0)(initial_state(model, chain, q, qdot), None, 0.0) - design)
    los = [names.index("los_theta_1"), names.index("los_phi_1")]
    positions = [k for k, name in enumerate(names) if name.startswith("position")]
    tensions = [names.index("tension_1_lower"), names.index("tension_1_upper")]
    assert max(gaps[b][los].max() for b in gaps) < 1e-12
    assert gaps[8][positions].max() / gaps[16][positions].max() > 3.3
    assert gaps[16][positions].max() / gaps[32][positions].max() > 3.3
    assert gaps[4][tensions].max() / gaps[32][tensions].max() > 10.0
    assert gaps[32][tensions].max() / design[tensions[0]] < 3e-4


SENSORS = (
    tc.Sensor("los_theta_1", noise=1e-4),
    tc.Sensor("los_phi_1", noise=1e-4, latency=2.5),
    tc.Sensor("position_2_x", noise=0.05, sample_period=20.0),
    tc.Sensor("tension_1_lower", noise=0.01),
)


@pytest.fixture(scope="module")
def loops():
    """The Kalman-filtered LQR on thrust_2_y and thrust_2_z (sample time 10 s) from theta_1 = 0.03 rad
    over half an orbit, seed 3, in the design model and on 4 beads per tether (about 4 s)."""
    system = soft_dumbbell()
    lin = tc.linearize(system)
    law = controllers.with_estimator(controllers.lqr(lin, ["thrust_2_y", "thrust_2_z"], sample_time=10.0), lin, SENSORS)
    duration = 0.5 * PERIOD
    times = np.linspace(0.0, duration, 59)
    start = {"theta_1": 0.03}
    design = tc.simulate(system, duration, initial=start, controller=law, t_eval=times, seed=3, progress=False)
    beads = tc.simulate(system, duration, initial=start, controller=law, t_eval=times, seed=3, truth="beads", beads=4)
    return system, law, design, beads


def test_an_output_feedback_lqr_designed_on_the_design_model_runs_on_the_beads_alike(loops):
    """theta_1 decays from 0.03 to -1.4e-4 rad in the design model; on the beads (to -8.6e-5) it
    follows within 2e-4 rad (measured 5.8e-5; the two plants differ by the beads' discretisation and
    the propagated orbit) and phi_1 within 1e-7 rad (measured 5.7e-8). The filter's error on the
    beads, after the first 1000 s, stays within 1.5x the design model's (measured 1.4e-4 and 1.1e-4
    rad for theta_1 and phi_1 against 1.9e-4 and 1.2e-4)."""
    _, _, design, beads = loops
    assert beads.status == "completed"
    assert np.max(np.abs(beads["theta_1"] - design["theta_1"])) < 2e-4
    assert np.max(np.abs(beads["phi_1"] - design["phi_1"])) < 1e-7
    assert abs(beads["theta_1"][-1]) < 1e-3 < abs(beads["theta_1"][0])
    late = beads.t > 1000.0
    for name in ("theta_1", "phi_1"):
        error = f"estimation_error_{name}"
        assert np.max(np.abs(beads[error][late])) < 1.5 * np.max(np.abs(design[error][late])), name
    # the truth an estimate is compared with is the beads' design state at its sample: at t = 0, the start
    assert abs(beads["estimate_theta_1"][0] - beads["estimation_error_theta_1"][0] - 0.03) < 1e-9


def test_the_beads_readings_carry_the_same_seeded_noise(loops):
    """Same seed, same noise draws: each reading on the beads differs from the design model's by the
    plants' difference only. phi_1's (latency 2.5 s) by 5.8e-8 rad (bound 1e-7) although its noise is
    1e-4; the range sensor (period 20 s) by 2.3 cm of the stretch the models differ by (bound 5 cm,
    its noise); the load cell by 0.037 N (bound 0.1 N; the end-segment tension, first test). A rerun
    gives the same readings to the bit."""
    system, law, design, beads = loops
    assert np.max(np.abs(beads["measured_los_phi_1"] - design["measured_los_phi_1"])) < 1e-7
    assert np.max(np.abs(beads["measured_position_2_x"] - design["measured_position_2_x"])) < 0.05
    assert np.max(np.abs(beads["measured_tension_1_lower"] - design["measured_tension_1_lower"])) < 0.1
    again = simulate_beads_controlled(system, 300.0, 4, {"theta_1": 0.03}, controller=law, t_eval=beads.t[:4], seed=3)
    np.testing.assert_array_equal(again["measured_los_theta_1"], beads["measured_los_theta_1"][:4])
    other = simulate_beads_controlled(system, 300.0, 4, {"theta_1": 0.03}, controller=law, t_eval=beads.t[:4], seed=4)
    assert np.all(other["measured_los_theta_1"][1:] != beads["measured_los_theta_1"][1:4])


THRUSTS = {"thrust_2_y": 0.3, "thrust_2_x": -0.1, "thrust_1_z": 0.05}
ACCELEROMETERS = [tc.Sensor(f"specific_force_{i}_{axis}") for i in (1, 2) for axis in "xyz"]


def thrust_vector(model: tc.Model) -> np.ndarray:
    u = np.zeros(model.n_u)
    for name, value in THRUSTS.items():
        u[model.input_names.index(name)] = value
    return u


def test_an_accelerometer_on_the_beads_reads_its_bodys_acceleration_less_gravity():
    """The soft dumbbell on an inclined orbit (0.6 rad) under J2 and a rotating atmosphere (body 1
    with 20 m^2 of drag area), thrust on both bodies, librating from theta_1 = 0.03, phi_1 = 0.02:
    100 s on 4 beads by BDF at rtol 1e-11, outputs every 0.01 s. At ten outputs each body's
    ``specific_force_i_*`` equals its node's acceleration (fourth-order central differences of the
    recorded velocities) less the inverse-square gravity and J2 (written here from their formulas),
    to 1e-9 m/s^2 (measured 1.0e-10) of readings up to 4.8e-3 m/s^2; leaving out J2 (1.1e-2 m/s^2),
    the drag (2.5e-4) or the thrust (6.0e-4) would show."""
    air = tc.Atmosphere(density=2.2e-10, altitude=ORBIT.radius - ORBIT.surface, scale_height=60e3)
    base = tc.chain([1000.0, 500.0], [2000.0], 1e-3, 1e3, dataclasses.replace(ORBIT, inclination=0.6))
    system = dataclasses.replace(
        base,
        bodies=(tc.Body(1000.0, drag_area=20.0), tc.Body(500.0)),
        perturbations=tc.Perturbations(j2=EARTH_J2, atmosphere=air),
    )
    h = 0.01
    times = np.arange(0.0, 100.0 + h / 2, h)
    run = simulate_beads_controlled(
        system, 100.0, 4, {"theta_1": 0.03, "phi_1": 0.02}, thrust=THRUSTS, t_eval=times, method="bdf", rtol=1e-11, atol=1e-11
    )
    model, chain = tc.Model(system), run.chain
    read = bead_outputs(chain, ACCELEROMETERS, 0.0, input_names=model.input_names)
    perturbation = chain.perturbation_parameters()
    c_j2, pole, mu = perturbation[0], perturbation[1:4], system.orbit.mu
    worst, largest = 0.0, 0.0
    for j in range(200, len(times) - 200, 1000):
        v, r = run.velocities, run.positions[j]
        acceleration = (-v[j + 2] + 8.0 * v[j + 1] - 8.0 * v[j - 1] + v[j - 2]) / (12.0 * h)
        radius, along = np.linalg.norm(r, axis=1)[:, None], (r @ pole)[:, None]
        gravity = -mu * r / radius**3 - 1.5 * c_j2 / radius**5 * ((1.0 - 5.0 * along**2 / radius**2) * r + 2.0 * along * pole)
        frame, _ = orbital_frame(*centre_of_mass(chain.masses, r, v[j]))
        expected = (acceleration - gravity)[chain.body_nodes] @ frame
        y = read(np.concatenate([r.ravel(), v[j].ravel()]), thrust_vector(model), times[j]).reshape(2, 3)
        worst, largest = max(worst, np.max(np.abs(y - expected))), max(largest, np.max(np.abs(y)))
    assert worst < 1e-9
    assert largest > 4e-3


def test_the_accelerometers_of_both_models_agree_as_the_design_model_takes_more_modes():
    """At a shared state (the equilibrium, theta_1 + 0.05, phi_1 - 0.03, theta_1' = 1e-4 rad/s) with
    thrust on both bodies, placed on 32 beads: the beads' accelerometers against the design model's
    (``analysis.sensors``: q'' = M^-1 f). With one longitudinal mode they differ by 9.4e-4 of the
    largest reading (the assumed mode's body acceleration is not its end tension over its mass
    pointwise); with four, by 4.7e-5 (bound 1e-4, and a fall of at least 10x; measured 20x)."""
    gaps = {}
    for longitudinal in (1, 4):
        system = tc.chain([1000.0, 500.0], [2000.0], 1e-3, 1e3, ORBIT, modes=tc.Modes(longitudinal, 1, 1))
        model = tc.Model(system)
        q = tc.equilibrium(model).state[: model.n_q].copy()
        q[:2] += (0.05, -0.03)
        qdot = np.zeros(model.n_q)
        qdot[0] = 1e-4
        u = thrust_vector(model)
        design = np.array(output_model(model, ACCELEROMETERS)(np.concatenate([q, qdot]), u, 0.0, 0.0)[0]).ravel()
        chain = bead_chain(system, 32)
        beads = bead_outputs(chain, ACCELEROMETERS, 0.0, input_names=model.input_names)(
            initial_state(model, chain, q, qdot), u, 0.0
        )
        gaps[longitudinal] = np.max(np.abs(beads - design)) / np.max(np.abs(design))
    assert gaps[4] < 1e-4
    assert gaps[1] / gaps[4] > 10.0


def test_an_accelerometer_on_a_reeled_chain_reads_its_bodys_acceleration_less_gravity():
    """The retrieval system (20 km on its tension reel, K = 2) from theta_1 = 0.05 with 0.05 N on
    body 2, read every 20 s over 200 s while the reel takes in 14 m: at each sample the readings
    equal the nodes' acceleration (fourth-order differences of the velocities at +-0.01 and 0.02 s)
    less gravity to 1e-7 m/s^2 (measured 3.6e-8, the Verlet trajectory's) of readings up to
    0.082 m/s^2. On a reeled chain they come from its own right-hand side, the reel's mass in
    transit included."""
    system = tc.presets.retrieval_two_body()
    h = 0.01
    samples = np.arange(20.0, 200.0, 20.0)
    times = np.unique(np.concatenate([[0.0], *(sample + h * np.arange(-2, 3) for sample in samples)]))
    run = tc.simulate(system, 200.0, initial={"theta_1": 0.05}, controller=Felt(), t_eval=times, truth="beads", beads=2)
    worst, largest = 0.0, 0.0
    for sample in samples:
        j = int(np.argmin(np.abs(run.t - sample)))
        v, r = run.velocities, run.positions[j]
        acceleration = (-v[j + 2] + 8.0 * v[j + 1] - 8.0 * v[j - 1] + v[j - 2]) / (12.0 * h)
        gravity = -system.orbit.mu * r / np.linalg.norm(r, axis=1)[:, None] ** 3
        frame, _ = orbital_frame(*centre_of_mass(run.chain.masses, r, v[j]))
        expected = (acceleration - gravity)[run.chain.body_nodes] @ frame
        read = np.array([run[f"measured_{sensor.name}"][j] for sensor in ACCELEROMETERS]).reshape(2, 3)
        worst, largest = max(worst, np.max(np.abs(read - expected))), max(largest, np.max(np.abs(read)))
    assert worst < 1e-7
    assert largest > 0.08
    assert run.lengths[-1, 0] < run.lengths[0, 0] - 10.0  # the reel moved


def test_a_measured_loop_on_the_beads_reads_the_accelerometers_as_the_design_loop_does():
    """A controller that reads body 2's accelerometer (noise 0) and pushes it along y with 0.3 N, then
    -0.2 N from 300 s (T = 10 s), from theta_1 = 0.03 over 600 s, in both models (K = 4): the readings
    agree to 2e-6 m/s^2 along y (measured 5.9e-7 of 6.0e-4, mostly the thrust over the mass) and
    1e-5 along x (measured 3.3e-6 of 4.8e-3, the tension), the step of the thrust included."""
    system = soft_dumbbell()
    times = np.linspace(0.0, 600.0, 61)
    design, beads = (
        tc.simulate(system, 600.0, initial={"theta_1": 0.03}, controller=Push(), t_eval=times, **options)
        for options in ({"progress": False}, {"truth": "beads", "beads": 4})
    )
    y, x = "measured_specific_force_2_y", "measured_specific_force_2_x"
    assert np.max(np.abs(beads[y] - design[y])) < 2e-6
    assert np.max(np.abs(beads[x] - design[x])) < 1e-5
    assert beads[y][31] < -5e-4 < 4e-4 < beads[y][30]  # read at 300 s before the step acts, at 310 s after


def test_a_sensor_the_beads_cannot_read_is_refused_naming_it():
    system = soft_dumbbell()
    chain = bead_chain(system, 2)
    with pytest.raises(InputError) as error:
        bead_outputs(chain, [tc.Sensor("los_theta_1"), tc.Sensor("reel_length_1")], 0.0)
    assert error.value.field == "controller.sensors[1]"
    with pytest.raises(InputError) as error:
        tc.simulate(system, 10.0, controller=Unseen(), truth="beads", beads=1, seed=-1)
    assert error.value.field == "seed"
    with pytest.raises(InputError) as error:
        simulate_beads_controlled(system, 10.0, 1, controller=Unseen())
    assert error.value.field == "controller.sensors"


class Unseen(tc.MeasuredController):
    input_names = ("thrust_2_y",)
    sample_time = 5.0
    sensors = ()

    def update(self, t, y):
        return np.zeros(1)


class Felt(Unseen):
    """Reads both bodies' accelerometers (noise 0) every 20 s and pushes body 2 along y by 0.05 N."""

    input_names = ("thrust_2_y",)
    sample_time = 20.0
    sensors = tuple(ACCELEROMETERS)

    def update(self, t, y):
        return np.array([0.05])


class Push(Unseen):
    input_names = ("thrust_2_y",)
    sensors = (tc.Sensor("specific_force_2_y"), tc.Sensor("specific_force_2_x"))

    def update(self, t, y):
        return np.array([0.3 if t < 300.0 else -0.2])
