"""Linear MPC (controllers/predictive.py): a DPP problem built once, its own constraints respected, the
nonlinear loop stabilised, and a tension window held where saturated LQR leaves it."""

import math

import control
import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.cases.circular import END_THRUSTERS, SCENARIOS, TECS_LIMITS, TENSIONS, WINDOW
from tethercontrol.controllers import Limits

WINDOWED = Limits(bounds=TECS_LIMITS.bounds, tension_window=(353.0, 407.0))


@pytest.fixture(scope="module")
def mpc_setup():
    model = tc.Model(tc.presets.tecs_reeled())
    lin = tc.linearize(model)
    controller = tc.controllers.mpc(lin, TENSIONS + END_THRUSTERS, sample_time=30.0, horizon=20, limits=WINDOWED)
    return model, lin, controller


def test_mpc_problem_is_dpp_and_respects_its_constraints(mpc_setup):
    _, lin, mpc = mpc_setup
    assert mpc.problem.is_dpp()
    x = lin.state.copy()
    x[0] += 0.05
    applied = mpc.compute(0.0, x)
    assert mpc.problem.status == "optimal"
    low, high = TECS_LIMITS.input_bounds(mpc.input_names)
    assert np.all(applied >= low - 1e-9) and np.all(applied <= high + 1e-9)
    rows, nominal = mpc._tension_rows()
    predicted = nominal[:, None] + rows @ mpc.predicted_states[:, 1:]
    # Soft window: slack stays at solver precision when the window can be held.
    assert predicted.min() > 353.0 - 1e-3 and predicted.max() < 407.0 + 1e-3
    assert mpc.violations[-1] < 1e-6


def test_mpc_plan_follows_the_zoh_model_and_is_lqr_when_no_limit_binds(mpc_setup):
    """Two independent routes: the plan against control.c2d's model, and the planned inputs against
    control.dlqr's gain (with the DARE terminal cost and no active constraint, MPC is exactly LQR)."""
    _, lin, mpc = mpc_setup
    x = lin.state.copy()
    x[0] += 1e-3  # 0.06 deg: every tension stays well inside the window, thrusts far below 20 N
    mpc.compute(0.0, x)
    sub = mpc.sub
    discrete = control.c2d(control.ss(sub.A, sub.B, np.eye(sub.A.shape[0]), 0), mpc.sample_time, method="zoh")
    dx, du = mpc.predicted_states, mpc.predicted_inputs
    step = np.asarray(discrete.A) @ dx[:, :-1] + np.asarray(discrete.B) @ du
    # Equality constraints are satisfied by the KKT solve itself: to rounding (1.6e-15 measured).
    assert np.abs(step - dx[:, 1:]).max() <= 1e-12 * np.abs(dx).max()
    # The whole plan is the LQR recursion du_k = -K dx_k, up to the interior point's 1e-8 relative
    # gap (3e-9 for du_0 and 5e-8 over the plan, measured).
    scale = np.abs(mpc.gain @ (x - sub.state)).max()
    assert np.abs(du[:, 0] + mpc.gain @ (x - sub.state)).max() <= 1e-7 * scale
    assert np.abs(du + mpc.gain @ dx[:, :-1]).max() <= 1e-6 * scale
    assert mpc.violations[-1] < 1e-9


def test_unattainable_window_is_reported_and_solver_failure_falls_back_to_lqr(mpc_setup):
    _, lin, _ = mpc_setup
    x = lin.state.copy()
    x[0] += 0.05
    # Reels capped at 420 N cannot hold a 450-460 N window: the soft rows give way and the largest
    # slack is exactly how far the prediction falls short of the window.
    capped = Limits(bounds={"tension": (1.0, 420.0), "thrust": (-20.0, 20.0)}, tension_window=(450.0, 460.0))
    controller = tc.controllers.mpc(lin, TENSIONS + END_THRUSTERS, sample_time=30.0, limits=capped)
    controller.compute(0.0, x)
    assert controller.problem.status == "optimal" and controller.failures == 0
    rows, nominal = controller._tension_rows()
    shortfall = 450.0 - (nominal[:, None] + rows @ controller.predicted_states[:, 1:]).min()
    assert shortfall > 10.0 and controller.violations[-1] == pytest.approx(shortfall, rel=1e-6)
    # One interior-point iteration cannot solve it: the sample uses the LQR gain and is counted.
    stopped = tc.controllers.mpc(lin, TENSIONS + END_THRUSTERS, sample_time=30.0, solver_options={"max_iter": 1})
    with pytest.warns(UserWarning, match="inaccurate"):
        u = stopped.compute(0.0, x)
    assert stopped.failures == 1 and np.isnan(stopped.violations[-1])
    np.testing.assert_allclose(u, stopped.sub.inputs - stopped.gain @ (x - lin.state), rtol=0, atol=1e-12)


def test_mpc_stabilises_the_nonlinear_loop(mpc_setup):
    model, lin, mpc = mpc_setup
    duration = 2 * math.pi / lin.orbital_rate
    result = tc.simulate(
        model, duration, controller=mpc, t_eval=np.linspace(0.0, duration, 1001), progress=False, rtol=1e-7, atol=1e-7
    )
    assert result.status == "completed" and mpc.failures == 0
    for name in ("theta_1", "phi_1", "theta_3", "phi_3"):
        assert np.abs(result[name][result.t > duration - 600.0]).max() < 0.25 * abs(result[name][0]), name


def test_mpc_holds_the_tension_window_where_saturated_lqr_leaves_it():
    lqr = SCENARIOS["tecs_window_lqr"]().result
    scenario = SCENARIOS["tecs_window_mpc"]()
    mpc = scenario.result
    low, high = WINDOW
    assert lqr.tension.max() > high or lqr.tension_min.min() < low  # LQR leaves the window
    assert mpc.status == "completed" and scenario.controller.failures == 0
    assert mpc.tension_min.min() >= low and mpc.tension.max() <= high  # every point of every tether
    for name in ("theta_1", "theta_3"):
        assert np.abs(mpc[name][mpc.t > mpc.t[-1] - 600.0]).max() < 0.5 * abs(mpc[name][0]), name
    print(f"MPC solve time per sample: median {1e3 * np.median(scenario.controller.solve_times):.1f} ms")
