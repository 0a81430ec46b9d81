"""The Python API as guarded as the command line (issue 26): every public function checks its
arguments where it is called and raises InputError naming the argument as the caller wrote it;
nothing is silently read as something else; designs pickle and simulate bit-identically."""

import math
import os
import pickle
import subprocess
import sys
import warnings
from pathlib import Path
from types import SimpleNamespace

import cvxpy as cp
import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.analysis.floquet import MIN_AMPLITUDE_SAMPLES
from tethercontrol.analysis.sensitivity import mode_sensitivity
from tethercontrol.controllers import Limits
from tethercontrol.controllers.linear_quadratic import MAX_WEIGHT_RATIO, default_weights
from tethercontrol.errors import InputError
from tethercontrol.system.profiles import PaperEq32
from tethercontrol.system.variants import crawling

ROOT = Path(__file__).resolve().parents[1]
DURATION = 60.0  # s: short runs; the guards act before any integration
RETRIEVAL = PaperEq32(final_length=1.0e4, duration=600.0)


def dumbbell(eccentricity: float = 0.0) -> tc.TetheredSystem:
    """A rigid massless dumbbell (no modes): another model, with other states, than the reel's."""
    orbit = tc.Orbit(semi_major_axis=8.0e6, eccentricity=eccentricity) if eccentricity else tc.Orbit(radius=8.0e6)
    return tc.chain([1.0e3, 200.0], [5.0e3], 0.0, 1.0e9, orbit, tc.Modes(0, 0, 0), name="dumbbell")


@pytest.fixture(scope="module")
def api():
    """A reeled two-body system (input ``tension_1``), its model, equilibrium, linear model and an
    LQR on its reel; the dumbbell's LQR for a controller of another model."""
    model = tc.Model(tc.presets.retrieval_two_body())
    eq = tc.equilibrium(model)
    lin = tc.linearize(model, eq)
    other_lin = tc.linearize(tc.Model(dumbbell()))
    other = SimpleNamespace(
        model=tc.Model(tc.presets.retrieval_two_body(initial_length=1.5e4)),  # same structure, other numbers
        lqr=tc.controllers.lqr(other_lin, ["thrust_2_y"]),
    )
    return SimpleNamespace(model=model, eq=eq, lin=lin, lqr=tc.controllers.lqr(lin, ["tension_1"]), other=other)


def _simulate(s, **options):
    return tc.simulate(s.model, options.pop("duration", DURATION), progress=options.pop("progress", False), **options)


def _lqr(s, **options):
    return tc.controllers.lqr(s.lin, options.pop("inputs", ["tension_1"]), **options)


def _mpc(s, **options):
    options.setdefault("sample_time", 30.0)
    return tc.controllers.mpc(s.lin, options.pop("inputs", ["tension_1"]), **options)


def _rupp(s, **options):
    return tc.controllers.rupp(s.model, options.pop("inputs", ["tension_1"]), **options)


ORBIT_PERIOD = 2.0 * math.pi / tc.presets.retrieval_two_body().orbit.mean_motion

