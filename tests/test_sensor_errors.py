"""A sensor's measurement chain beyond white noise and a constant bias (``Sensor.noise_density``,
``bias_walk``, ``quantization``): the readings have the declared statistics, a bias walk leaves the
white noise as it was, quantized readings are multiples of their step; the filter of
``with_estimator`` takes the quantization into R and estimates a walking bias as a state of its own
(its covariance the independent Riccati solution of the model with that state), which, in the
nonlinear loop, finds the bias of a line-of-sight sensor that relative GPS cross-checks."""

import dataclasses

import control
import numpy as np
import pytest
import scipy.linalg

import tethercontrol as tc
from tethercontrol import cli
from tethercontrol.controllers.output_feedback import with_biases
from tethercontrol.errors import InputError
from tethercontrol.system.validation import SystemDefinitionError

from .systems import DUMBBELL, REELED, RIGID
from .test_lqg import INPUTS
from .test_lqg import plant as lqg_plant  # noqa: F401 (the retrieval system's rigid model)
from .test_measured_control import DURATION, PERIOD, Recording, _run
from .test_measured_control import model as dumbbell  # noqa: F401 (the rigid dumbbell)


def test_a_noise_density_gives_each_reading_density_over_root_period():
    assert tc.Sensor("los_theta_1", noise_density=1e-3, sample_period=4.0).deviation(10.0) == 5e-4
    assert tc.Sensor("los_theta_1", noise_density=1e-3).deviation(4.0) == 5e-4  # the controller's sample time
    assert tc.Sensor("los_theta_1", noise=2e-4, quantization=1e-3).variance(4.0) == pytest.approx(4e-8 + 1e-6 / 12, rel=1e-15)
    for fields, field in [
        ({"noise": 1e-4, "noise_density": 1e-3}, "noise_density"),
        ({"noise_density": -1.0}, "noise_density"),
        ({"bias_walk": -1e-6}, "bias_walk"),
        ({"quantization": float("nan")}, "quantization"),
    ]:
        with pytest.raises(InputError, match=rf"^{field}: "):
            tc.Sensor("los_theta_1", **fields)


def test_readings_walk_their_bias_and_keep_their_white_noise_and_density(dumbbell):  # noqa: F811
    """Two runs of one seed, white noise from a density (1e-3 rad/sqrt(Hz) at T = 10 s: sigma =
    3.16e-4 rad), one with a bias walk of 1e-5 rad/sqrt(s). Their readings differ by the walk alone:
    0 at t = 0, and steps over each 10 s sample of standard deviation 1e-5 sqrt(10) (59 steps,
    measured 0.875x). The noise of the run without the walk has the density's sigma (60 readings,
    measured 1.07x). Bounds 0.7x-1.32x: the 99.9 % range of a chi distribution of 59 degrees of
    freedom is -29 % / +31 %."""
    density, walk = 1e-3, 1e-5
    runs = []
    for bias_walk in (0.0, walk):
        controller = Recording([tc.Sensor("los_theta_1", noise_density=density, bias_walk=bias_walk)])
        _run(dumbbell, controller, seed=3)
        runs.append(np.array([y[0] for _, y in controller.given]))
    walked = runs[1] - runs[0]
    assert walked[0] == 0.0
    assert 0.7 < np.std(np.diff(walked)) / (walk * np.sqrt(PERIOD)) < 1.32
    noiseless = Recording([tc.Sensor("los_theta_1")])
    _run(dumbbell, noiseless, seed=3)
    errors = runs[0] - np.array([y[0] for _, y in noiseless.given])
    assert len(errors) == int(DURATION / PERIOD)
    assert 0.7 < np.std(errors) / (density / np.sqrt(PERIOD)) < 1.32


