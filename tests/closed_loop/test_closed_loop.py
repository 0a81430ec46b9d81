"""Closed-loop behaviour in the nonlinear model: acceptance checks and regression against baselines.

The baselines (baselines.json) are written by ``python -m tests.closed_loop.make_baselines``.
Tolerances: the runs use rtol = atol = 1e-7, so reruns agree to ~1e-6 relative (compiler flags and
BLAS differ between machines); settling times are quantised by the output step (duration / 2000),
so they get three output steps. Anything beyond that is a change of closed-loop behaviour.
"""

import json
import math
import subprocess
import sys
from functools import cache
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

import tethercontrol as tc
from tethercontrol.cases.circular import END_THRUSTERS, SCENARIOS, TECS_LIMITS, TENSIONS
from tethercontrol.controllers.analysis import ClosedLoopComparison, closed_loop_linear
from tethercontrol.controllers.linear_quadratic import NotStabilizableError, lqr
from tethercontrol.sim.metrics import decay_rate, key_figures

BASELINES = json.loads((Path(__file__).with_name("baselines.json")).read_text())
RELATIVE = 1e-4
SETTLING_STEPS = 3


@cache
def run(name):
    return SCENARIOS[name]()


def _tolerance(name: str, result) -> float:
    if name.startswith("settling") or name == "final_time":
        return SETTLING_STEPS * result.t[-1] / (len(result.t) - 1)
    return 0.0


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_key_figures_match_baselines(scenario):
    result = run(scenario).result
    figures = key_figures(result)
    expected = BASELINES[scenario]
    assert set(figures) == set(expected), f"{scenario}: figures changed: {sorted(set(figures) ^ set(expected))}"
    problems = []
    for name, value in sorted(expected.items()):
        got = figures[name]
        allowed = max(_tolerance(name, result), RELATIVE * abs(value), 1e-6)
        if abs(got - value) > allowed:
            problems.append(f"  {name}: baseline {value:.8g}, now {got:.8g} (diff {got - value:+.3g}, allowed {allowed:.3g})")
    assert not problems, f"{scenario} closed-loop figures changed:\n" + "\n".join(problems)


def test_lqr_with_thrusters_settles_every_libration_within_two_orbits():
    scenario = run("tecs_lqr_tensions_thrusters")
    result = scenario.result
    assert result.status == "completed" and result.tension_min.min() > 0.0
    for name in ("theta_1", "theta_2", "theta_3", "phi_1", "phi_2", "phi_3"):
        initial = abs(result[name][0])
        tail = np.abs(result[name][result.t > result.t[-1] - 1000.0]).max()
        # docs/validation.md: below 1 % of the initial value; measured 0.10-0.66 % (phi_1 the largest).
        assert tail < 0.01 * initial, name
    low, high = TECS_LIMITS.input_bounds(result.input_names)
    assert np.all(result.inputs >= low - 1e-9) and np.all(result.inputs <= high + 1e-9)
    assert np.abs(result.inputs[:, [result.input_names.index(n) for n in END_THRUSTERS]]).max() <= 20.0 + 1e-9


def test_tension_only_lqr_damps_in_plane_and_reports_out_of_plane_unreachable():
    scenario = run("tecs_lqr_tensions")
    design = scenario.controller.design
    kinds = {m.kind for m in design.unreachable}
    assert kinds == {"out-of-plane libration", "out-of-plane transverse"}
    result = scenario.result
    late = result.t > result.t[-1] - 0.5 * 2 * math.pi / result.system.orbit.mean_motion
    for name in ("theta_1", "theta_2", "theta_3"):
        assert np.abs(result[name][late]).max() < 0.85 * abs(result[name][0]), name
    for name in ("phi_1", "phi_2", "phi_3"):  # untouched: within 10 % of the open-loop amplitude
        assert np.abs(result[name][late]).max() > 0.9 * abs(result[name][0]), name
    print(ClosedLoopComparison({"LQR": result}, design.modes, design.closed_loop_modes()).modes_table())


def test_unreachable_unstable_mode_is_named_not_sent_to_the_riccati_solver():
    lin = tc.linearize(tc.Model(tc.presets.tecs_reeled(initial=None)))
    with pytest.raises(NotStabilizableError, match="length"):
        lqr(lin, ["thrust_1_z"])