# label -> (call on the fixture, the field the InputError names)
CASES = {
    # durations, times, tolerances, booleans, choices
    "infinite duration": (lambda s: _simulate(s, duration=math.inf), "duration"),
    "NaN duration": (lambda s: _simulate(s, duration=math.nan), "duration"),
    "zero duration": (lambda s: _simulate(s, duration=0.0), "duration"),
    "duration as text": (lambda s: _simulate(s, duration="60"), "duration"),
    "damped as a truthy string": (lambda s: _simulate(s, damped="no"), "damped"),
    "progress as a string": (lambda s: _simulate(s, progress="yes"), "progress"),
    "NaN output time": (lambda s: _simulate(s, t_eval=[10.0, math.nan]), "t_eval"),
    "empty output times": (lambda s: _simulate(s, t_eval=[]), "t_eval"),
    "unsorted output times": (lambda s: _simulate(s, t_eval=[20.0, 10.0]), "t_eval"),
    "output time past the end": (lambda s: _simulate(s, t_eval=[0.0, 2 * DURATION]), "t_eval"),
    "negative output time": (lambda s: _simulate(s, t_eval=[-1.0, 10.0]), "t_eval"),
    "negative rtol": (lambda s: _simulate(s, rtol=-1e-8), "rtol"),
    "zero atol": (lambda s: _simulate(s, atol=0.0), "atol"),
    "chunk of zero": (lambda s: _simulate(s, chunk=0), "chunk"),
    "fractional max_steps": (lambda s: _simulate(s, max_steps=2.5), "max_steps"),
    "misspelled on_slack": (lambda s: _simulate(s, on_slack="stopp"), "on_slack"),
    # initial states and inputs
    "initial as a short list": (lambda s: _simulate(s, initial=[0.1, 0.2]), "initial"),
    "initial as a list of words": (lambda s: _simulate(s, initial=["a"] * (2 * s.model.n_q)), "initial"),
    "initial as a string": (lambda s: _simulate(s, initial="theta_1=0.1"), "initial"),
    "initial naming no coordinate": (lambda s: _simulate(s, initial={"theta_9": 0.1}), "initial"),
    "initial value as text": (lambda s: _simulate(s, initial={"theta_1": "0.1"}), "initial['theta_1']"),
    "inputs naming no input": (lambda s: _simulate(s, inputs={"tension_9": 1.0}), "inputs"),
    "NaN input": (lambda s: _simulate(s, inputs={"tension_1": math.nan}), "inputs['tension_1']"),
    # systems, models, equilibria, controllers of the wrong kind or of another model
    "a file name for a system": (lambda s: tc.simulate("tecs.toml", DURATION), "system"),
    "None for a system": (lambda s: tc.equilibrium(None), "system"),
    "a string for a controller": (lambda s: _simulate(s, controller="lqr"), "controller"),
    "controller of another model": (lambda s: _simulate(s, controller=s.other.lqr), "controller"),
    "equilibrium of another model": (lambda s: tc.linearize(s.other.model, s.eq), "eq"),
    "equilibrium as a vector": (lambda s: tc.linearize(s.model, s.eq.state[: s.model.n_q]), "eq"),
    "linearize damped as a string": (lambda s: tc.linearize(s.model, damped="yes"), "damped"),
    "linearize_at a short q": (lambda s: tc.linearize_at(s.model, s.eq.state[: s.model.n_q][:2]), "q"),
    "linearize_at a NaN input": (lambda s: tc.linearize_at(s.model, s.eq.state[: s.model.n_q], u=[math.nan] * s.model.n_u), "u"),
    "negative Newton tolerance": (lambda s: tc.equilibrium(s.model, tolerance=-1e-10), "tolerance"),
    "zero Newton iterations": (lambda s: tc.equilibrium(s.model, max_iterations=0), "max_iterations"),
    "modal analysis of a model": (lambda s: tc.modal_analysis(s.model), "lin"),
    "modal analysis negative tolerance": (
        lambda s: tc.modal_analysis(s.lin, controllability_tolerance=-1.0),
        "controllability_tolerance",
    ),
    "sensitivity to no parameter of the model": (
        lambda s: mode_sensitivity(s.lin, ["bodies[9].mass"]),
        "parameters",
    ),
    # LQR
    "LQR input named twice": (lambda s: _lqr(s, inputs=["tension_1", "tension_1"]), "inputs"),
    "LQR inputs that reach no mode": (lambda s: tc.controllers.lqr(tc.linearize(tc.Model(dumbbell())), ["thrust_2_x"]), "inputs"),
    "LQR inputs as one string": (lambda s: _lqr(s, inputs="tension_1"), "inputs"),
    "LQR on a model, not a linear model": (lambda s: tc.controllers.lqr(s.model, ["tension_1"]), "lin"),
    "LQR zero input weight": (lambda s: _lqr(s, weights={"tension_1": 0.0}), "weights['tension_1']"),
    "LQR every state weight zero": (lambda s: _lqr(s, weights={n: 0.0 for n in s.lin.state_names}), "weights"),
    "LQR weight of 1e300": (lambda s: _lqr(s, weights={"theta_1": 1e300}), "weights['theta_1']"),
    "LQR input weight of 1e-100": (lambda s: _lqr(s, weights={"tension_1": 1e-100}), "weights['tension_1']"),
    "LQR weights as a list": (lambda s: _lqr(s, weights=[1.0]), "weights"),
    "LQR limits as a dict": (lambda s: _lqr(s, limits={"tension": (0.0, 100.0)}), "limits"),
    "LQR infinite sample time": (lambda s: _lqr(s, sample_time=math.inf), "sample_time"),
    "LQR sample time over an orbit": (lambda s: _lqr(s, sample_time=1.5 * ORBIT_PERIOD), "sample_time"),
    # MPC
    "MPC misspelled solver": (lambda s: _mpc(s, solver="CLARABLE"), "solver"),
    "MPC horizon of zero": (lambda s: _mpc(s, horizon=0), "horizon"),
    "MPC fractional horizon": (lambda s: _mpc(s, horizon=2.5), "horizon"),
    "MPC sample time over an orbit": (lambda s: _mpc(s, sample_time=1.5 * ORBIT_PERIOD), "sample_time"),
    "MPC NaN sample time": (lambda s: _mpc(s, sample_time=math.nan), "sample_time"),
    "MPC input named twice": (lambda s: _mpc(s, inputs=["tension_1", "tension_1"]), "inputs"),
    "MPC limits as a tuple": (lambda s: _mpc(s, limits=(0.0, 100.0)), "limits"),
    # reel laws and their profiles
    "Rupp without a profile": (lambda s: _rupp(s), "profile"),
    "Rupp with profile None": (lambda s: _rupp(s, profile=None), "profile"),
    "Rupp profile reeling to a negative length": (
        lambda s: _rupp(s, profile=PaperEq32(final_length=-2e3, duration=600.0)),
        "profile.final_length",
    ),
    "Rupp profile of negative duration": (lambda s: _rupp(s, profile=PaperEq32(2e3, duration=-100.0)), "profile.duration"),
    "Rupp profile as a string": (lambda s: _rupp(s, profile="paper-eq32"), "profile"),
    "Rupp on a thrust": (lambda s: _rupp(s, inputs=["thrust_2_x"], profile=RETRIEVAL), "inputs"),
    "libration law input named twice": (
        lambda s: tc.controllers.libration_feedback(s.model, ["tension_1", "tension_1"], profile=RETRIEVAL),
        "inputs",
    ),
    # periodic solutions and Floquet analysis
    "Floquet with no samples": (lambda s: tc.floquet(s.model, samples=0), "samples"),
    "Floquet with too few samples": (lambda s: tc.floquet(s.model, samples=MIN_AMPLITUDE_SAMPLES - 1), "samples"),
    "Floquet of a file name": (lambda s: tc.floquet("tecs.toml"), "target"),
    "periodic orbit negative tolerance": (lambda s: tc.periodic_orbit(s.model, tolerance=-1e-10), "tolerance"),
    "periodic branch past e = 0.9": (lambda s: tc.periodic_branch(dumbbell(), stop=0.95), "stop"),
    "linear model saved as CSV": (lambda s: s.lin.save("model.csv"), "path"),
    "periodic LQR on a system": (lambda s: tc.controllers.periodic_lqr(s.model.system, ["thrust_2_x"]), "orbit"),
    # limits themselves
    "bounds of the wrong shape": (lambda s: Limits(bounds={"tension": 5.0}), "limits.bounds['tension']"),
}


