"""One contract, tested once (issue 22): every result type has ``to_dict()`` (JSON-ready: it survives
``json.loads(json.dumps(...))`` with the same keys, no NaN), ``to_dataframe()`` (a DataFrame with the
documented columns) and, where a picture fits, ``plot()`` (a Figure with data on an axis, the backend
untouched); planners return a solution with ``.profile()``; controllers with a design object expose it
as ``.design`` with the same contract.

Every object is built once per module on small systems: test_floquet's rigid dumbbell (circular and
e = 0.1 orbits), test_deployment's reeled dumbbell, a three-body elevator with its middle body crawling.
"""

import json

import matplotlib
import numpy as np
import pandas as pd
import pytest

import tethercontrol as tc
from tethercontrol.analysis.floquet import FLOQUET_COLUMNS
from tethercontrol.analysis.sensitivity import equilibrium_sensitivity, mode_sensitivity
from tethercontrol.controllers import ClosedLoopComparison, key_figures
from tethercontrol.system.profiles import PaperEq32, TabulatedProfile

from .closed_loop.test_deployment import DUMBBELL
from .closed_loop.test_deployment import _dumbbell as reeled_dumbbell
from .test_floquet import dumbbell as rigid_dumbbell
from .test_results import backend_unchanged  # noqa: F401 (autouse: every plot leaves the backend as it was)

PARAMETERS = ["bodies[2].mass", "orbit.radius"]
ECCENTRICITY = 0.1
PERIODIC_INPUTS = ["thrust_2_y", "thrust_2_z"]


def elevator() -> tc.TetheredSystem:
    """Three bodies on two rigid 5 km tethers; body 2 can crawl."""
    return tc.chain(
        [1.0e4, 200.0, 1.0e3], [5.0e3, 5.0e3], 1e-9, 1.0e9, tc.Orbit(radius=7.0e6), tc.Modes(0, 0, 0), name="elevator"
    )


# ---------------------------------------------------------------- the objects, once per module


@pytest.fixture(scope="module")
def circular():
    model = tc.Model(rigid_dumbbell(0.0))
    eq = tc.equilibrium(model)
    return model, eq, tc.linearize(model, eq)


@pytest.fixture(scope="module")
def periodic():
    return tc.periodic_orbit(rigid_dumbbell(ECCENTRICITY))


@pytest.fixture(scope="module")
def lqr_controller(circular):
    return tc.controllers.lqr(circular[2], ["thrust_2_x", "thrust_2_y"])


@pytest.fixture(scope="module")
def sampled_lqr_controller(circular):
    return tc.controllers.lqr(circular[2], ["thrust_2_y"], sample_time=30.0)


@pytest.fixture(scope="module")
def mpc_controller(circular):
    return tc.controllers.mpc(circular[2], ["thrust_2_x", "thrust_2_y"], sample_time=30.0, horizon=5)


def reel_law(family):
    """A reel law of ``family`` on the retrieval system, following Eq. (32) to 2 km."""
    return family(tc.presets.retrieval_two_body(), ["tension_1"], profile=PaperEq32(final_length=2.0e3, duration=30000.0))


@pytest.fixture(scope="module")
def rupp_law():
    return reel_law(tc.controllers.rupp)


@pytest.fixture(scope="module")
def libration_law():
    return reel_law(tc.controllers.libration_feedback)


@pytest.fixture(scope="module")
def periodic_lqr_controller(periodic):
    return tc.controllers.periodic_lqr(periodic, PERIODIC_INPUTS, samples=60)


@pytest.fixture(scope="module")
def runs(circular, lqr_controller):
    model = circular[0]
    times = np.linspace(0.0, 600.0, 31)
    start = {"theta_1": 0.02, "phi_1": 0.01}
    return {
        "open loop": tc.simulate(model, 600.0, start, t_eval=times, progress=False),
        "LQR": tc.simulate(model, 600.0, start, lqr_controller, t_eval=times, progress=False),
    }


