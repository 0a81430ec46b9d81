"""A run's per-sample outputs in one call (model/sample_outputs.py): compiled and interpreted give the
numbers of the model's own bound Functions, and a long run's result (compiled outputs, guards
included) is the one a short run's route gives.

Measured (TECS along its 17,000 s Fig. 3 run, 4,001 samples; a flexible two-body tether here): the
compiled and interpreted outputs equal the bound Functions exactly (difference 0.0). The tolerance,
1e-13 relative, leaves room for a compiler's rounding, which IEEE arithmetic without contraction does
not need; a wrong row or reshape differs at O(1).
"""

import os
import subprocess
import sys

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.model import sample_outputs as outputs_module
from tethercontrol.model.sample_outputs import COMPILED_FROM, sample_outputs

from .test_floquet import flexible

TOLERANCE = 1e-13
START = {"theta_1": 0.05, "phi_1": 0.02}


@pytest.fixture(scope="module")
def moving():
    """The flexible tether from a 3-D libration, 2,001 samples over 2,000 s (its longitudinal mode
    and the librations move its tension at s = 0 by 9 %)."""
    model = tc.Model(flexible(0.0))
    times = np.linspace(0.0, 2000.0, COMPILED_FROM + 1)
    run = tc.simulate(model, 2000.0, START, t_eval=times, progress=False)
    assert run.status == "completed"
    return model, run


def _reference(model, t, q, v):
    count, tethers = len(t), model.system.n_tethers
    return {
        "hamiltonian": np.array(model.hamiltonian.map(count)(q.T, v.T, t)).ravel(),
        "lengths": np.array(model.lengths.map(count)(q.T, t)).T,
        "stretch": np.array(model.stretches.map(count)(q.T)).T,
        "tension": np.array(model.tension.map(count)(q.T, t)).reshape(tethers, count, -1).transpose(1, 0, 2),
        "positions": np.array(model.body_positions.map(count)(q.T, t)).reshape(3, count, -1).transpose(1, 0, 2),
    }


def _close(value, reference):
    scale = max(np.abs(reference).max(), 1e-300)
    assert value.shape == reference.shape
    assert np.abs(value - reference).max() <= TOLERANCE * scale


@pytest.mark.parametrize("compiled_form", [True, False])
def test_outputs_are_the_bound_functions(moving, compiled_form):
    model, run = moving
    got = sample_outputs(model, run.t, run.q, run.qdot, compiled_form=compiled_form)
    for name, reference in _reference(model, run.t, run.q, run.qdot).items():
        _close(getattr(got, name), reference)


def test_a_long_run_records_what_the_bound_functions_give(moving):
    """2,001 outputs: the result and its guards used the compiled outputs."""
    model, run = moving
    reference = _reference(model, run.t, run.q, run.qdot)
    _close(run.hamiltonian, reference["hamiltonian"])
    _close(run.lengths, reference["lengths"])
    _close(run.stretch, reference["stretch"])
    _close(run.tension, reference["tension"])


def test_a_long_run_and_a_short_run_give_the_same_result(moving, monkeypatch):
    """The same run with the compiled route switched off (every quantity interpreted): equal."""
    model, run = moving
    monkeypatch.setattr("tethercontrol.sim.recording.COMPILED_FROM", 10**9)
    interpreted = tc.simulate(model, 2000.0, START, t_eval=run.t, progress=False)
    np.testing.assert_array_equal(interpreted.state, run.state)
    for name in ("tension", "hamiltonian", "lengths", "stretch"):
        _close(getattr(interpreted, name), getattr(run, name))


def test_no_samples_gives_empty_arrays_of_the_right_shapes(moving):
    model, _ = moving
    got = sample_outputs(model, np.zeros(0), np.zeros((0, model.n_q)), np.zeros((0, model.n_q)))
    assert got.tension.shape == (0, 1, 21) and got.positions.shape == (0, 3, 2) and got.hamiltonian.shape == (0,)


def test_the_threshold_picks_the_compiled_form(moving, monkeypatch):
    model, run = moving
    asked = []
    original = outputs_module.outputs_function
    monkeypatch.setattr(outputs_module, "outputs_function", lambda m, form: asked.append(form) or original(m, form))
    sample_outputs(model, run.t[: COMPILED_FROM - 1], run.q[: COMPILED_FROM - 1], run.qdot[: COMPILED_FROM - 1])
    sample_outputs(model, run.t[:COMPILED_FROM], run.q[:COMPILED_FROM], run.qdot[:COMPILED_FROM])
    assert asked == [False, True]


def test_without_a_compiler_the_compiled_form_runs_interpreted(tmp_path):
    """``TETHERCONTROL_COMPILE=0``: the compiled route falls back to the interpreted Function, same
    numbers. In a process of its own: this one may hold the structure's compiled loop already."""
    code = """
import numpy as np
import tethercontrol as tc
from tethercontrol.model import sample_outputs as outputs_module
model = tc.Model(tc.chain([1.0e3, 300.0, 200.0, 100.0], [1.0e3, 1.5e3, 2.0e3], 5e-3, 5e4, tc.Orbit(radius=7.2e6)))
rng = np.random.default_rng(3)
t = np.linspace(0.0, 100.0, 7)
q = tc.equilibrium(model).state[: model.n_q] + 1e-3 * rng.standard_normal((7, model.n_q))
v = 1e-4 * rng.standard_normal((7, model.n_q))
got = outputs_module.sample_outputs(model, t, q, v, compiled_form=True)
tension = np.array(model.tension.map(7)(q.T, t)).reshape(3, 7, -1).transpose(1, 0, 2)
print(isinstance(outputs_module.outputs_function(model, True), outputs_module._CompiledLoop))
print(np.abs(got.tension - tension).max() / np.abs(tension).max())
"""
    env = dict(os.environ, TETHERCONTROL_COMPILE="0", TETHERCONTROL_CACHE=str(tmp_path / "cache"))
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    compiled_loop, difference = done.stdout.split()
    assert compiled_loop == "False" and float(difference) <= TOLERANCE
