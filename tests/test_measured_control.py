"""A controller that sees the plant only through sensors (``MeasuredController``): the simulator
reads the sensors (model output + bias + seeded noise, ``latency`` s before the sample), hands the
readings to ``update``, and records the readings, the controller's estimate and its error."""

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.sim.contract import MeasuredController

from .systems import DUMBBELL, RIGID

SYSTEM = tc.loads_system(DUMBBELL + RIGID)
PERIOD = 10.0  # s
DURATION = 600.0  # s
INITIAL = {"theta_1": 0.03, "phi_1": 0.02}  # rad


class Recording(MeasuredController):
    """Holds thrust_2_y at 0 and keeps every (t, y) it is given; its 'estimate' is a fixed vector."""

    input_names = ("thrust_2_y",)
    sample_time = PERIOD

    def __init__(self, sensors, estimate=None):
        self.sensors = tuple(sensors)
        self.given: list[tuple[float, np.ndarray]] = []
        self._estimate = estimate

    def update(self, t, y):
        self.given.append((t, np.array(y)))
        return np.zeros(1)

    def state_estimate(self):
        return self._estimate


@pytest.fixture(scope="module")
def model():
    return tc.Model(SYSTEM)


def _run(model, controller, **options):
    times = np.arange(0.0, DURATION + 0.5 * PERIOD, PERIOD / 2)  # every sample and halfway
    return tc.simulate(model, DURATION, INITIAL, controller=controller, t_eval=times, progress=False, **options)


def _true(model, result, name, t):
    """The sensor's noiseless output at output time t, from the recorded state."""
    h = tc.output_model(model, [name])
    k = int(np.flatnonzero(result.t == t)[0])
    return float(np.array(h(result.state[k], result.inputs[k], t, 0.0)[0]).ravel()[0])


def test_readings_are_the_model_outputs_read_latency_before_the_sample_plus_the_bias(model):
    """Noise 0: each reading is h(x(t_k - latency)) + bias exactly (the same CasADi output;
    tolerance 1e-12 rad of round-off), and before t = latency the reading at t = 0."""
    sensors = [tc.Sensor("los_theta_1", bias=1e-3, latency=2 * PERIOD), tc.Sensor("los_phi_1")]
    controller = Recording(sensors)
    result = _run(model, controller)
    assert result.status == "completed" and len(controller.given) == int(DURATION / PERIOD)
    for t, y in controller.given:
        read_at = max(0.0, t - 2 * PERIOD)
        assert y[0] == pytest.approx(_true(model, result, "los_theta_1", read_at) + 1e-3, abs=1e-12)
        assert y[1] == pytest.approx(_true(model, result, "los_phi_1", t), abs=1e-12)
    # The recorded reading is held from each reading time: at t = 100 s the latest is theta's at 100 s.
    k = int(np.flatnonzero(result.t == 100.0)[0])
    assert result["measured_los_theta_1"][k] == pytest.approx(_true(model, result, "los_theta_1", 100.0) + 1e-3, abs=1e-12)


def test_noise_has_its_standard_deviation_and_the_seed_reproduces_it(model):
    """Readings minus the noiseless outputs: 60 samples of sigma = 1e-3 rad; their standard deviation
    within 30 % of sigma (the 99.9 % range of a chi distribution with 60 degrees of freedom is
    +-27 %; measured with seed 0: 0.897 sigma), the same seed the same readings, another seed others."""
    sigma = 1e-3
    runs = {}
    for seed in (0, 0, 5):
        controller = Recording([tc.Sensor("los_theta_1", noise=sigma)])
        result = _run(model, controller, seed=seed)
        errors = [y[0] - _true(model, result, "los_theta_1", t) for t, y in controller.given]
        runs.setdefault(seed, []).append(np.array(errors))
    assert np.std(runs[0][0]) == pytest.approx(sigma, rel=0.3)
    np.testing.assert_array_equal(runs[0][0], runs[0][1])
    assert not np.allclose(runs[0][0], runs[5][0])


def test_the_estimate_and_its_error_are_recorded_held_between_samples(model):
    guess = np.zeros(2 * model.n_q)
    result = _run(model, Recording([tc.Sensor("los_theta_1")], estimate=guess))
    theta = model.state_names.index("theta_1")
    np.testing.assert_array_equal(result["estimate_theta_1"], np.zeros(len(result.t)))
    np.testing.assert_array_equal(result["estimation_error_theta_1"], -result.state[:, theta])


@pytest.mark.parametrize(
    ("controller", "field"),
    [
        (Recording([tc.Sensor("los_theta_7")]), "controller.sensors"),
        (Recording([]), "controller.sensors"),
        (Recording(["los_theta_1"]), "controller.sensors"),
    ],
)
def test_bad_sensors_are_refused_before_any_work(model, controller, field):
    with pytest.raises(tc.InputError) as error:
        _run(model, controller)
    assert error.value.field == field


@pytest.mark.parametrize(
    ("sensor", "field"),
    [
        (tc.Sensor("los_theta_1", latency=DURATION), "controller.sensors[0].latency"),
        (tc.Sensor("los_theta_1", sample_period=np.pi * PERIOD), "controller.sensors[0].sample_period"),
    ],
)
def test_a_latency_past_the_run_or_a_period_without_a_ratio_to_the_sample_time_is_refused(model, sensor, field):
    with pytest.raises(tc.InputError) as error:
        _run(model, Recording([sensor]))
    assert error.value.field == field
    _run(model, Recording([tc.Sensor("los_theta_1", sample_period=PERIOD, latency=DURATION / 2)]))  # both fine


def test_an_update_of_the_wrong_shape_names_update(model):
    class Wrong(Recording):
        def update(self, t, y):
            return np.zeros(3)

    with pytest.raises(tc.InputError) as error:
        _run(model, Wrong([tc.Sensor("los_theta_1")]))
    assert error.value.field == "controller.update"