@pytest.fixture(scope="module")
def estimated_controller(circular, sampled_lqr_controller):
    """The sampled LQR behind a Kalman filter of the chord's two angles."""
    sensors = [tc.Sensor("los_theta_1", noise=1e-4), tc.Sensor("los_phi_1", noise=1e-4)]
    return tc.controllers.with_estimator(sampled_lqr_controller, circular[2], sensors)


@pytest.fixture(scope="module")
def study(circular):
    """tc.design_lqr on the same model and inputs as ``runs``."""
    times = np.linspace(0.0, 600.0, 31)
    return tc.design_lqr(circular[0], ["thrust_2_x", "thrust_2_y"], duration=600.0, initial={"theta_1": 0.02}, t_eval=times)


@pytest.fixture(scope="module")
def deployment():
    return tc.controllers.optimal_deployment(reeled_dumbbell(), **DUMBBELL)


@pytest.fixture(scope="module")
def transfer():
    return tc.controllers.optimal_transfer(
        elevator(), ["drive_2"], distance=1.0e3, duration=3000.0, intervals=4, samples=2, progress=False
    )


# ---------------------------------------------------------------- the contract


@pytest.fixture(scope="module")
def modes(circular):
    return tc.modal_analysis(circular[2])


@pytest.fixture(scope="module")
def comparison(runs):
    return ClosedLoopComparison(runs)


@pytest.fixture(scope="module")
def branch(periodic):
    """The continuation to e = 0.1 with the monodromy at every point."""
    return tc.periodic_branch(periodic.model.system, ECCENTRICITY)


@pytest.fixture(scope="module")
def floquet_result(periodic):
    return tc.floquet(periodic)


@pytest.fixture(scope="module")
def eq_sensitivity(circular):
    model, eq, _ = circular
    return equilibrium_sensitivity(model, eq, PARAMETERS)


@pytest.fixture(scope="module")
def mode_sens(circular):
    return mode_sensitivity(circular[2], PARAMETERS)


def modal_columns(modes) -> list[str]:
    """ModalResult.to_dataframe: Mode.as_dict without index (the index) and participation, one
    ``participation <kind>`` column per kind, ``controllable``."""
    first = modes[0].as_dict()
    scalars = [key for key in first if key not in ("index", "participation")]
    return [*scalars, *[f"participation {kind}" for kind in first["participation"]], "controllable"]


def comparison_columns(comparison) -> list[str]:
    """ClosedLoopComparison.to_dataframe: every key figure of any run (key_figures), first seen first."""
    return list(dict.fromkeys(name for run in comparison.runs.values() for name in key_figures(run)))


def sensitivity_columns(_) -> list[str]:
    """ModeSensitivity.to_dataframe: lambda's ``real``, ``imag``, three derivative columns per parameter."""
    return ["real", "imag", *[f"d_{q}[{p}]" for p in PARAMETERS for q in ("real", "imag", "frequency_ratio")]]


