"""A state feedback closed through its actuators' lags (analysis/actuation.py): the loop's poles agree
with python-control's own interconnection of plant, lags and gain; a lag far faster than the design
leaves its poles where they were; the default TECS design is told when a reel is slower than its
fastest pole, and goes unstable where the reels are slow enough (about 0.106 rad/s, measured).
"""

import re

import control
import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.analysis.actuation import actuated_loop
from tethercontrol.cli import main
from tethercontrol.errors import InputError

from .test_lqg import INPUTS
from .test_lqg import plant as lqg_plant  # noqa: F401 (the retrieval system's rigid model and its LQG)


@pytest.fixture(scope="module")
def design(lqg_plant):  # noqa: F811
    _, lin, _ = lqg_plant
    return tc.controllers.lqr(lin, INPUTS).design


def _interconnected_poles(lin, gain, lagged: dict[str, float]) -> np.ndarray:
    """Plant, lags and gain joined by python-control: u = lag(u_c) on the lagged inputs, u = u_c on the
    others, u_c = -K x."""
    m = lin.B.shape[1]
    rows = [lin.input_names.index(name) for name in lagged]
    omega = np.diag(list(lagged.values()))
    select = np.eye(m)[rows]  # lagged commands out of all commands
    embed = np.eye(m)[:, rows]  # lagged forces into all forces
    direct = np.diag([0.0 if k in rows else 1.0 for k in range(m)])
    actuators = control.ss(-omega, omega @ select, embed, direct)
    plant = control.ss(lin.A, lin.B, np.eye(lin.A.shape[0]), 0)
    loop = control.feedback(control.series(actuators, plant), gain)
    return np.linalg.eigvals(np.asarray(loop.A))


def _same_poles(a: np.ndarray, b: np.ndarray, tolerance: float) -> None:
    """Every pole of ``a`` has one of ``b`` within ``tolerance`` of the largest |pole|, one to one."""
    assert len(a) == len(b)
    scale = np.abs(b).max()
    remaining = list(b)
    for pole in a:
        k = int(np.argmin(np.abs(np.array(remaining) - pole)))
        assert abs(remaining.pop(k) - pole) <= tolerance * scale, pole


def test_the_loop_is_the_interconnection_of_plant_lags_and_gain(design):
    """Measured: the two routes' poles agree to 5e-16 of the largest; tolerance 1e-12 (round-off of two
    eigendecompositions of differently ordered matrices)."""
    lagged = {"tension_1": 0.05, "thrust_2_z": 0.02}
    check = design.actuator_check([tc.Actuator(name, bw) for name, bw in lagged.items()])
    _same_poles(check.poles, _interconnected_poles(design.lin, design.K, lagged), 1e-12)
    assert len(check.poles) == design.lin.A.shape[0] + 2


def test_a_fast_lag_leaves_the_design_poles_and_adds_one_near_minus_its_bandwidth(design):
    """A lag at omega = 1e6 rad/s moves the design poles by O(|lambda| / omega) relative: measured 2.1e-7
    of the largest (|lambda| / omega = 1.3e-7 here); tolerance 1e-6. The lag's own pole sits at -omega,
    to 2.4e-7 relative measured; tolerance 1e-6."""
    fastest = np.abs(np.linalg.eigvals(design.lin.A - design.lin.B @ design.K)).max()
    check = design.actuator_check([tc.Actuator("tension_1", 1e6)])
    assert not check.beyond and check.stable
    lag = check.poles[np.argmin(np.abs(check.poles + 1e6))]
    assert abs(lag + 1e6) <= 1e-6 * 1e6
    others = np.delete(check.poles, np.argmin(np.abs(check.poles + 1e6)))
    _same_poles(others, check.design_poles, 1e-6)
    assert fastest < 1e6


def test_an_actuator_slower_than_the_fastest_pole_is_named(design):
    fastest = np.abs(np.linalg.eigvals(design.lin.A - design.lin.B @ design.K)).max()
    check = design.actuator_check([tc.Actuator("tension_1", 0.5 * fastest), tc.Actuator("thrust_2_y", 2.0 * fastest)])
    assert [name for name, _, _ in check.beyond] == ["tension_1"]
    frame = check.to_dataframe()
    assert frame["beyond"].to_dict() == {"tension_1": True, "thrust_2_y": False}
    assert check.to_dict()["actuators"][0] == {"input": "tension_1", "bandwidth": 0.5 * fastest, "beyond": True}


