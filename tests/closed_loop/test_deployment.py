"""Optimal deployment (controllers/deployment.py): the paper's TECS deployment (tether 2, 1 -> 10 km in
5,600 s) from the equilibrium at 1 km, optimised on the rigid reduced model and replayed in the full
flexible model against Eq. (32)."""

import dataclasses
import json
from pathlib import Path

import matplotlib
import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.cases.circular import deployment_figures, deployment_replays, tecs_one_km
from tethercontrol.cli import main
from tethercontrol.controllers import Limits
from tethercontrol.controllers.deployment import optimal_deployment
from tethercontrol.planning.solution import PlanningError
from tethercontrol.system.profiles import TabulatedProfile


@pytest.fixture(scope="module")
def optimal():
    solution = optimal_deployment(tecs_one_km(), ["tension_2"], final_length=10.0e3, duration=5600.0, progress=False)
    return solution, deployment_replays(solution)


def test_optimal_profile_respects_its_limits(optimal):
    solution, _ = optimal
    assert solution.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    # IPOPT stops at its acceptable level (constraint violation below 1e-4): millimetres here.
    assert solution.length[0] == pytest.approx(1.0e3) and solution.length[-1] == pytest.approx(10.0e3, abs=1e-3)
    assert np.abs(solution.rate).max() <= 2 * 9.0e3 / 5600.0 + 1e-9  # no faster than Eq. (32)'s peak


def test_optimal_profile_leaves_a_tenth_of_eq32_residual_libration(optimal):
    _, runs = optimal
    after = {label: run.t > 5600.0 for label, run in runs.items()}
    residual = {label: [np.abs(run[f"theta_{j}"][after[label]]).max() for j in (1, 2, 3)] for label, run in runs.items()}
    for j in (1, 2):  # tethers 2 and 3 (indices 1, 2)
        assert residual["optimal"][j] <= 0.1 * residual["Eq. (32)"][j]
    assert residual["optimal"][0] <= residual["Eq. (32)"][0]
    for run in runs.values():
        assert run.status == "completed" and run.tension_min.min() > 0.0


def test_reduced_model_prediction_agrees_with_the_flexible_replay(optimal):
    """The rigid reduced model ignores stretch (0.6 %, growing during deployment) and tether
    vibration: over the deployment its in-plane librations follow the flexible replay's to a few per
    cent of their size (the largest |theta_j| of the replay, 0.011-0.17 rad). Measured at the knots:
    3.1 % for theta_1 (the smallest libration), 1.3 % and 1.6 % for theta_2 and theta_3; asserted
    at 6 %, 2x the largest. The deployment is planar: both keep every phi_j at zero."""
    solution, runs = optimal
    replay = runs["optimal"]
    for j in (1, 2, 3):
        replayed = np.interp(solution.times, replay.t, replay[f"theta_{j}"])  # 3 s samples, 3,000 s period
        gap = np.abs(replayed - solution.predicted(f"theta_{j}")).max() / np.abs(replayed).max()
        print(f"theta_{j}: reduced vs flexible {gap:.2%} of the replay's largest |theta_{j}|")
        assert gap < 0.06, j
        assert np.abs(replay[f"phi_{j}"]).max() < 1e-12 and np.abs(solution.predicted(f"phi_{j}")).max() < 1e-12, j


# Regression against baselines.json (python -m tests.closed_loop.make_baselines tecs_optimal_deployment).
# Eq. (32)'s replay is a fixed simulation: 1e-4 as for every closed-loop figure. The optimal profile
# is where IPOPT stops (acceptable level, 1e-4 on the scaled KKT error), and its residual libration
# is 1/75 of Eq. (32)'s: a small remainder that a neighbouring iterate changes at the 1e-3 level, so
# its figures get 1e-2.
OPTIMAL_RELATIVE, FIXED_RELATIVE = 1e-2, 1e-4


def test_deployment_figures_match_baselines(optimal):
    expected = json.loads(Path(__file__).with_name("baselines.json").read_text())["tecs_optimal_deployment"]
    figures = deployment_figures(*optimal)
    assert set(figures) == set(expected)
    problems = []
    for name, value in sorted(expected.items()):
        relative = FIXED_RELATIVE if name.startswith("eq32") else OPTIMAL_RELATIVE
        if abs(figures[name] - value) > relative * abs(value):
            problems.append(f"  {name}: baseline {value:.8g}, now {figures[name]:.8g} (allowed {relative:g} relative)")
    assert not problems, "optimal deployment differs from its baseline:\n" + "\n".join(problems)


