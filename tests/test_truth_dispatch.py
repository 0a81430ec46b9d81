"""``tc.simulate(..., truth="beads")`` runs the call in the bead truth model (the same call as
``simulate_beads``/``simulate_beads_controlled``, so the same numbers), with the beads from the
system file's ``[truth] beads``; what the bead model cannot run is refused naming the argument."""

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.truth import simulate_beads, simulate_beads_controlled

from .systems import DUMBBELL

DECLARED = DUMBBELL + "[truth]\nbeads = 3\n"
TIMES = np.linspace(0.0, 300.0, 31)
START = {"theta_1": 0.02}  # rad


@pytest.fixture(scope="module")
def model():
    return tc.Model(tc.loads_system(DECLARED))


def test_the_system_file_declares_the_beads_per_tether():
    assert tc.loads_system(DECLARED).truth_beads == (3,)
    three = DUMBBELL.replace("[[tethers]]", "[[tethers]]\nsegments = 3", 1) + "[truth]\nbeads = [2, 3, 4]\n"
    assert tc.loads_system(three).truth_beads == (2, 3, 4)  # one per tether after the split
    assert tc.loads_system(DUMBBELL).truth_beads == ()
    assert tc.segmented(tc.loads_system(DECLARED), 1, 2).truth_beads == ()  # the tethers moved


@pytest.mark.parametrize(
    ("table", "field"),
    [
        ("beads = 0", "truth.beads"),
        ("beads = [2, 3]", "truth.beads"),
        ("beads = 2.5", "truth.beads"),
        ("beads = true", "truth.beads"),
        ("", "truth.beads"),
        ("bead = 3", "truth.bead"),
    ],
)
def test_bad_truth_tables_name_the_key(table, field):
    with pytest.raises(tc.InputError) as error:
        tc.loads_system(DUMBBELL + f"[truth]\n{table}\n")
    assert error.value.field == field


def test_truth_beads_is_the_bead_model_with_the_declared_beads(model):
    through = tc.simulate(model, 300.0, START, t_eval=TIMES, truth="beads")
    direct = simulate_beads(model, 300.0, 3, START, t_eval=TIMES)
    assert through.chain.beads == (3,)
    np.testing.assert_array_equal(through.state, direct.state)
    # The two models agree on this slow libration: measured 7.3e-7 rad over 300 s at K = 3 (bound 1e-5).
    design = tc.simulate(model, 300.0, START, t_eval=TIMES, progress=False)
    assert np.abs(design["theta_1"] - through["theta_1"]).max() < 1e-5


def test_beads_given_win_and_a_sampled_controller_runs_through_the_thrust_model(model):
    model = tc.Model(tc.loads_system(DECLARED))
    lqr = tc.controllers.lqr(tc.linearize(model), ["thrust_2_y"], sample_time=10.0)
    through = tc.simulate(model, 300.0, START, controller=lqr, t_eval=TIMES, truth="beads", beads=2)
    direct = simulate_beads_controlled(model, 300.0, 2, START, controller=lqr, t_eval=TIMES)
    assert through.chain.beads == (2,)
    np.testing.assert_array_equal(through.state, direct.state)
    np.testing.assert_array_equal(through.inputs, direct.inputs)


@pytest.mark.parametrize(
    ("options", "field"),
    [
        ({"truth": "bead"}, "truth"),
        ({"beads": 3}, "beads"),
        ({"truth": "beads", "on_slack": "warn"}, "on_slack"),
        ({"truth": "beads", "seed": -1}, "seed"),
        ({"truth": "beads", "inputs": {"tension_1": 1.0}}, "inputs"),
        ({"truth": "beads", "inputs": [0.0] * 6}, "inputs"),
    ],
)
def test_what_the_bead_model_cannot_run_is_refused_naming_it(model, options, field):
    with pytest.raises(tc.InputError) as error:
        tc.simulate(model, 10.0, **options)
    assert error.value.field == field


def test_a_continuous_controller_is_refused_on_the_beads(model):
    with pytest.raises(tc.InputError) as error:
        tc.simulate(model, 10.0, controller=tc.controllers.lqr(tc.linearize(model), ["thrust_2_y"]), truth="beads")
    assert error.value.field == "controller"