@pytest.mark.parametrize(
    ("actuators", "field"),
    [
        ([tc.Actuator("thrust_2_x", 1.0)], "actuators[0].input"),  # not an input of the design
        ([tc.Actuator("tension_1", 1.0), tc.Actuator("tension_1", 2.0)], "actuators[1].input"),
        ("tension_1", "actuators"),
    ],
)
def test_bad_actuators_are_refused_by_field(design, actuators, field):
    with pytest.raises(InputError, match="^" + re.escape(field) + ": "):
        design.actuator_check(actuators)


@pytest.mark.parametrize(("arguments", "field"), [(("tension_1", 0.0), "bandwidth"), (("reel", 1.0), "input")])
def test_an_actuator_names_its_bad_field(arguments, field):
    with pytest.raises(InputError, match=rf"^{field}: "):
        tc.Actuator(*arguments)


def test_a_sampled_design_is_not_checked(lqg_plant):  # noqa: F811
    _, lin, _ = lqg_plant
    sampled = tc.controllers.lqr(lin, INPUTS, sample_time=1.0).design
    with pytest.raises(InputError, match="continuous designs"):
        sampled.actuator_check([tc.Actuator("tension_1", 1.0)])


def test_the_gain_must_fit_the_model(design):
    with pytest.raises(InputError, match="^gain: "):
        actuated_loop(design.lin, design.K[:, :-1], [])


@pytest.mark.slow
def test_tecs_default_design_through_slow_reels_warns_and_the_cli_prints_it(capsys, tmp_path):
    """The default design's fastest pole is 48.7 rad/s (a reel mode). Reels at 1 rad/s leave the loop
    stable, at 0.1 rad/s unstable (measured threshold 0.106 rad/s, 95 Omega): both warn, the design
    command prints it."""
    system = tc.presets.tecs_reeled()
    inputs = [f"tension_{j}" for j in (1, 2, 3)] + [f"thrust_{i}_{a}" for i in (1, 4) for a in "xyz"]
    for bandwidth, stable in ((1.0, True), (0.1, False)):
        with pytest.warns(RuntimeWarning, match="beyond the tension_1 actuator's bandwidth"):
            study = tc.design_lqr(system, inputs, actuators=[tc.Actuator(f"tension_{j}", bandwidth) for j in (1, 2, 3)])
        assert study.actuator_check.stable is stable
        assert study.to_dict()["actuator_check"]["stable"] is stable
    code = main(["design", "--actuator", "tension_1=0.1", "--duration", "100", "--no-progress", "--out", str(tmp_path)])
    assert code == 0
    out = capsys.readouterr().out
    assert "tension_1 0.1 rad/s" in out and "the loop is UNSTABLE" in out


# ---------------------------------------------------------------- the lags in the nonlinear loop


class ConstantThrust(tc.SampledController):
    """Commands 0.5 N on thrust_2_y from t = 0 (the actuator starts at the held 0 N)."""

    input_names = ("thrust_2_y",)
    sample_time = 1.0e4

    def compute(self, t, x):
        return np.array([0.5])


@pytest.fixture(scope="module")
def dumbbell_model():
    from .test_floquet import dumbbell

    return tc.Model(dumbbell(0.0))


def test_a_command_step_reaches_the_plant_through_the_lag(dumbbell_model):
    """w(t) = 0.5 (1 - e^(-omega t)) N: measured within 7e-8 N at the default tolerances (1e-8);
    tolerance 1e-6 N. The commands are kept as ``command_thrust_2_y``."""
    omega, times = 0.02, np.linspace(0.0, 600.0, 601)
    run = tc.simulate(
        dumbbell_model, 600.0, None, ConstantThrust(), t_eval=times, progress=False, actuators=[tc.Actuator("thrust_2_y", omega)]
    )
    np.testing.assert_allclose(run["thrust_2_y"], 0.5 * -np.expm1(-omega * run.t), rtol=0, atol=1e-6)
    np.testing.assert_array_equal(run["command_thrust_2_y"], 0.5)


def test_a_rate_limit_ramps_the_force_then_the_lag_takes_over(dumbbell_model):
    """Rate limit 1e-3 N/s under omega = 0.02 rad/s: w = 1e-3 t until omega (0.5 - w) = 1e-3, i.e.
    w = 0.45 N at t = 450 s; the ramp's slope is 1e-3 N/s to 1e-9, then w approaches 0.5 N."""
    times = np.linspace(0.0, 900.0, 901)
    actuator = tc.Actuator("thrust_2_y", 0.02, rate_limit=1e-3)
    run = tc.simulate(dumbbell_model, 900.0, None, ConstantThrust(), t_eval=times, progress=False, actuators=[actuator])
    force = run["thrust_2_y"]
    np.testing.assert_allclose(np.diff(force[:440]), 1e-3, rtol=0, atol=1e-9)
    after = run.t[460:] - 450.0
    np.testing.assert_allclose(force[460:], 0.5 - 0.05 * np.exp(-0.02 * after), rtol=0, atol=1e-6)