def _dumbbell() -> tc.TetheredSystem:
    """Table 2's end bodies on a near-massless 2 km tether (1e-9 kg/m): the rigid model is then the
    classical dumbbell, whose reel tension has a closed form."""
    tether = tc.Tether(2.0e3, 1e-9, 2.8e5, tc.Modes(1, 1, 1), "fixed", None, "lower")
    bodies = (tc.Body(1.0e5, "station"), tc.Body(500.0, "subsatellite"))
    return tc.TetheredSystem(bodies, (tether,), tc.Orbit(radius=6657.0e3), "dumbbell")


DUMBBELL = dict(inputs=["tension_1"], final_length=6.0e3, duration=3000.0, intervals=8, progress=False)


@pytest.fixture(scope="module")
def dumbbell_free():
    return optimal_deployment(_dumbbell(), **DUMBBELL)


def test_reel_tension_is_the_dumbbell_closed_form(dumbbell_free):
    """Planar dumbbell, massless tether: T = m* (l (Omega + theta')^2 + Omega^2 l (3 cos^2 theta - 1) - l''),
    m* = m1 m2 / (m1 + m2). The OCP gets T from the length row of M q'' = f: an independent route."""
    solution = dumbbell_free
    omega = _dumbbell().orbit.mean_motion
    reduced_mass = 1.0e5 * 500.0 / (1.0e5 + 500.0)
    theta, rate, length = solution.predicted("theta_1"), solution.predicted("theta_1_dot"), solution.length
    accel = np.concatenate([solution.acceleration[:1], solution.acceleration])  # left limits at the knots
    closed = reduced_mass * (length * (omega + rate) ** 2 + omega**2 * length * (3 * np.cos(theta) ** 2 - 1) - accel)
    # 1e-6 relative: the tether's 6e-6 kg against the 497.5 kg reduced mass, and solver round-off.
    np.testing.assert_allclose(solution.knot_tensions()[:, 0], closed, rtol=1e-6)


def test_solution_as_data_matches_the_cli_table(dumbbell_free, tmp_path):
    solution = dumbbell_free
    data = json.loads(json.dumps(solution.to_dict()))
    assert data["status"] == solution.status and data["columns"]["length"] == solution.length.tolist()
    frame = solution.to_dataframe()
    assert list(frame.columns[:4]) == ["t", "length", "rate", "acceleration"] and len(frame) == len(solution.times)
    np.testing.assert_array_equal(frame["predicted_tension_1_lower"], solution.knot_tensions()[:, 0])
    fig = solution.plot()
    np.testing.assert_array_equal(fig.axes[1].lines[0].get_ydata(), solution.rate)
    matplotlib.pyplot.close(fig)


def test_tension_floor_holds_where_the_unconstrained_optimum_goes_below(dumbbell_free):
    lowest = dumbbell_free.tensions.min()
    equilibrium = 3.0 * _dumbbell().orbit.mean_motion ** 2 * 2.0e3 * 1.0e5 * 500.0 / 1.005e5
    floor = 0.5 * (lowest + equilibrium)
    assert lowest < floor  # so the floor binds
    constrained = optimal_deployment(_dumbbell(), **DUMBBELL, limits=Limits(tension_window=(floor, None)))
    assert constrained.tensions.min() >= floor  # the smooth minimum is conservative
    assert constrained.length[-1] == pytest.approx(6.0e3, abs=1e-3) and constrained.rate[-1] == pytest.approx(0.0, abs=1e-6)


def test_free_final_time_trades_duration_against_libration():
    solution = optimal_deployment(
        _dumbbell(), **DUMBBELL, weights={"final_time": 1.0}, free_final_time=True, time_bounds=(1500.0, 3000.0)
    )
    assert 1500.0 <= solution.duration < 3000.0 - 1.0
    assert solution.times[-1] == pytest.approx(solution.duration)
    assert solution.length[-1] == pytest.approx(6.0e3, abs=1e-3)
    assert np.abs(solution.rate).max() <= 2 * 4.0e3 / 3000.0 + 1e-9


def _flexible_dumbbell() -> tc.TetheredSystem:
    """Table 2's end bodies on a 2 km, 10 kg tether (5 g/m) with one mode of each kind."""
    tether = tc.Tether(2.0e3, 5e-3, 2.8e5, tc.Modes(1, 1, 1), "fixed", None, "lower")
    return dataclasses.replace(_dumbbell(), tethers=(tether,), name="flexible dumbbell")


FLEXIBLE = dict(inputs=["tension_1"], final_length=4.0e3, duration=3000.0, intervals=8, progress=False)


