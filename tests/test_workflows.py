"""tc.design_lqr: the workflow (equilibrium -> Eq. (31) -> LQR -> closed loop beside the passive
system) gives what its steps give one by one, and its runs show the physics it is for."""

import json
import math

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.controllers import key_figures, lqr

from .systems import DUMBBELL, REELED, RIGID

SYSTEM = tc.loads_system(DUMBBELL + RIGID + REELED)  # a rigid dumbbell on a reel
INPUTS = ["tension_1", "thrust_2_y"]
DISTURBANCE = {"theta_1": 0.05, "phi_1": 0.03}  # rad


@pytest.fixture(scope="module")
def study():
    orbit = 2.0 * math.pi / SYSTEM.orbit.mean_motion
    return tc.design_lqr(SYSTEM, INPUTS, duration=orbit, initial=DISTURBANCE, t_eval=np.linspace(0.0, orbit, 401))


def test_the_workflow_is_its_steps(study):
    model = tc.Model(SYSTEM)
    controller = lqr(tc.linearize(model, tc.equilibrium(model)), INPUTS)
    np.testing.assert_allclose(study.design.K, controller.design.K, rtol=1e-12, atol=0.0)
    manual = tc.simulate(
        model, study.closed_loop.t[-1], initial=DISTURBANCE, controller=controller, t_eval=study.closed_loop.t, progress=False
    )
    # The same compiled DAE from the same state: only the integrator's round-off may differ.
    np.testing.assert_allclose(study.closed_loop.state, manual.state, rtol=0.0, atol=1e-10)


def test_the_passive_run_locks_the_reel_and_the_lqr_damps_what_it_leaves(study):
    assert set(study.runs) == {"open loop (reels locked)", "LQR"}
    passive = study.runs["open loop (reels locked)"]
    assert passive.system.tethers[0].length_control == "fixed"
    assert passive.status == study.closed_loop.status == "completed"
    # A rigid fixed dumbbell has no dissipation: its in-plane libration keeps its amplitude (measured
    # over the last quarter orbit: 0.9998 of the start); the LQR settles it in 0.37 orbit and leaves
    # 0.9 % of the start in the last quarter (bounds: 0.95 and 2 %).
    open_tail = np.max(np.abs(passive["theta_1"][-100:]))
    closed_tail = np.max(np.abs(study.closed_loop["theta_1"][-100:]))
    assert open_tail > 0.95 * DISTURBANCE["theta_1"]
    assert closed_tail < 0.02 * DISTURBANCE["theta_1"]
    assert study.comparison.figures["LQR"] == key_figures(study.closed_loop)


def test_the_study_is_data(study):
    payload = json.loads(json.dumps(study.to_dict()))
    assert payload["input_names"] == INPUTS and set(payload["comparison"]["runs"]) == set(study.runs)
    assert list(study.to_dataframe().index) == list(study.runs)
    assert len(study.plot().axes) >= 2


def test_a_design_alone_has_no_runs_and_says_how_to_get_one():
    alone = tc.design_lqr(SYSTEM, INPUTS)
    assert alone.runs == {}
    with pytest.raises(KeyError, match="duration"):
        _ = alone.closed_loop


@pytest.mark.parametrize(
    ("options", "field"), [({"duration": -1.0}, "duration"), ({"duration": 10.0, "compare": "yes"}, "compare")]
)
def test_bad_arguments_are_named(options, field):
    with pytest.raises(tc.InputError) as error:
        tc.design_lqr(SYSTEM, INPUTS, **options)
    assert error.value.field == field


def test_a_design_run_later_is_the_design_run_at_once(study):
    alone = tc.design_lqr(SYSTEM, INPUTS)
    later = alone.run(study.closed_loop.t[-1], initial=DISTURBANCE, t_eval=study.closed_loop.t)
    assert alone.runs == {} and set(later.runs) == set(study.runs)
    np.testing.assert_array_equal(later.closed_loop.state, study.closed_loop.state)