def test_retrieval_instability_and_its_suppression():
    initial = 0.05
    prescribed = run("retrieval_prescribed").result
    rupp = run("retrieval_rupp").result
    libration = run("retrieval_libration").result
    assert np.abs(prescribed["theta_1"]).max() > 5 * initial  # Coriolis pumping during retrieval
    for result in (rupp, libration):
        assert result.status == "completed" and result.tension_min.min() > 0.0
        assert np.abs(result["theta_1"]).max() < 2.5 * initial
        assert result.lengths[-1, 0] < 2.0e3 * 1.2  # retrieved (a proportional law leaves an offset)


def test_linear_closed_loop_predicts_nonlinear_decay():
    """Start on the slowest closed-loop in-plane libration mode with a small amplitude; the nonlinear
    response decays at the linear rate -Re(lambda) within 20 %."""
    model = tc.Model(tc.presets.tecs_reeled(initial=None))
    lin = tc.linearize(model)
    controller = lqr(lin, TENSIONS + END_THRUSTERS, limits=TECS_LIMITS)
    closed = closed_loop_linear(lin, controller)
    np.testing.assert_allclose(closed.A, controller.design.closed_loop.A, rtol=1e-9, atol=1e-12 * np.abs(closed.A).max())
    modes = tc.modal_analysis(closed)
    mode = min(modes.of_kind("in-plane libration"), key=lambda m: -m.eigenvalue.real)
    vector = np.real(mode.vector * np.exp(1j * np.angle(mode.vector[0])).conj())
    dx0 = 1e-3 * vector / np.abs(vector[0])
    duration = 3.0 / (-mode.eigenvalue.real * lin.orbital_rate)
    times = np.linspace(0.0, duration, 3001)
    result = tc.simulate(model, duration, lin.state + dx0, controller, t_eval=times, progress=False, rtol=1e-9, atol=1e-10)
    measured = decay_rate(result.t, result["theta_1"] - lin.state[0])
    predicted = -mode.eigenvalue.real * lin.orbital_rate
    assert measured == pytest.approx(predicted, rel=0.2)
    linear = np.array([(scipy.linalg.expm(closed.A * t) @ dx0)[0] for t in times[::100]])
    assert np.abs(result["theta_1"][::100] - lin.state[0] - linear).max() < 0.05 * 1e-3


def test_cli_design_compares_the_passive_system_and_prints_no_native_text(tmp_path):
    """The main job in a real process, past the time (2,246-4,492 s) where an open loop of reels at
    constant tension used to fail with CasADi NaN warnings and an IDAS error: the open-loop reference
    is the passive system (reels locked), it completes, and no solver text reaches the console."""
    repository = Path(__file__).resolve().parents[2]
    command = [sys.executable, "-m", "tethercontrol.cli", "design", "--no-progress", "--duration", "4500", "--out", str(tmp_path)]
    proc = subprocess.run(command, capture_output=True, text=True, cwd=repository, timeout=900)
    assert proc.returncode == 0, proc.stderr
    for text in ("CasADi", "NaN detected", "IDAS", "IDA_", "SUNDIALS", "Traceback"):
        assert text not in proc.stdout + proc.stderr, text
    assert proc.stderr == ""
    assert "LQR closed loop" in proc.stdout
    assert "open loop (reels locked): completed" in proc.stdout and "LQR: completed" in proc.stdout
    for name in ("librations.png", "inputs.png", "tensions.png"):
        assert (tmp_path / name).stat().st_size > 10_000


def test_sampled_lqr_from_dlqr_damps_like_the_continuous_design():
    """control.dlqr on the zero-order-hold model, run as a sampled-data controller (20 s hold)."""
    model = tc.Model(tc.presets.tecs_reeled())
    lin = tc.linearize(model)
    controller = lqr(lin, TENSIONS + END_THRUSTERS, sample_time=20.0, limits=TECS_LIMITS)
    assert isinstance(controller, tc.SampledController) and controller.sample_time == 20.0
    duration = 2 * 2 * math.pi / lin.orbital_rate
    result = tc.simulate(
        model, duration, controller=controller, t_eval=np.linspace(0, duration, 1001), progress=False, rtol=1e-7, atol=1e-7
    )
    assert result.status == "completed"
    for name in ("theta_1", "phi_1", "theta_3", "phi_3"):
        assert np.abs(result[name][result.t > duration - 1000.0]).max() < 0.1 * abs(result[name][0]), name
    # Zero-order hold: outputs in (k Ts, (k+1) Ts] carry the input computed at k Ts.
    thrust = result["thrust_1_y"][1:]
    interval = np.ceil(result.t[1:] / 20.0 - 1e-9).astype(int) - 1
    for k in np.unique(interval):
        values = thrust[interval == k]
        assert np.all(values == values[0]), k
    assert np.unique(thrust).size > 10  # and it does change from sample to sample