# Result type -> (how to get it from the module's fixtures, its documented DataFrame columns).
RESULTS = {
    "Equilibrium": (lambda get: get("circular")[1], lambda eq: ["length", "stretch", "tension", "tension_upper"]),
    "LinearModel": (lambda get: get("circular")[2], lambda lin: [*lin.state_names, *lin.input_names]),
    "ModalResult": (lambda get: get("modes"), modal_columns),
    "SimulationResult": (lambda get: get("runs")["LQR"], lambda run: list(run.columns())),
    "ClosedLoopComparison": (lambda get: get("comparison"), comparison_columns),
    "LQRStudy": (lambda get: get("study"), lambda study: comparison_columns(study.comparison)),
    "PeriodicOrbit": (lambda get: get("periodic"), lambda orbit: ["t", *orbit.state_names]),
    "Branch": (lambda get: get("branch"), lambda b: ["eccentricity", "corrections", "max_modulus", *b.state_names]),
    "FloquetResult": (lambda get: get("floquet_result"), lambda _: FLOQUET_COLUMNS),
    "EquilibriumSensitivity": (lambda get: get("eq_sensitivity"), lambda _: PARAMETERS),
    "ModeSensitivity": (lambda get: get("mode_sens"), sensitivity_columns),
    "LQRDesign": (lambda get: get("lqr_controller").design, lambda design: list(design.lin.state_names)),
    "SampledLQRDesign": (lambda get: get("sampled_lqr_controller").design, lambda design: list(design.lin.state_names)),
    "MPCDesign": (lambda get: get("mpc_controller").design, lambda design: list(design.lin.state_names)),
    "EstimatorDesign": (lambda get: get("estimated_controller").design, lambda design: [s.name for s in design.sensors]),
    "RuppTensionLaw": (lambda get: get("rupp_law").design, lambda _: ["value"]),
    "LibrationTensionLaw": (lambda get: get("libration_law").design, lambda _: ["value"]),
    "PeriodicLQRDesign": (lambda get: get("periodic_lqr_controller").design, lambda design: list(design.orbit.state_names)),
    "ActuatorCheck": (
        lambda get: get("lqr_controller").design.actuator_check([tc.Actuator("thrust_2_x", 0.01)]),
        lambda _: ["bandwidth", "fastest_pole", "beyond"],
    ),
    "DeploymentSolution": (lambda get: get("deployment"), lambda solution: list(solution.columns())),
    "TransferSolution": (lambda get: get("transfer"), lambda solution: list(solution.columns())),
}
# A sensitivity is a table of numbers, one column per parameter: no picture a person would rather look at.
# An MPC's or a reel law's design is a few weights and bounds, a filter's a gain: a table, no picture either.
WITHOUT_PLOT = {
    "EquilibriumSensitivity",
    "ModeSensitivity",
    "MPCDesign",
    "RuppTensionLaw",
    "LibrationTensionLaw",
    "EstimatorDesign",
}


def result_of(request, name: str):
    """The result of type ``name``, built from (or taken from) the module's fixtures."""
    return RESULTS[name][0](request.getfixturevalue)


def key_tree(value):
    """The nested keys of a JSON document (lists: the key trees of their items)."""
    if isinstance(value, dict):
        return {key: key_tree(item) for key, item in value.items()}
    if isinstance(value, list):
        return [key_tree(item) for item in value]
    return None


def axes_with_data(fig) -> list:
    """The axes of ``fig`` that hold drawn data: lines, collections, images or bars."""
    return [ax for ax in fig.axes if ax.lines or ax.collections or ax.images or ax.patches]


@pytest.mark.parametrize("name", list(RESULTS))
def test_to_dict_survives_json_with_the_same_keys(request, name):
    data = result_of(request, name).to_dict()
    text = json.dumps(data, allow_nan=False)  # JSON-ready: no NaN or infinity anywhere
    assert key_tree(json.loads(text)) == key_tree(data)


@pytest.mark.parametrize("name", list(RESULTS))
def test_to_dataframe_has_the_documented_columns(request, name):
    result = result_of(request, name)
    frame = result.to_dataframe()
    assert isinstance(frame, pd.DataFrame) and len(frame) > 0
    assert list(frame.columns) == list(RESULTS[name][1](result))


@pytest.mark.parametrize("name", [name for name in RESULTS if name not in WITHOUT_PLOT])
def test_plot_returns_a_figure_with_data(request, name):
    fig = result_of(request, name).plot()
    assert isinstance(fig, matplotlib.figure.Figure)
    assert axes_with_data(fig), f"{name}.plot(): no axis holds data"


@pytest.mark.parametrize(
    "fixture",
    ["lqr_controller", "sampled_lqr_controller", "mpc_controller", "rupp_law", "libration_law", "periodic_lqr_controller"],
)
def test_controllers_expose_their_design_with_the_contract(request, fixture):
    design = request.getfixturevalue(fixture).design
    data = json.loads(json.dumps(design.to_dict(), allow_nan=False))
    assert data["input_names"] == list(request.getfixturevalue(fixture).input_names)
    assert isinstance(design.to_dataframe(), pd.DataFrame)


@pytest.mark.parametrize("fixture", ["deployment", "transfer"])
def test_planners_return_a_solution_with_a_profile(request, fixture):
    solution = request.getfixturevalue(fixture)
    profile = solution.profile()
    assert isinstance(profile, TabulatedProfile)
    np.testing.assert_array_equal(profile.times, solution.times)


# ---------------------------------------------------------------- what the numbers are


