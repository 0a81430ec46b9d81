"""An LQR designed on the model with its actuators' states (analysis/actuator_states.py,
``lqr(..., actuators=)``): the reduced design is the full Riccati solution; it tends to the plain design
as the actuators get fast (first order in 1/bandwidth); it stays stable behind a reel lag that
destabilises the plain design; and in the nonlinear loop, which hands it the simulator's own actuator
states, it follows the linear loop it was designed on, continuous and sampled, lags and
acceleration limits mixed.
"""

import control
import numpy as np
import pytest
import scipy.linalg

import tethercontrol as tc
from tethercontrol.cli import main
from tethercontrol.errors import InputError

from .test_lqg import INPUTS
from .test_lqg import plant as lqg_plant  # noqa: F401 (the retrieval system's rigid model)

REEL = [tc.Actuator("tension_1", 0.01)]  # rad/s: slower than the plain design's reel pole (0.12 1/s)
START_NAMES = ("theta_1", "phi_1", "length_1")


@pytest.fixture(scope="module")
def rigid(lqg_plant):  # noqa: F811
    model, lin, _ = lqg_plant
    return model, lin


def _start(lin, scale: float) -> dict:
    """0.001 rad in theta, 0.0005 rad in phi and 1 m of length above the equilibrium, times ``scale``."""
    return {"theta_1": 1e-3 * scale, "phi_1": 5e-4 * scale, "length_1": lin.state[2] + 1.0 * scale}


def _deviations(run, lin, design) -> np.ndarray:
    """theta, phi, length and each actuated input's force [SI] from the operating point, as columns."""
    forces = [run[a.input] - lin.inputs[lin.input_names.index(a.input)] for a in design.actuators]
    return np.column_stack([run[name] - lin.state[k] for k, name in enumerate(START_NAMES)] + forces)


def _largest_relative_errors(nonlinear: np.ndarray, linear: np.ndarray, columns: list[int]) -> np.ndarray:
    """max |nonlinear - linear| of each column over the linear column's peak."""
    return np.array([np.abs(nonlinear[:, j] - linear[:, k]).max() / np.abs(linear[:, k]).max() for j, k in enumerate(columns)])


def test_the_reduced_design_is_the_full_riccati_solution(rigid):
    """Every mode is reachable here, so the design on the reachable basis must give the gain of the
    Riccati equation of the whole model with actuator states, R^-1 B^T P. Measured: 7.9e-14 of the
    largest gain entry (2.6e5; the two Riccati solvers' round-off); tolerance 1e-10."""
    _, lin = rigid
    design = tc.controllers.lqr(lin, INPUTS, actuators=REEL).design
    model = design.actuated
    assert model.state_names == (*lin.state_names, "force_tension_1")
    riccati = scipy.linalg.solve_continuous_are(model.A, model.B, design.Q, design.R)
    gain = np.linalg.solve(design.R, model.B.T @ riccati)
    assert np.abs(design.K - gain).max() <= 1e-10 * np.abs(gain).max()


def test_a_reel_slower_than_the_design_destabilises_the_plain_lqr_and_not_the_one_on_its_states(rigid):
    """Behind a 0.01 rad/s reel lag the plain design's loop has a pole at +0.0163 1/s (14 Omega); the
    design on the actuator states keeps every pole left of -1.38e-3 1/s (its slowest, as the plain
    design's own). python-control's interconnection of plant, lag and the full gain gives the same
    poles (measured 4.2e-15 of the largest; tolerance 1e-12)."""
    _, lin = rigid
    plain = tc.controllers.lqr(lin, INPUTS).design
    aware = tc.controllers.lqr(lin, INPUTS, actuators=REEL).design
    assert plain.actuator_check(REEL).largest_real_part[1] > 0.01
    poles = np.linalg.eigvals(aware.closed_loop_matrix)
    assert poles.real.max() < -1e-3
    n = lin.A.shape[0]
    lag = control.ss(-0.01, [[0.01, 0.0, 0.0]], [[1.0], [0.0], [0.0]], np.diag([0.0, 1.0, 1.0]))  # u_c -> u
    plant = control.ss(aware.lin.A, aware.lin.B, np.eye(n), 0)  # on INPUTS, in their order
    forward = control.series(lag, plant)  # states: the lag's force, then the plant's
    measured = control.ss(forward.A, forward.B, np.vstack([forward.C, np.eye(n + 1)[:1]]), 0)  # outputs [x; force]
    loop = control.feedback(measured, aware.K)
    other = np.linalg.eigvals(np.asarray(loop.A))
    assert np.abs(np.sort_complex(other) - np.sort_complex(poles)).max() <= 1e-12 * np.abs(poles).max()