@pytest.mark.parametrize("label", sorted(CASES))
def test_bad_argument_is_an_input_error_naming_it(api, label):
    call, field = CASES[label]
    with pytest.raises(InputError) as info:
        call(api)
    assert info.value.field == field, str(info.value)
    assert str(info.value).startswith(f"{field}: ")
    assert "--" not in str(info.value)  # library messages never name command-line flags


@pytest.mark.parametrize(
    ("name", "factor"), [("theta_1", MAX_WEIGHT_RATIO), ("tension_1", MAX_WEIGHT_RATIO), ("tension_1", 1 / MAX_WEIGHT_RATIO)]
)
def test_lqr_weights_at_the_allowed_extremes_give_stable_designs(api, name, factor):
    weight = default_weights(api.lin)[name] * factor
    design = _lqr(api, weights={name: weight}).design
    reached = [m for m in design.closed_loop_modes() if m.controllable]
    assert max(m.eigenvalue.real for m in reached) < 0.0


def test_unknown_names_list_the_known_ones_and_are_key_errors(api):
    with pytest.raises(KeyError) as info:
        _lqr(api, inputs=["tension_9"])
    assert isinstance(info.value, InputError) and info.value.field == "inputs"
    assert "tension_1" in str(info.value) and "thrust_2_z" in str(info.value)