def test_transfer_distance_is_the_crawlers_s_and_length_its_alias(transfer):
    assert transfer.distance is transfer.length
    assert transfer.to_dataframe()["s"].tolist() == transfer.distance.tolist()
    np.testing.assert_array_equal(transfer.profile().lengths, transfer.distance)


def test_transfer_plot_draws_s_its_rate_the_drive_and_the_tensions(transfer):
    distance, rate, tension, _ = transfer.plot().axes
    np.testing.assert_allclose(distance.lines[0].get_ydata(), transfer.distance / 1e3)
    np.testing.assert_array_equal(rate.lines[0].get_ydata(), transfer.rate)
    drawn = {line.get_label(): line.get_ydata() for line in tension.lines}
    np.testing.assert_array_equal(drawn[f"drive_{transfer.body}"], transfer.drive)
    for name, column in zip(transfer.tension_names, transfer.tensions.T, strict=True):
        np.testing.assert_array_equal(drawn[name], column)


def test_floquet_table_and_unit_circle_hold_the_multipliers(floquet_result):
    floquet = floquet_result
    frame = floquet.to_dataframe()
    np.testing.assert_array_equal(frame["real"] + 1j * frame["imag"], floquet.values)
    np.testing.assert_array_equal(frame["exponent_real"] + 1j * frame["exponent_imag"], floquet.exponents)
    assert frame["kind"].tolist() == [m.kind for m in floquet.multipliers]
    drawn = {line.get_label(): line for line in floquet.plot().axes[0].lines}
    np.testing.assert_array_equal(drawn["multipliers"].get_xdata(), floquet.values.real)
    np.testing.assert_allclose(np.hypot(*drawn["|mu| = 1"].get_xydata().T), 1.0, rtol=1e-15)  # cos, sin: round-off


def test_branch_table_has_a_modulus_only_where_a_monodromy_was_computed(branch, periodic):
    frame = branch.to_dataframe()
    np.testing.assert_array_equal(frame["eccentricity"], branch.eccentricities)
    for point, modulus, entry in zip(branch.points, frame["max_modulus"], branch.to_dict()["points"], strict=True):
        expected = np.abs(np.linalg.eigvals(point.monodromy)).max()
        assert modulus == entry["max_modulus"] == expected
    # periodic_orbit's own branch computes the monodromy at its end only: NaN in the table, None in JSON.
    own = periodic.branch
    assert np.isnan(own.to_dataframe()["max_modulus"].iloc[0]) and own.to_dict()["points"][0]["max_modulus"] is None
    np.testing.assert_array_equal(own.to_dataframe()[list(own.state_names)].iloc[-1], periodic.state)


def test_branch_stability_chart_marks_the_fold():
    """The e-continuation of the dumbbell turns back at e ~ 0.446 (test_floquet): the chart draws max
    |mu| at every point and a vertical line at the fold (56 points: 9 to 16 s measured)."""
    branch = tc.periodic_branch(rigid_dumbbell(0.0), max_points=56)
    assert branch.folds
    ax = branch.plot().axes[0]
    curve = ax.lines[0]
    np.testing.assert_array_equal(curve.get_xdata(), branch.eccentricities)
    np.testing.assert_array_equal(curve.get_ydata(), [p.max_modulus for p in branch.points])
    marked = [line.get_xdata()[0] for line in ax.lines if line.get_label() == "fold"]
    assert marked == branch.folds[:1]


def test_periodic_orbit_table_is_its_trajectory_over_one_period(periodic):
    frame = periodic.to_dataframe(samples=11)
    t, states = periodic.trajectory(11)
    np.testing.assert_array_equal(frame["t"], t)
    np.testing.assert_array_equal(frame[list(periodic.state_names)].to_numpy(), states)
    assert frame["t"].iloc[-1] == pytest.approx(periodic.period)
    assert periodic.to_dict()["state"] == dict(zip(periodic.state_names, periodic.state.tolist(), strict=True))