def test_quantized_readings_are_multiples_of_their_step_within_half_a_step(dumbbell):  # noqa: F811
    step = 1e-3
    quantized, exact = Recording([tc.Sensor("los_theta_1", quantization=step)]), Recording([tc.Sensor("los_theta_1")])
    for controller in (quantized, exact):
        _run(dumbbell, controller)
    values = np.array([y[0] for _, y in quantized.given])
    truth = np.array([y[0] for _, y in exact.given])
    np.testing.assert_allclose(values / step, np.round(values / step), rtol=0, atol=1e-9)
    assert np.abs(values - truth).max() <= 0.5 * step * (1 + 1e-9)
    assert len(np.unique(values)) > 5  # the libration crosses steps


@pytest.fixture(scope="module")
def biased(lqg_plant):  # noqa: F811
    """The retrieval system's sampled LQR (T = 10 s) through its chord angles (theta's biased by
    2e-3 rad, walking at 1e-6 rad/sqrt(s)), reel length and the along-track relative GPS of the end
    body (1 m: 5e-5 rad at 20 km)."""
    model, lin, _ = lqg_plant
    state_feedback = tc.controllers.lqr(lin, INPUTS, sample_time=10.0)

    def sensors(bias_walk: float) -> list:
        return [
            tc.Sensor("los_theta_1", noise=1e-4, bias=2e-3, bias_walk=bias_walk),
            tc.Sensor("los_phi_1", noise=1e-4),
            tc.Sensor("reel_length_1", noise=0.1),
            tc.Sensor("position_2_y", noise=1.0),
        ]

    return model, lin, state_feedback, sensors


def test_the_filter_of_a_walking_bias_is_the_riccati_solution_of_the_model_with_it(biased):
    """The bias is a state after the plant's (``bias_los_theta_1``), P solves the discrete Riccati
    equation of [[A_d, 0], [0, 1]], [C, e_1], blkdiag(Q_d, s^2 T) and R (python-control's dlqe on
    matrices built here: predictor gain measured to 2.0e-15 relative; tolerance 1e-10), and the error
    contracts (spectral radius measured 0.973)."""
    _, lin, state_feedback, sensors = biased
    design = tc.controllers.with_estimator(state_feedback, lin, sensors(1e-6)).design
    n = design.A_d.shape[0]
    assert design.filter_state_names()[n] == "bias_los_theta_1" and design.biased == (0,)
    a = np.block([[design.A_d, np.zeros((n, 1))], [np.zeros((1, n)), np.eye(1)]])
    c = np.hstack([design.lin.C, np.eye(4)[:, :1]])
    q = np.block([[design.Q_d, np.zeros((n, 1))], [np.zeros((1, n)), np.full((1, 1), 1e-12 * 10.0)]])
    gain, _, _ = control.dlqe(a, np.eye(n + 1), c, q, design.R_d)
    np.testing.assert_allclose(a @ design.K_f, gain, rtol=0, atol=1e-10 * np.abs(gain).max())
    assert np.abs(np.linalg.eigvals(design.error_matrix())).max() < 0.99


def test_in_the_loop_the_filter_finds_the_bias_that_the_gps_cross_checks(biased):
    """From 5e-3 rad over 6000 s (seed 0): the estimated bias at the end is within 3 sigma (its own
    steady-state sigma, 1.9e-5 rad; measured 1.2 sigma off) of the sensor's true bias then (the readings minus theta,
    averaged over the last 10 samples); theta's estimation error over the last third is 6.6e-5 rad
    with the bias estimated and 4.6e-4 rad without (the filter then reads the bias as libration).
    Bounds: 1.5e-4 and 3e-4."""
    model, lin, state_feedback, sensors = biased
    errors, (controller, true_bias) = _with_and_without_the_walk(
        model, lambda walk: tc.controllers.with_estimator(state_feedback, lin, sensors(walk))
    )
    n = controller.design.A_d.shape[0]
    assert abs(controller.bias[0] - true_bias) <= 3.0 * np.sqrt(controller.design.filter.P[0][n, n])
    assert errors[0] <= 1.5e-4 and errors[1] >= 3e-4