def test_as_the_actuator_gets_fast_the_design_tends_to_the_plain_one_to_first_order(rigid):
    """|K_x - K_plain| / |K_plain| is 6.5e-4 at 100 rad/s and 6.5e-6 at 1e4 rad/s (measured): first
    order in 1/bandwidth. Bounds: 1e-5 at 1e4 rad/s, and a ratio within 90-110 over the two decades."""
    _, lin = rigid
    plain = tc.controllers.lqr(lin, INPUTS).design.K
    n = lin.A.shape[0]
    gaps = []
    for bandwidth in (1e2, 1e4):
        gain = tc.controllers.lqr(lin, INPUTS, actuators=[tc.Actuator("tension_1", bandwidth)]).design.K
        gaps.append(np.abs(gain[:, :n] - plain).max() / np.abs(plain).max())
    assert gaps[1] <= 1e-5
    assert 90.0 <= gaps[0] / gaps[1] <= 110.0


def test_in_the_nonlinear_loop_the_design_reads_the_actuator_states_and_follows_its_linear_loop(rigid):
    """Continuous, a lagged reel with an acceleration limit (its rate a state too) and a lagged thruster
    axis, from 1e-3 rad and 1 m over 3000 s: theta, phi, length and both forces follow expm of the
    design's closed loop. Measured, of each peak: 2.4e-5, 6.7e-5, 1.7e-4, 3.5e-4, 1.3e-4 (a tenth of
    the start gives a tenth: the model's nonlinearity); tolerances 1e-4, 2e-4, 5e-4, 1e-3, 5e-4."""
    model, lin = rigid
    actuators = [tc.Actuator("tension_1", 0.01, acceleration_limit=1.0), tc.Actuator("thrust_2_y", 0.05)]
    controller = tc.controllers.lqr(lin, INPUTS, actuators=actuators)
    design = controller.design
    assert controller.state_names[-3:] == ("force_tension_1", "force_thrust_2_y", "force_tension_1_dot")
    times = np.linspace(0.0, 3000.0, 301)
    run = tc.simulate(
        model, 3000.0, _start(lin, 1.0), controller, actuators=actuators, t_eval=times, progress=False, rtol=1e-11, atol=1e-13
    )
    n = lin.A.shape[0]
    z0 = np.concatenate([run.state[0] - lin.state, np.zeros(3)])
    linear = np.array([scipy.linalg.expm(design.closed_loop_matrix * t) @ z0 for t in times])
    errors = _largest_relative_errors(_deviations(run, lin, design), linear, [0, 1, 2, n, n + 1])
    assert np.all(errors <= [1e-4, 2e-4, 5e-4, 1e-3, 5e-4]), errors


def test_behind_the_slow_reel_the_plain_lqr_drifts_away_where_the_design_on_its_states_settles(rigid):
    """600 s behind the 0.01 rad/s reel lag from 1e-3 rad and 1 m: the plain design's theta reaches
    9.3e-3 rad and its length 105 m off (measured); the design on the actuator states brings theta to
    5.4e-4 rad and the length to 3e-5 m. Bounds: 5e-3 rad / 50 m against 1e-3 rad / 1e-3 m."""
    model, lin = rigid
    times = np.linspace(0.0, 600.0, 61)
    ends = []
    for controller in (tc.controllers.lqr(lin, INPUTS), tc.controllers.lqr(lin, INPUTS, actuators=REEL)):
        run = tc.simulate(model, 600.0, _start(lin, 1.0), controller, actuators=REEL, t_eval=times, progress=False)
        ends.append((abs(run["theta_1"][-1]), abs(run["length_1"][-1] - lin.state[2])))
    assert ends[0][0] > 5e-3 and ends[0][1] > 50.0
    assert ends[1][0] < 1e-3 and ends[1][1] < 1e-3


def test_a_sampled_design_on_the_actuator_states_is_its_discrete_loop_at_the_samples(rigid):
    """T = 20 s (a zero-order hold of the commands, the lag continuous, as the simulator runs it), from
    1e-4 rad and 0.1 m over 3000 s: at the samples theta, phi, length and the reel force follow
    (A_d - B_d K)^k z0. Measured, of each peak: 2.2e-6, 7.5e-6, 2.2e-5, 3.0e-5; tolerances 1e-5,
    3e-5, 1e-4, 1e-4."""
    model, lin = rigid
    period = 20.0
    controller = tc.controllers.lqr(lin, INPUTS, actuators=REEL, sample_time=period)
    design = controller.design
    times = np.arange(0.0, 3000.0 + 1e-9, period)
    run = tc.simulate(
        model, 3000.0, _start(lin, 0.1), controller, actuators=REEL, t_eval=times, progress=False, rtol=1e-11, atol=1e-13
    )
    a_d, b_d = tc.controllers.estimation.zero_order_hold(design.actuated.A, design.actuated.B, period)
    step = a_d - b_d @ design.K
    z = np.concatenate([run.state[0] - lin.state, [0.0]])
    linear = [z]
    for _ in times[1:]:
        linear.append(z := step @ z)
    n = lin.A.shape[0]
    errors = _largest_relative_errors(_deviations(run, lin, design), np.array(linear), [0, 1, 2, n])
    assert np.all(errors <= [1e-5, 3e-5, 1e-4, 1e-4]), errors