@pytest.fixture(scope="module")
def flexible_pair():
    """The reduced optimum and 5 flexible iterations from it. Converging takes 116 iterations
    (220 s): the flexible objective is flat near its optimum (4.658e-3 for the last 60). The replay
    test holds for any iterate, so the last one serves."""
    reduced = optimal_deployment(_flexible_dumbbell(), **FLEXIBLE)
    try:
        flexible = optimal_deployment(_flexible_dumbbell(), **FLEXIBLE, flexible=True, warm_start=reduced, max_iterations=5)
    except PlanningError as exc:
        assert "Maximum_Iterations_Exceeded" in str(exc)
        flexible = exc.last
    return reduced, flexible


def _replay(solution) -> tc.SimulationResult:
    system = _flexible_dumbbell()
    tether = dataclasses.replace(system.tethers[0], length_control="prescribed", profile=solution.profile())
    spec = dataclasses.replace(system, tethers=(tether,))
    return tc.simulate(spec, solution.duration, t_eval=solution.sample_times, rtol=1e-10, atol=1e-10, progress=False)


def test_flexible_prediction_is_its_nonlinear_replay(flexible_pair):
    """Two routes through the same equations: the OCP's length coordinate with l'' imposed (CVODES)
    and tc.simulate's prescribed length (IDAS), both at tolerance 1e-10, the profile's Hermite table
    being the OCP's exact piecewise quadratic. Measured: 6e-10 rad in theta, 3e-7 m / 6e-7 m in the
    stretch and bending coordinates, 1e-4 N in tension; asserted with a factor of ten or more."""
    _, solution = flexible_pair
    assert solution.tension_names == ("tension_1_lower", "tension_1_upper")
    run = _replay(solution)
    assert run.status == "completed"
    for name in solution.state_names:
        if name.startswith("length"):
            continue
        allowed = 1e-8 if name.split("_")[0] in ("theta", "phi") else 1e-5
        assert abs(run[name][-1] - solution.predicted(name)[-1]) < allowed, name
    # Samples after t = 0 (the first reported sample is the right limit of l'' at the start).
    np.testing.assert_allclose(run.tension_lower[1:, 0], solution.tensions[1:, 0], atol=1e-3)
    np.testing.assert_allclose(run.tension_upper[1:, 0], solution.tensions[1:, 1], atol=1e-3)


def test_bad_arguments_name_the_field():
    def solve(**changes):
        return optimal_deployment(_dumbbell(), **{**DUMBBELL, **changes})

    with pytest.raises(ValueError, match=r"inputs: optimal_deployment drives one reel, one of \['tension_1'\]"):
        solve(inputs=["tension_2"])
    with pytest.raises(ValueError, match="final_length"):
        solve(final_length=2.0e3)
    with pytest.raises(ValueError, match="max_iterations"):
        solve(max_iterations=-1)
    with pytest.raises(ValueError, match=r"weights\['effort'\]: must be a finite number >= 0"):
        solve(weights={"effort": -1.0})
    with pytest.raises(ValueError, match="weights: every objective weight is zero"):
        solve(weights={"terminal_libration": 0.0, "effort": 0.0})
    with pytest.raises(ValueError, match=r"limits.bounds: optimal_deployment cannot hold it"):
        solve(limits=Limits(bounds={"tension": (0.0, None)}))
    with pytest.raises(ValueError, match=r"limits.tension_window: optimal_deployment holds a floor only"):
        solve(limits=Limits(tension_window=(1.0, 100.0)))


DUMBBELL_FILE = """
name = "dumbbell"
[orbit]
radius = 6657.0e3
[[bodies]]
mass = 1.0e5
[[bodies]]
mass = 500.0
[[tethers]]
length = 2000.0
density = 1.0e-9
axial_stiffness = 2.8e5
"""


def test_cli_writes_the_profile_with_predicted_tensions(tmp_path, capsys):
    system, out = tmp_path / "dumbbell.toml", tmp_path / "profile.csv"
    system.write_text(DUMBBELL_FILE)
    argv = ["optimize-deployment", str(system), "--tether", "1", "--final-length", "6000", "--duration", "3000"]
    options = ["--intervals", "8", "--tension-floor", "2.0", "--max-iterations", "100", "--out", str(out), "--no-progress"]
    assert main([*argv, *options]) == 0
    header = out.read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "length", "rate", "acceleration"] and "predicted_tension_1_lower" in header
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    assert table[-1, 1] == pytest.approx(6000.0, abs=1e-3) and table[:, header.index("predicted_tension_1_lower")].min() >= 2.0
    # The CSV is a valid tabulated profile for the tether (profile = { kind = "table", file = ... }).
    profile = TabulatedProfile.from_csv(out)
    profile.validate("tethers[1].profile", 2000.0)
    assert profile.max_length == pytest.approx(6000.0, abs=1e-3)