def test_plot_of_an_unknown_signal_names_it_and_lists_the_signals(api):
    result = _simulate(api, t_eval=np.linspace(0.0, DURATION, 7))
    with pytest.raises(InputError) as info:
        result.plot(["theta_9"])
    assert info.value.field == "panels"
    assert "theta_9" in info.value.reason and "theta_1" in info.value.reason and "length_1" in info.value.reason
    with pytest.raises(KeyError, match="theta_1_dot"):  # result[name] lists the names too
        result["theta_9"]


def test_numpy_integers_are_accepted_as_numbers_of_bodies():
    system = tc.presets.tecs(initial=None)
    assert crawling(system, np.int64(3), driven=True) == crawling(system, 3, driven=True)
    with pytest.raises(InputError, match="2..3"):
        crawling(system, np.int64(4), driven=True)


def test_output_times_are_kept_as_given(api):
    times = [5.0, 10.0, DURATION]
    result = _simulate(api, t_eval=times)
    np.testing.assert_array_equal(result.t, [0.0, *times])


def test_damping_switch_takes_booleans_only(api):
    damped = _simulate(api, damped=np.bool_(True), t_eval=[DURATION])
    assert damped.status == "completed"


# ---------------------------------------------------------------- MPC: infeasible windows, solver failures


def test_mpc_window_no_input_can_reach_stays_feasible_and_reports_its_violation(api):
    """A tension window from 1e6 N on a reel at 43 N: every solve stays feasible (the soft
    constraint), nothing falls back to LQR, and the violation recorded is by how much the plan
    falls short of the window."""
    mpc = _mpc(api, horizon=10, limits=Limits(bounds={"tension": (0.0, None)}, tension_window=(1e6, None)))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = _simulate(api, initial={"theta_1": 0.01}, controller=mpc)
    assert not [w for w in caught if "LQR" in str(w.message)]
    assert not [text for _, text in result.events if "mpc" in text]  # (its plan slackens the reel: a slack event)
    assert mpc.failures == 0 and mpc.problem.status == "optimal"
    rows, nominal = mpc._tension_rows()
    shortfall = 1e6 - (nominal[:, None] + rows @ mpc.predicted_states[:, 1:]).min()
    assert shortfall > 9e5 and mpc.violations[-1] == pytest.approx(shortfall, rel=1e-6)


def test_mpc_solver_failure_falls_back_in_the_open_with_events_and_a_warning(api, monkeypatch):
    mpc = _mpc(api, horizon=5)

    def failing(*args, **kwargs):
        raise cp.error.SolverError("solver exploded")

    monkeypatch.setattr(mpc.problem, "solve", failing)
    with pytest.warns(RuntimeWarning, match="LQR gain was applied"):
        result = _simulate(api, controller=mpc)
    assert result.status == "completed" and len(result.events) == mpc.failures > 0
    assert all("solver exploded" in text and "LQR" in text for _, text in result.events)
    samples = np.arange(0.0, DURATION, mpc.sample_time)
    np.testing.assert_array_equal(sorted({t for t, _ in result.events}), samples)  # every sample fell back