def _with_and_without_the_walk(model, build) -> tuple[list[float], tuple]:
    """From 5e-3 rad over 6000 s (seed 0), the controller ``build(bias_walk)`` with theta's line of
    sight walking at 1e-6 rad/sqrt(s), then with its bias not modelled: theta's largest estimation
    error after 4000 s of each, and (the first controller, its sensor's true bias at the end: the
    readings minus theta over the last 10 outputs)."""
    start, times = {"theta_1": 5e-3, "phi_1": 5e-3}, np.arange(0.0, 6000.0 + 1.0, 50.0)
    errors, kept = [], ()
    for bias_walk in (1e-6, 0.0):
        controller = build(bias_walk)
        run = tc.simulate(model, 6000.0, start, controller=controller, t_eval=times, progress=False)
        errors.append(np.abs(run["estimation_error_theta_1"][times > 4000.0]).max())
        if bias_walk:
            kept = (controller, np.mean((run["measured_los_theta_1"] - run["theta_1"])[-10:]))
    return errors, kept


def test_quantization_enters_the_filter_as_uniform_noise(biased):
    _, lin, state_feedback, sensors = biased
    chosen = sensors(0.0)
    chosen[2] = tc.Sensor("reel_length_1", noise=0.1, quantization=0.5)
    design = tc.controllers.with_estimator(state_feedback, lin, chosen).design
    assert design.R_d[2, 2] == pytest.approx(0.01 + 0.25 / 12, rel=1e-15) and not design.biased


def test_a_bias_the_plant_could_hold_still_is_refused():
    """A state the plant holds at any value (eigenvalue 1 of A_d) read by a biased sensor: the offset
    cannot be told from the bias."""
    a_d, b_d, q_d = np.array([[1.0, 0.0], [0.0, 0.5]]), np.zeros((2, 1)), np.eye(2)
    sensors = [tc.Sensor("los_theta_1", noise=1.0, bias_walk=1e-3), tc.Sensor("los_phi_1", noise=1.0)]
    with pytest.raises(InputError, match=r"^sensors: the biases of \['los_theta_1'\] cannot be told from the state"):
        with_biases(a_d, b_d, q_d, np.eye(2), sensors, (0,), 1.0)
    a_f, *_ = with_biases(np.diag([0.9, 0.5]), b_d, q_d, np.eye(2), sensors, (0,), 1.0)  # the plant returns: told
    assert a_f.shape == (3, 3)


def test_the_new_keys_are_read_from_a_file_listed_by_info_and_named_when_bad(tmp_path, capsys):
    base = DUMBBELL + RIGID + REELED
    text = '\n[[sensors]]\nname = "los_theta_1"\nnoise_density = 1e-3\nbias_walk = 1e-6\nquantization = 1e-4\n'
    sensor = tc.loads_system(base + text).sensors[0]
    assert (sensor.noise_density, sensor.bias_walk, sensor.quantization) == (1e-3, 1e-6, 1e-4)
    path = tmp_path / "walking.toml"
    path.write_text(base + text)
    assert cli.main(["info", str(path)]) == 0
    line = (
        "  sensor los_theta_1: noise density 0.001 rad/sqrt(Hz), bias 0 rad, bias walk 1e-06 rad/sqrt(s), quantization 0.0001 rad"
    )
    assert line in capsys.readouterr().out
    with pytest.raises(SystemDefinitionError, match=r"sensors\[1\]\.bias_walk: must be"):
        tc.loads_system(base + text.replace("bias_walk = 1e-6", "bias_walk = -1.0"))
    with pytest.raises(SystemDefinitionError, match=r"sensors\[1\]\.noise_density: give noise or noise_density"):
        tc.loads_system(base + text.replace("bias_walk", "noise = 1.0\nbias_walk"))


def test_the_new_fields_are_sweep_dispersions_by_path():
    from tethercontrol.sweeps.spec import with_sensor_values

    system = tc.loads_system(DUMBBELL + RIGID + REELED).with_sensors([tc.Sensor("los_theta_1", noise=1e-4)])
    varied = with_sensor_values(system, {"sensors[1].bias_walk": 2e-6, "sensors[1].quantization": 1e-5})
    assert (varied.sensors[0].bias_walk, varied.sensors[0].quantization) == (2e-6, 1e-5)
    with pytest.raises(SystemDefinitionError, match=r"^sensors\[1\]\.noise_density: give noise or noise_density"):
        with_sensor_values(system, {"sensors[1].noise_density": 1e-3})