def test_sensitivity_tables_are_the_derivatives_by_name(eq_sensitivity, mode_sens, circular):
    model = circular[0]
    eq_sens = eq_sensitivity
    frame = eq_sens.to_dataframe()
    for k, name in enumerate(model.coordinate_names):
        np.testing.assert_array_equal(frame.loc[("q", name)], eq_sens.q[k])
    np.testing.assert_array_equal(frame.loc[("tension_upper", "1")], eq_sens.tension_upper[0])
    assert eq_sens.to_dict()["inputs"] == {n: row.tolist() for n, row in zip(model.input_names, eq_sens.inputs, strict=True)}
    table = mode_sens.to_dataframe()
    np.testing.assert_array_equal(table["real"] + 1j * table["imag"], mode_sens.eigenvalues)
    np.testing.assert_array_equal(table[f"d_frequency_ratio[{PARAMETERS[1]}]"], mode_sens.frequency_ratio[:, 1])


def test_lqr_design_as_data_is_its_gain_weights_and_open_bounds(lqr_controller):
    design = lqr_controller.design
    data = design.to_dict()
    np.testing.assert_array_equal(np.array(data["K"]), design.K)
    assert data["state_weights"] == dict(zip(design.lin.state_names, np.diag(design.Q).tolist(), strict=True))
    assert set(data["low"].values()) == set(data["high"].values()) == {None}  # thrusters: both sides open by default
    eigenvalues = np.array(data["closed_loop_eigenvalues"]["real"]) + 1j * np.array(data["closed_loop_eigenvalues"]["imag"])
    np.testing.assert_allclose(np.sort_complex(eigenvalues), np.sort_complex(np.linalg.eigvals(design.closed_loop.A)))
    frame = design.to_dataframe()
    assert frame.loc["thrust_2_y", "theta_1"] == design.K[1, design.lin.state_names.index("theta_1")]
    image = design.plot().axes[0].images[0].get_array()
    assert image[1, 0] == pytest.approx(np.log10(abs(design.K[1, 0])))


def test_periodic_lqr_design_table_and_multipliers(periodic_lqr_controller):
    design = periodic_lqr_controller.design
    frame = design.to_dataframe()
    k = design.samples // 2
    np.testing.assert_array_equal(frame.loc[(k * design.sample_time, PERIODIC_INPUTS[1])], design.gains[k, 1])
    data = design.to_dict()
    np.testing.assert_array_equal(
        np.array(data["multipliers"]["real"]) + 1j * np.array(data["multipliers"]["imag"]), design.multipliers
    )
    drawn = {line.get_label(): line for line in design.plot().axes[0].lines}
    np.testing.assert_array_equal(drawn["closed loop"].get_xdata(), design.multipliers.real)
    assert np.hypot(*drawn["closed loop"].get_xydata().T).max() < 1.0 <= np.hypot(*drawn["open loop"].get_xydata().T).max()


def test_mpc_design_plans_with_the_lqr_weights_and_its_own_horizon(mpc_controller, lqr_controller):
    design, data = mpc_controller.design, mpc_controller.design.to_dict()
    np.testing.assert_array_equal(design.Q, lqr_controller.design.Q)  # same defaults, same inputs
    assert (data["sample_time"], data["horizon"]) == (mpc_controller.sample_time, mpc_controller.horizon)
    assert data["tension_window"] == [None, None] and data["length_excursion"] is None  # none asked
    np.testing.assert_array_equal(design.to_dataframe().to_numpy(), mpc_controller.gain)


@pytest.mark.parametrize("fixture", ["rupp_law", "libration_law"])
def test_reel_law_design_is_its_gains_and_clip(request, fixture):
    law = request.getfixturevalue(fixture)
    data = law.design.to_dict()
    assert data["gains"] == law.gains and data["family"] == type(law).__name__
    assert (data["floor"], data["ceiling"]) == (law.floor, None)  # default: >= 0, no ceiling
    assert law.to_dataframe()["value"].to_dict() == law.gains


# ---------------------------------------------------------------- one vocabulary (docs/conventions.md "Names")

CONTROLLERS = [
    "lqr_controller",
    "sampled_lqr_controller",
    "mpc_controller",
    "rupp_law",
    "libration_law",
    "periodic_lqr_controller",
    "estimated_controller",
    "lqg_controller",
]