# ---------------------------------------------------------------- periodic LQR, Floquet samples


@pytest.fixture(scope="module")
def elliptic_dumbbell():
    """The dumbbell's periodic solution at e = 0.1, where the out-of-plane libration is unstable."""
    return tc.periodic_orbit(dumbbell(0.1))


def test_periodic_lqr_names_the_unstable_multipliers_its_inputs_cannot_reach(elliptic_dumbbell):
    unstable = [m for m in tc.floquet(elliptic_dumbbell).multipliers if m.modulus > 1.0 + 1e-6]
    assert unstable and all(m.kind == "out-of-plane libration" for m in unstable)
    with pytest.raises(tc.controllers.NotStabilizableError) as info:
        tc.controllers.periodic_lqr(elliptic_dumbbell, ["thrust_2_y"], samples=60)  # in-plane only
    assert info.value.field == "inputs" and "out-of-plane libration" in info.value.reason
    assert f"{unstable[0].modulus:.6g}" in info.value.reason


def test_floquet_minimum_samples_resolve_the_amplitudes_to_one_percent(elliptic_dumbbell):
    coarse = tc.floquet(elliptic_dumbbell, samples=MIN_AMPLITUDE_SAMPLES).libration_amplitude
    fine = tc.floquet(elliptic_dumbbell, samples=20001).libration_amplitude
    for name, value in fine.items():
        assert coarse[name] == pytest.approx(value, rel=1e-2, abs=1e-12), name
    assert max(fine.values()) > 1e-3  # a real libration, not the t = 0 value alone


# ---------------------------------------------------------------- designs that travel

LOAD_AND_SIMULATE = """
import pickle, sys
import numpy as np
import tethercontrol as tc
model, controller, initial, duration = pickle.loads(open(sys.argv[1], "rb").read())
result = tc.simulate(model, duration, initial, controller=controller, progress=False)
np.save(sys.argv[2], result.state)
"""


@pytest.mark.parametrize("family", ["lqr", "mpc", "rupp"])
def test_pickled_model_and_controller_simulate_bit_identically_in_another_process(api, tmp_path, family):
    controller = {"lqr": lambda: api.lqr, "mpc": lambda: _mpc(api, horizon=5), "rupp": lambda: _rupp(api, profile=RETRIEVAL)}[
        family
    ]()
    initial = {"theta_1": 0.02}
    parcel = tmp_path / "design.pickle"
    parcel.write_bytes(pickle.dumps((api.model, controller, initial, DURATION)))
    copy_model, copy_controller, _, _ = pickle.loads(parcel.read_bytes())
    here = _simulate(api, initial=initial, controller=controller)
    again = tc.simulate(copy_model, DURATION, initial, controller=copy_controller, progress=False)
    np.testing.assert_array_equal(again.state, here.state)
    states = tmp_path / "states.npy"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # the same compiler flags and cache as this process
    proc = subprocess.run(
        [sys.executable, "-c", LOAD_AND_SIMULATE, str(parcel), str(states)], capture_output=True, text=True, env=env, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    np.testing.assert_array_equal(np.load(states), here.state)


def test_a_linear_model_pickles_with_its_model(api):
    copy = pickle.loads(pickle.dumps(api.lin))
    np.testing.assert_array_equal(copy.A, api.lin.A)
    assert copy.model.system == api.model.system and copy.state_names == api.lin.state_names
    np.testing.assert_array_equal(
        np.array(copy.model.mass_matrix(api.eq.state[: api.model.n_q], 0.0)),
        np.array(api.model.mass_matrix(api.eq.state[: api.model.n_q], 0.0)),
    )