def test_the_force_weights_are_named_and_default_to_zero(rigid):
    _, lin = rigid
    default = tc.controllers.lqr(lin, INPUTS, actuators=REEL).design
    assert default.Q[-1, -1] == 0.0 and default.to_dict()["state_names"][-1] == "force_tension_1"
    weighed = tc.controllers.lqr(lin, INPUTS, actuators=REEL, weights={"force_tension_1": 1e-2}).design
    assert weighed.Q[-1, -1] == 1e-2 and not np.allclose(weighed.K, default.K)
    assert list(default.to_dataframe().columns)[-1] == "force_tension_1"


def test_what_a_design_on_actuator_states_refuses(rigid):
    model, lin = rigid
    controller = tc.controllers.lqr(lin, INPUTS, actuators=REEL)
    with pytest.raises(InputError, match=r"^actuators: the controller reads the states of the actuators it was designed on"):
        tc.simulate(model, 10.0, controller=controller, progress=False, actuators=())
    with pytest.raises(InputError, match=r"^actuators: the controller reads"):
        tc.simulate(model, 10.0, controller=controller, progress=False, actuators=[tc.Actuator("tension_1", 0.02)])
    with pytest.raises(InputError, match=r"^actuators\[0\]\.latency: a latency is a delay of the held commands"):
        tc.controllers.lqr(lin, INPUTS, actuators=[tc.Actuator("tension_1", 0.01, latency=1.0)])
    with pytest.raises(InputError, match=r"^actuators\[0\]\.input: 'thrust_2_x' is not an input of the design"):
        tc.controllers.lqr(lin, INPUTS, actuators=[tc.Actuator("thrust_2_x", 0.01)])
    with pytest.raises(InputError, match=r"^closed_loop: a design on actuator states"):
        _ = controller.design.closed_loop
    with pytest.raises(InputError, match=r"^actuators: this design is on its actuators' states already"):
        controller.design.actuator_check(REEL)
    sampled = tc.controllers.lqr(lin, INPUTS, actuators=REEL, sample_time=20.0)
    sensors = [tc.Sensor("los_theta_1", noise=1e-4), tc.Sensor("los_phi_1", noise=1e-4), tc.Sensor("reel_length_1", noise=0.1)]
    with pytest.raises(InputError, match=r"^controller: reads its actuators' states"):
        tc.controllers.with_estimator(sampled, lin, sensors)