def test_the_lqg_filter_estimates_a_walking_bias_and_keeps_its_separation(biased):
    """``lqg`` with the same sensors every 5 s (its continuous filter, held): the bias is a state of
    the filter, whose gain is the continuous Riccati solution of the model with it built here
    (scipy; measured equal to the last bit; tolerance 1e-10), and the closed loop's poles are the
    regulator's and the filter's (separation, measured 2.3e-15 of the largest; tolerance 1e-8). In
    the loop from 5e-3 rad over 6000 s (seed 0): the estimated bias at the end is 2.5 % from the true
    one (5.2e-5 rad; bound 1e-4 rad, the readings' noise), and theta's largest estimation error after
    4000 s is 6.9e-5 rad with the bias estimated, 4.7e-4 rad without (bounds 1.5e-4 and 3e-4)."""
    model, lin, _, sensors = biased

    def every_5_s(bias_walk: float) -> list:
        return [dataclasses.replace(s, sample_period=5.0) for s in sensors(bias_walk)]

    design = tc.controllers.lqg(lin, INPUTS, every_5_s(1e-6)).design
    n = lin.A.shape[0]
    a = scipy.linalg.block_diag(design.lin.A, np.zeros((1, 1)))
    c = np.hstack([design.lin.C, np.eye(4)[:, :1]])
    g = scipy.linalg.block_diag(np.vstack([np.zeros((n // 2, n // 2)), np.eye(n // 2)]), np.eye(1))
    w = scipy.linalg.block_diag(tc.controllers.estimation.process_noise(lin, None), np.full((1, 1), 1e-12))
    riccati = scipy.linalg.solve_continuous_are(a.T, c.T, g @ w @ g.T, design.R)
    gain = riccati @ c.T @ np.linalg.inv(design.R)
    np.testing.assert_allclose(design.L, gain, rtol=0, atol=1e-10 * np.abs(gain).max())
    poles = np.linalg.eigvals(design.closed_loop_matrix())
    parts = np.concatenate([np.linalg.eigvals(design.lin.A - design.lin.B @ design.K), np.linalg.eigvals(a - gain @ c)])
    remaining = list(parts)
    for pole in poles:
        k = int(np.argmin(np.abs(np.array(remaining) - pole)))
        assert abs(remaining.pop(k) - pole) <= 1e-8 * np.abs(poles).max()
    errors, (controller, true_bias) = _with_and_without_the_walk(
        model, lambda walk: tc.controllers.lqg(lin, INPUTS, every_5_s(walk))
    )
    assert abs(controller.bias[0] - true_bias) <= 1e-4
    assert errors[0] <= 1.5e-4 and errors[1] >= 3e-4


def test_the_ekf_estimates_the_walking_bias_too(biased):
    """``with_ekf`` on the same loop: the bias a state after the filter's blocks, its prior (10
    reading deviations: 1e-3 rad) knowing nothing of the declared 2e-3 rad. At the end the estimate
    is 1.2 of its own sigma (1.9e-5 rad) from the true bias; theta's largest estimation error after
    4000 s is 6.6e-5 rad, 4.6e-4 rad without the bias modelled (measured; bounds 3 sigma, 1.5e-4,
    3e-4)."""
    model, lin, state_feedback, sensors = biased
    errors, (controller, true_bias) = _with_and_without_the_walk(
        model, lambda walk: tc.controllers.with_ekf(state_feedback, lin, sensors(walk))
    )
    n = lin.A.shape[0]
    assert controller.design.biased == (0,) and controller.bias.shape == (1,)
    assert abs(controller.bias[0] - true_bias) <= 3.0 * np.sqrt(controller.covariance[n, n])
    assert errors[0] <= 1.5e-4 and errors[1] >= 3e-4