def test_the_nonlinear_loop_through_lags_is_the_linear_loops_response(dumbbell_model):
    """The dumbbell's LQR on thrust_2_y, thrust_2_z through lags of 1e-4 and 5e-5 rad/s (slower than
    its librations' control: the lags change phi by 3.5 % of its peak), from 1e-3 rad over 120,000 s:
    theta, phi and the forces follow expm of the block matrix [[A, B], [-W K, -W]] (here written
    out). Measured, relative to each peak: theta 1.1e-7, phi 1.7e-6, the forces 1.7e-5 and 4.7e-5;
    a tenth of the amplitude (at tighter tolerances) gives a tenth of each, the model's nonlinearity.
    Tolerances 1e-5 (angles) and 1e-4 (forces), far below the lags' own effect."""
    import scipy.linalg

    lin = tc.linearize(dumbbell_model)
    inputs = ["thrust_2_y", "thrust_2_z"]
    controller = tc.controllers.lqr(lin, inputs)
    design = controller.design
    lags = {"thrust_2_y": 1e-4, "thrust_2_z": 5e-5}
    actuators = [tc.Actuator(name, omega) for name, omega in lags.items()]
    start, times = {"theta_1": 1e-3, "phi_1": 5e-4}, np.linspace(0.0, 120000.0, 601)
    options = {"t_eval": times, "progress": False, "rtol": 1e-10, "atol": 1e-12}
    lagged = tc.simulate(dumbbell_model, 120000.0, start, controller, actuators=actuators, **options)
    direct = tc.simulate(dumbbell_model, 120000.0, start, controller, **options)
    omega = np.diag(list(lags.values()))
    block = np.block([[design.lin.A, design.lin.B], [-omega @ design.K, -omega]])
    z0 = np.concatenate([lagged.state[0] - lin.state, np.zeros(2)])
    linear = np.array([scipy.linalg.expm(block * t) @ z0 for t in times])
    columns = [*range(2), *range(block.shape[0] - 2, block.shape[0])]
    nonlinear = np.column_stack(
        [
            lagged["theta_1"] - lin.state[0],
            lagged["phi_1"] - lin.state[1],
            *(lagged[name] - design.lin.inputs[k] for k, name in enumerate(inputs)),
        ]
    )
    for k, (column, tolerance) in enumerate(zip(columns, (1e-5, 1e-5, 1e-4, 1e-4), strict=True)):
        peak = np.abs(linear[:, column]).max()
        assert np.abs(nonlinear[:, k] - linear[:, column]).max() <= tolerance * peak
    assert np.abs(lagged["phi_1"] - direct["phi_1"]).max() > 1e-2 * np.abs(linear[:, 1]).max()


def test_actuators_are_checked_against_the_model_and_by_the_bead_model(dumbbell_model):
    with pytest.raises(InputError, match=r"^actuators\[0\]\.input: 'tension_1' is not an input of the model"):
        tc.simulate(dumbbell_model, 10.0, progress=False, actuators=[tc.Actuator("tension_1", 1.0)])
    with pytest.raises(InputError, match=r"^actuators\[1\]\.input: 'thrust_2_y' has two actuators"):
        tc.simulate(dumbbell_model, 10.0, progress=False, actuators=[tc.Actuator("thrust_2_y", 1.0)] * 2)
    with pytest.raises(InputError, match="^actuators: must be a list of tc.Actuator"):
        tc.simulate(dumbbell_model, 10.0, progress=False, actuators=tc.Actuator("thrust_2_y", 1.0))
    with pytest.raises(InputError, match=r"^actuators\[0\]\.input: 'tension_1' is not an input of the model"):
        massive = tc.chain([1000.0, 500.0], [2000.0], 1e-3, 1e3, tc.Orbit(radius=7000e3))  # beads need a tether mass
        tc.simulate(
            massive, 10.0, controller=tc.controllers.lqr(tc.linearize(massive), ["thrust_2_y"], sample_time=5.0),
            truth="beads", actuators=[tc.Actuator("tension_1", 1.0)],
        )  # fmt: skip
    with pytest.raises(InputError, match="^rate_limit: "):
        tc.Actuator("thrust_2_y", 1.0, rate_limit=0.0)