@pytest.mark.slow
def test_the_tecs_design_on_slow_reels_states_runs_where_the_plain_one_goes_slack(capsys, tmp_path):
    """TECS, the design command's inputs, every reel behind a 0.05 rad/s lag: the default design
    through them has a pole at +11.6 Omega (``actuator_check``), and over two orbits tether 1 goes
    slack at 410 s (measured; not run here: 44 s). Designed on the reels' states
    (``--actuator-states``), the loop is stable (largest real part -1.0e-5 Omega, the default
    design's weakest elastic mode) and, over 600 s here, runs; over two orbits (measured) it settles
    theta_1 in 3824 s against the ideal reels' 3818 s. Bounds: the printed largest real part < 0 and
    the run completed."""
    system = tc.presets.tecs_reeled()
    reels = [tc.Actuator(f"tension_{j}", 0.05) for j in (1, 2, 3)]
    inputs = [f"tension_{j}" for j in (1, 2, 3)] + [f"thrust_{i}_{a}" for i in (1, 4) for a in "xyz"]
    study = tc.design_lqr(system, inputs, actuators=reels, actuator_states=True)
    assert study.actuator_check is None and study.controller.actuators == tuple(reels)
    assert np.linalg.eigvals(study.design.closed_loop_matrix).real.max() < 0.0
    flags = [item for j in (1, 2, 3) for item in ("--actuator", f"tension_{j}=0.05")]
    code = main(["design", *flags, "--actuator-states", "--duration", "600", "--no-progress", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0, out
    line = next(line for line in out.splitlines() if line.startswith("LQR closed loop on the actuator states"))
    assert float(line.split("largest real part ")[1].split()[0]) < 0.0
    assert "\nLQR: completed" in out


def test_design_on_actuator_states_needs_actuators(capsys):
    with pytest.raises(InputError, match=r"^actuator_states: the system declares no actuators"):
        tc.design_lqr(tc.presets.retrieval_two_body(), INPUTS, actuators=(), actuator_states=True)
    assert main(["design", "--actuator-states", "--no-progress"]) == 2
    assert "--actuator-states: the system declares no actuators and none were given" in capsys.readouterr().err


def test_an_lqg_on_the_actuator_states_estimates_through_the_reel_lag(rigid):
    """``lqg(..., actuators=)`` behind the 0.01 rad/s reel lag, the LQG's sensors every 5 s
    (tests/test_lqg.py): the filter's model is the plant with the lag (a lagged input's reading is
    its force's), and the loop's poles are the regulator's and the filter's (separation, measured
    2.9e-14 of the largest; tolerance 1e-8). In the nonlinear loop from 1e-3 rad and 1 m over 600 s
    (seed 0), theta's largest estimation error after 300 s is 1.3e-4 rad, against 4.0e-4 rad for the
    LQG designed without the lag (whose own loop through it is stable: -0.69 Omega), and theta at
    600 s is 1.6e-3 rad against 3.2e-3 (measured). Bounds: 2e-4 and 3e-4 rad on the errors."""
    from .test_lqg import _sensors

    model, lin = rigid
    aware = tc.controllers.lqg(lin, INPUTS, _sensors(), actuators=REEL)
    design = aware.design
    assert aware.actuators == tuple(REEL) and aware.state_names[-1] == "force_tension_1"
    a, b, _, _ = design.plant_model()
    a_f, _, c_f, _ = design.filter_model()
    poles = np.linalg.eigvals(design.closed_loop_matrix())
    remaining = list(np.concatenate([np.linalg.eigvals(a - b @ design.K), np.linalg.eigvals(a_f - design.L @ c_f)]))
    for pole in poles:
        k = int(np.argmin(np.abs(np.array(remaining) - pole)))
        assert abs(remaining.pop(k) - pole) <= 1e-8 * np.abs(poles).max()
    times = np.linspace(0.0, 600.0, 61)
    errors = []
    for controller in (aware, tc.controllers.lqg(lin, INPUTS, _sensors())):
        run = tc.simulate(model, 600.0, _start(lin, 1.0), controller=controller, t_eval=times, progress=False, actuators=REEL)
        assert run.status == "completed"
        errors.append(np.abs(run["estimation_error_theta_1"][times >= 300.0]).max())
    assert errors[0] < 2e-4 < 3e-4 < errors[1], errors


def test_an_mpc_plans_on_the_actuator_states(rigid):
    """``mpc(..., actuators=)`` (T = 20 s, horizon 10) plans on the same model as the sampled LQR:
    its fallback gain is that LQR's (measured 3.6e-14 relative; tolerance 1e-10), and unconstrained
    its first move is the LQR's (1.9e-13 relative; the solver's tolerance allows 1e-6). Behind the
    0.01 rad/s reel lag from 1e-3 rad and 1 m, over 600 s: the MPC planned without the lag ends at
    theta 1.1e-2 rad and 270 m off, the one on the reel's states at 5.4e-4 rad and 1.3e-5 m
    (measured; bounds 5e-3 rad / 50 m against 1e-3 rad / 1e-3 m). It survives pickling (sweeps)."""
    import pickle

    model, lin = rigid
    aware = tc.controllers.mpc(lin, INPUTS, sample_time=20.0, horizon=10, actuators=REEL)
    lqr = tc.controllers.lqr(lin, INPUTS, sample_time=20.0, actuators=REEL)
    assert aware.state_names[-1] == "force_tension_1" and aware.design.to_dict()["state_names"][-1] == "force_tension_1"
    assert np.abs(aware.gain - lqr.design.K).max() <= 1e-10 * np.abs(lqr.design.K).max()
    z = aware.plan.state + np.array([1e-4, 0.0, 0.1, 0.0, 0.0, 0.0, 0.05])
    moves = [controller.compute(0.0, z) - lin.select_inputs(INPUTS).inputs for controller in (aware, lqr)]
    assert np.abs(moves[0] - moves[1]).max() <= 1e-6 * np.abs(moves[1]).max()
    again = pickle.loads(pickle.dumps(aware))
    assert again.actuators == aware.actuators == tuple(REEL)
    times = np.linspace(0.0, 600.0, 31)
    ends = []
    for controller in (tc.controllers.mpc(lin, INPUTS, sample_time=20.0, horizon=10), again):
        run = tc.simulate(model, 600.0, _start(lin, 1.0), controller=controller, t_eval=times, progress=False, actuators=REEL)
        ends.append((abs(run["theta_1"][-1]), abs(run["length_1"][-1] - lin.state[2])))
    assert ends[0][0] > 5e-3 and ends[0][1] > 50.0
    assert ends[1][0] < 1e-3 and ends[1][1] < 1e-3