@pytest.fixture(scope="module")
def lqg_controller(circular):
    sensors = [tc.Sensor(name, noise=1e-4, sample_period=0.5) for name in ("los_theta_1", "los_phi_1")]
    return tc.controllers.lqg(circular[2], PERIODIC_INPUTS, sensors)


@pytest.mark.parametrize("fixture", CONTROLLERS)
def test_every_controller_names_its_inputs_input_names(request, fixture):
    controller = request.getfixturevalue(fixture)
    names = controller.input_names
    assert isinstance(names, tuple) and names and all(isinstance(name, str) for name in names)
    with pytest.warns(DeprecationWarning, match=r"\.inputs is deprecated .* use \w+\.input_names"):
        assert controller.inputs == names


def test_every_state_is_called_state_and_is_x_in_model_order(circular, runs, periodic):
    model, eq, lin = circular
    n = model.n_q
    np.testing.assert_array_equal(eq.state, np.concatenate([list(eq.q.values()), np.zeros(n)]))
    np.testing.assert_array_equal(lin.state, eq.state)  # the operating point is the equilibrium
    run = runs["open loop"]
    assert run.state.shape == (len(run.t), 2 * n)
    np.testing.assert_array_equal(run.state, np.hstack([run.q, run.qdot]))
    assert periodic.state.shape == (2 * n,) and periodic.branch.points[-1].state.shape == (2 * n,)
    assert model.coordinate_names == eq.coordinate_names == run.coordinate_names == lin.state_names[:n]
    np.testing.assert_array_equal(lin.inputs, eq.inputs)  # values: the nominal inputs


@pytest.mark.parametrize(
    ("owner", "old", "new"),
    [
        ("model", "names", "coordinate_names"),
        ("eq", "names", "coordinate_names"),
        ("run", "names", "coordinate_names"),
        ("run", "x", "state"),
        ("lin", "x0", "state"),
        ("lin", "u0", "inputs"),
    ],
)
def test_old_names_still_read_the_new_ones_with_a_warning(circular, runs, owner, old, new):
    model, eq, lin = circular
    obj = {"model": model, "eq": eq, "lin": lin, "run": runs["open loop"]}[owner]
    with pytest.warns(DeprecationWarning, match=rf"{type(obj).__name__}\.{old} is deprecated .* use {type(obj).__name__}\.{new}"):
        value = getattr(obj, old)
    np.testing.assert_array_equal(np.asarray(value), np.asarray(getattr(obj, new)))


def test_equilibrium_vector_is_q_alone_with_a_warning(circular):
    model, eq, _ = circular
    with pytest.warns(DeprecationWarning, match=r"Equilibrium\.vector .* use Equilibrium\.state\[:n_q\]"):
        np.testing.assert_array_equal(eq.vector, eq.state[: model.n_q])


def test_a_controller_written_with_the_old_inputs_attribute_still_runs_the_same(circular):
    """Declared in the class body, or assigned in ``__init__``: ``inputs`` becomes ``input_names``, with
    a warning, and the closed loop is the one written with the new name (exactly: the same law)."""
    model = circular[0]
    nominal = float(tc.equilibrium(model).inputs[model.input_names.index("thrust_2_y")])

    with pytest.warns(DeprecationWarning, match=r"OldBody\.inputs is deprecated"):

        class OldBody(tc.SampledController):
            inputs = ("thrust_2_y",)
            sample_time = 60.0

            def compute(self, t, x):
                return np.array([nominal - 0.1 * x[1]])

    class OldInit(OldBody):
        def __init__(self):
            self.inputs = ("thrust_2_y",)

    class New(OldBody):
        input_names = ("thrust_2_y",)

    assert OldBody.input_names == ("thrust_2_y",) and "inputs" not in OldBody.__dict__
    with pytest.warns(DeprecationWarning, match=r"OldInit\.inputs is deprecated"):
        old_init = OldInit()
    assert old_init.input_names == ("thrust_2_y",)
    runs = [tc.simulate(model, 300.0, {"theta_1": 0.02}, c, progress=False) for c in (OldBody(), old_init, New())]
    for run in runs[:2]:
        np.testing.assert_array_equal(run.state, runs[2].state)
