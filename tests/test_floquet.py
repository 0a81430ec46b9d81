"""Periodic solutions on elliptic orbits, their Floquet analysis and periodic LQR.

Tolerances: the flow map is integrated at CVODES tolerance 1e-14 in the scaled variables (mean
anomaly, q'/n), which keeps the multipliers of a 180 Omega longitudinal mode within 1.3e-11 of the
unit circle (1.5e-8 at 1e-12; tethercontrol/analysis/flowmap.py); the 1e-8 and 1e-10 of the checks below
are the issue's, with that margin.
"""

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.optimize

import tethercontrol as tc
from tethercontrol.analysis.flowmap import FlowMap
from tethercontrol.analysis.periodic import in_plane_states, state_deviation, with_eccentricity
from tethercontrol.cases.elliptic import PERIODIC_SCENARIOS, deviations, periodic_key_figures
from tethercontrol.controllers.periodic_quadratic import PeriodicLQRController

SEMI_MAJOR_AXIS = 4.2e7  # m: the perigee stays above the Earth up to e = 0.84 (the branch ends at 0.45)


def dumbbell(eccentricity: float) -> tc.TetheredSystem:
    """A rigid massless dumbbell (modes all 0): the textbook pitch/roll problem."""
    orbit = with_eccentricity(tc.Orbit(radius=SEMI_MAJOR_AXIS), eccentricity)
    return tc.chain([1.0e3, 200.0], [5.0e3], 0.0, 1.0e9, orbit, tc.Modes(0, 0, 0), name="dumbbell")


def flexible(eccentricity: float) -> tc.TetheredSystem:
    """A massive elastic two-body tether, one mode per direction (18.7 and 180 Omega)."""
    orbit = with_eccentricity(tc.Orbit(radius=7.2e6), eccentricity)
    return tc.chain([1.0e3, 400.0], [5.0e3], 5.0e-3, 5.0e4, orbit, name="flexible")


@pytest.fixture(scope="module")
def orbits():
    """Periodic solutions, computed once: name -> PeriodicOrbit."""
    cache = {}

    def get(name, system):
        if name not in cache:
            cache[name] = tc.periodic_orbit(system)
        return cache[name]

    return get


def matched(expected: np.ndarray, found: np.ndarray) -> float:
    """Largest distance from each expected value to an unused nearest found one."""
    remaining = list(found)
    worst = 0.0
    for value in sorted(expected, key=lambda v: (v.real, v.imag)):
        k = int(np.argmin([abs(value - r) for r in remaining]))
        worst = max(worst, abs(value - remaining.pop(k)))
    return worst


@pytest.mark.parametrize("system", [dumbbell(0.0), flexible(0.0)], ids=["dumbbell", "flexible"])
def test_circular_orbit_periodic_solution_is_the_equilibrium_with_multipliers_exp_lambda_t(system):
    model = tc.Model(system)
    result = tc.floquet(model)
    eq = tc.equilibrium(model)
    np.testing.assert_allclose(result.orbit.state, eq.state, atol=1e-12)
    lin = tc.linearize(model, eq)
    period = 2.0 * math.pi / system.orbit.mean_motion
    expected = np.exp(np.linalg.eigvals(lin.A) * period)
    error = matched(expected, result.values)
    print(f"{system.name}: max |mu - exp(lambda T)| = {error:.1e}")
    assert error < 1e-8
    assert result.stable


@pytest.mark.parametrize("name", ["dumbbell", "flexible"])
def test_periodic_solution_returns_to_its_start_after_one_period(orbits, name):
    """An independent integration (tc.simulate: IDAS on the DAE M a = f) from the periodic state.
    At IDAS rtol 1e-12 the flexible case returns within 2.3e-10 (its own error); at 1e-13, 3e-11."""
    system = dumbbell(0.1) if name == "dumbbell" else flexible(0.05)
    orbit = orbits(name, system)
    assert orbit.residual < 1e-10
    run = tc.simulate(orbit.model, orbit.period, orbit.state, t_eval=[orbit.period], rtol=1e-13, atol=1e-16, progress=False)
    returned = state_deviation(orbit.model, run.state[-1], orbit.state)
    print(f"{name}: shooting residual {orbit.residual:.1e}, tc.simulate returns within {returned:.1e}")
    assert returned < 1e-10


def test_monodromy_equals_central_differences_of_the_flow_map(orbits):
    """Column by column, in the solver's scale-free coordinates (lengths and amplitudes as fractions
    of their tether's length: in metres, 1e-11 m of integration noise in xi is 2e-9 m per radian in
    the rate of the 180 Omega longitudinal mode, and the differences would measure that). The flow
    map differenced is the plain integration of M q'' = f, not the variational equations the
    monodromy comes from.

    Error of a central difference with step h: eps / h (eps the end state's integration error) plus
    c h^2 (the elastic forces' curvature). Measured: eps = 7.4e-14 at the flow's tolerance 1e-14
    (against 1e-16), which gave 5.2e-7 at h = 1e-7 and 1.2e-6 at 3e-8; c h^2 = 8.1e-7 at h = 1e-6.
    h = 3e-7 minimises the sum, bounded by 2.5e-7 + 7.3e-8 = 3.2e-7 (measured 8.2e-8): asserted
    at 6e-7, about 2x that bound. (A tighter flow, 1e-15, costs 10x and gains 4x.)"""
    orbit = orbits("flexible", flexible(0.05))
    flow = orbit.flow
    y0 = flow.to_scaled(orbit.state)
    weight = np.array([state_deviation(orbit.model, np.eye(len(y0))[k] * flow.scale, 0.0) for k in range(len(y0))])
    exact = weight[:, None] * flow.sensitivities(y0)[1] / weight[None, :]
    step = 3e-7
    worst = 0.0
    for j in range(len(y0)):
        plus, minus = y0.copy(), y0.copy()
        plus[j] += step / weight[j]
        minus[j] -= step / weight[j]
        column = weight * (flow.end(plus) - flow.end(minus)) / (2.0 * step)
        error = np.abs(column - exact[:, j]).max() / max(1.0, np.abs(exact[:, j]).max())
        worst = max(worst, error)
        assert error < 6e-7, j
    print(f"monodromy vs central differences: largest column error {worst:.1e}")


def test_undamped_multipliers_come_in_reciprocal_pairs(orbits):
    """The undamped system is Hamiltonian: the monodromy is symplectic (in canonical coordinates),
    so with every multiplier mu comes 1/mu, and det = 1."""
    result = tc.floquet(orbits("flexible", flexible(0.05)))
    values = result.values
    defects = [np.min(np.abs(value * values - 1.0)) for value in values]
    print(f"largest |mu mu' - 1| = {max(defects):.1e}, |det - 1| = {abs(np.prod(values) - 1.0):.1e}")
    assert max(defects) < 1e-8
    assert abs(np.prod(values) - 1.0) < 1e-8


def _kepler(e: float, n: float, t: float) -> tuple[float, float, float]:
    """True anomaly, its rate [rad/s] and mu/R^3 [1/s^2] at time t from perigee."""
    mean = n * t
    ecc = mean
    for _ in range(60):
        ecc -= (ecc - e * math.sin(ecc) - mean) / (1.0 - e * math.cos(ecc))
    nu = 2.0 * math.atan2(math.sqrt(1 + e) * math.sin(ecc / 2), math.sqrt(1 - e) * math.cos(ecc / 2))
    ratio = 1.0 / (1.0 - e * math.cos(ecc))  # a / R
    nu_rate = n * math.sqrt(1 - e * e) * ratio**2
    return nu, nu_rate, n * n * ratio**3


def _dumbbell_rhs(e: float, n: float):
    """Independent equations of a rigid dumbbell (L = (1/2)(phi'^2 + cos^2 phi psi'^2) +
    (3 mu / 2 R^3) cos^2 phi cos^2 theta per m* l^2, psi = nu + theta): the pitch equation
    psi'' = -3 (mu/R^3) sin theta cos theta in the plane, and about it the linear variations of
    theta and of the roll phi'' = -(psi'^2 + 3 (mu/R^3) cos^2 theta) phi."""

    def rhs(t, y):
        psi, psi_rate = y[0], y[1]
        nu, _, gradient = _kepler(e, n, t)
        theta = psi - nu
        pitch = [psi_rate, -3.0 * gradient * math.sin(theta) * math.cos(theta)]
        d_pitch = y[2:6].reshape(2, 2)
        d_roll = y[6:10].reshape(2, 2)
        a_pitch = np.array([[0.0, 1.0], [-3.0 * gradient * math.cos(2 * theta), 0.0]])
        a_roll = np.array([[0.0, 1.0], [-(psi_rate**2 + 3.0 * gradient * math.cos(theta) ** 2), 0.0]])
        return np.concatenate([pitch, (a_pitch @ d_pitch).ravel(), (a_roll @ d_roll).ravel()])

    return rhs


def _independent_dumbbell(e: float, guess: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Periodic (theta, theta') at perigee by Newton's method on DOP853 integrations of the pitch
    equation and its variation, with the pitch and roll multipliers."""
    n = math.sqrt(tc.system.orbit.MU_EARTH / SEMI_MAJOR_AXIS**3)
    period = 2.0 * math.pi / n
    rhs = _dumbbell_rhs(e, n)
    _, nu_rate0, _ = _kepler(e, n, 0.0)
    z = np.array(guess, float)  # theta [rad], theta' [rad/s]
    for _ in range(20):
        start = np.concatenate([[z[0], z[1] + nu_rate0], np.eye(2).ravel(), np.eye(2).ravel()])
        end = scipy.integrate.solve_ivp(rhs, (0.0, period), start, method="DOP853", rtol=1e-13, atol=1e-15).y[:, -1]
        residual = np.array([end[0] - 2.0 * math.pi - z[0], end[1] - nu_rate0 - z[1]])
        pitch = end[2:6].reshape(2, 2)
        if abs(residual[0]) < 1e-13 and abs(residual[1]) < 1e-13 * n:
            break
        z = z - np.linalg.solve(pitch - np.eye(2), residual)
    else:
        raise AssertionError(f"independent shooting did not converge (residual {residual})")
    roll = end[6:10].reshape(2, 2)
    return z, np.linalg.eigvals(pitch), np.linalg.eigvals(roll)


@pytest.mark.parametrize("e", [0.1, 0.3])
def test_dumbbell_matches_independent_pitch_and_roll_equations(e):
    """State at perigee to 1e-9 rad (and rad per radian of mean anomaly); in-plane (pitch) and
    out-of-plane (roll) multipliers to 1e-8."""
    result = tc.floquet(dumbbell(e))
    orbit = result.orbit
    state, pitch, roll = _independent_dumbbell(e, orbit.state[[0, 2]] + [1e-3, 1e-6])
    n = orbit.model.system.orbit.mean_motion
    in_plane = np.array([m.value for m in result.multipliers if m.kind == "in-plane libration"])
    out_of_plane = np.array([m.value for m in result.multipliers if m.kind == "out-of-plane libration"])
    errors = (
        abs(orbit.state[0] - state[0]),
        abs(orbit.state[2] - state[1]) / n,
        matched(pitch, in_plane),
        matched(roll, out_of_plane),
    )
    print("e = {}: theta(0) {:.1e}, theta'(0)/n {:.1e}, pitch multipliers {:.1e}, roll multipliers {:.1e}".format(e, *errors))
    assert errors[0] < 1e-9 and errors[1] < 1e-9
    assert errors[2] < 1e-8 and errors[3] < 1e-8


def _stability(e: float) -> dict[str, float]:
    """Largest |mu| - 1 of the dumbbell's pitch and roll multipliers at eccentricity e, and the
    least real pitch multiplier."""
    multipliers = tc.floquet(dumbbell(e)).multipliers
    pitch = [m.value for m in multipliers if m.kind == "in-plane libration"]
    roll = [m.value for m in multipliers if m.kind == "out-of-plane libration"]
    return {"pitch": max(map(abs, pitch)) - 1.0, "roll": max(map(abs, roll)) - 1.0, "least": min(v.real for v in pitch)}


def test_dumbbell_stability_chart_boundaries():
    """docs/validation.md's chart (examples/floquet_dumbbell.py): pitch period doubling from
    e = 0.3533 to 0.4273, roll unstable below 0.4246, both stable from 0.4273 to the fold. Bracketed
    at four points; stable means every |mu| within 1e-9 of 1, the stability verdict's allowance."""
    below, doubling, between, both = (_stability(e) for e in (0.350, 0.357, 0.4265, 0.430))
    assert below["pitch"] < 1e-9 < below["roll"]  # 0.350: pitch stable, roll unstable
    assert doubling["least"] < -1.0 and doubling["roll"] > 1e-9  # 0.357: a pitch multiplier below -1
    assert between["least"] < -1.0 and between["roll"] < 1e-9  # 0.4265: roll stable, pitch not yet
    assert both["pitch"] < 1e-9 and both["roll"] < 1e-9  # 0.430: both stable


def test_branch_ends_at_a_fold_named_in_the_error():
    """The rigid dumbbell's branch turns back at e = 0.4456 (docs/validation.md); asking beyond it
    names the fold."""
    with pytest.raises(tc.PeriodicOrbitError, match="fold at e = 0.44") as caught:
        tc.periodic_orbit(dumbbell(0.46))
    error = caught.value
    assert 0.440 < error.eccentricity < 0.450
    branch = error.branch
    assert branch.folds and max(branch.eccentricities) == pytest.approx(error.eccentricity, abs=2e-3)


def test_prescribed_length_is_rejected_naming_the_field():
    system = tc.presets.tecs_deployment(initial=None)
    with pytest.raises(ValueError, match=r"tethers\[2\].length_control"):
        tc.periodic_orbit(system)


def test_a_reel_at_constant_tension_is_refused_before_any_work():
    """A reel at its nominal tension makes the length unstable (docs/validation.md, section 11): the
    continuation is refused at once, naming the tether."""
    reeled = tc.presets.tecs_reeled(initial=None)
    elliptic = dataclasses.replace(reeled, orbit=with_eccentricity(reeled.orbit, 0.01))
    with pytest.raises(ValueError, match=r"tethers\[1\].length_control: periodic solutions on an elliptic orbit"):
        tc.floquet(elliptic)


def test_kinds_and_amplitudes_of_the_flexible_tether(orbits):
    result = tc.floquet(orbits("flexible", flexible(0.05)))
    kinds = sorted(m.kind for m in result.multipliers)
    expected = ["in-plane libration", "in-plane transverse", "longitudinal", "out-of-plane libration", "out-of-plane transverse"]
    assert kinds == sorted(expected * 2)
    # Forced pitch libration ~ e for small e (theta ~ e sin nu from the linear pitch equation).
    assert result.libration_amplitude["theta_1"] == pytest.approx(0.05, rel=0.05)
    assert result.libration_amplitude["phi_1"] == 0.0


DUMBBELL_FILE = Path(__file__).resolve().parents[1] / "examples" / "floquet" / "dumbbell_elliptic.toml"


def _floquet_json(capsys, path: Path) -> dict:
    from tethercontrol.cli import main

    assert main(["floquet", str(path), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_cli_floquet_on_a_circular_orbit_reports_the_equilibrium(tmp_path, capsys):
    """No eccentricity: the periodic solution is the equilibrium (the dumbbell along the local
    vertical, at rest) and every multiplier lies on the unit circle (pitch exp(+-i sqrt(3) 2 pi), roll
    exactly 1 twice: its 2 Omega frequency)."""
    path = tmp_path / "circular.toml"
    path.write_text(
        DUMBBELL_FILE.read_text().replace("semi_major_axis = 8.0e6", "radius = 8.0e6").replace("eccentricity = 0.1", "")
    )
    payload = _floquet_json(capsys, path)
    assert payload["periodic_state"] == pytest.approx(dict.fromkeys(payload["periodic_state"], 0.0), abs=1e-12)
    assert payload["libration_amplitude"] == pytest.approx({"theta_1": 0.0, "phi_1": 0.0}, abs=1e-12)
    assert payload["stable"] is True
    assert [entry["modulus"] for entry in payload["multipliers"]] == pytest.approx([1.0] * 4, abs=1e-9)


def test_cli_floquet_says_before_the_work_that_a_large_system_takes_minutes(tmp_path, capsys, monkeypatch):
    """A 21-body chain (200 states): a note on stderr before the continuation starts (stopped here)."""
    from tests.test_bad_input import _chain_file
    from tethercontrol import cli

    path = tmp_path / "chain.toml"
    _chain_file(path, 21)

    def stop(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("tethercontrol.analysis.floquet.floquet", stop)
    with pytest.raises(KeyboardInterrupt):
        cli.main(["floquet", str(path), "--no-progress"])
    assert capsys.readouterr().err.startswith("note: 200 states: every corrector step integrates the 200 x 200")


def test_cli_floquet_prints_the_json_of_a_dumbbell(capsys):
    """examples/floquet/dumbbell_elliptic.toml: a rigid dumbbell (modes all 0) on e = 0.1."""
    payload = _floquet_json(capsys, DUMBBELL_FILE)
    assert payload["period"] == pytest.approx(2.0 * math.pi / math.sqrt(tc.system.orbit.MU_EARTH / 8.0e6**3), rel=1e-12)
    assert len(payload["multipliers"]) == 4
    for entry in payload["multipliers"]:
        assert set(entry) == {"real", "imag", "modulus", "kind"}
        assert entry["modulus"] == pytest.approx(math.hypot(entry["real"], entry["imag"]), rel=1e-12)
    kinds = sorted(entry["kind"] for entry in payload["multipliers"])
    assert kinds == ["in-plane libration"] * 2 + ["out-of-plane libration"] * 2
    assert payload["max_modulus"] == max(entry["modulus"] for entry in payload["multipliers"])
    assert payload["stable"] is (payload["max_modulus"] <= 1.0 + 1e-9)
    assert set(payload["libration_amplitude"]) == {"theta_1", "phi_1"}
    assert 0.09 < payload["libration_amplitude"]["theta_1"] < 0.12
    assert set(payload["periodic_state"]) == {"theta_1", "phi_1", "theta_1_dot", "phi_1_dot"}


def test_in_plane_states_are_the_mirror_invariant_coordinates():
    model = tc.Model(flexible(0.0))
    names = [model.state_names[k] for k in in_plane_states(model)]
    assert names == ["theta_1", "xi_1_1", "eta_1_1", "theta_1_dot", "xi_1_1_dot", "eta_1_1_dot"]


def test_flow_map_converts_between_si_and_scaled_states():
    model = tc.Model(dumbbell(0.1))
    flow = FlowMap(model, np.zeros(model.n_u), 0.0)
    x = np.array([0.1, 0.2, 1e-4, -2e-4])
    np.testing.assert_allclose(flow.to_si(flow.to_scaled(x)), x, rtol=1e-15)
    assert flow.to_scaled(x)[2] == pytest.approx(1e-4 / model.system.orbit.mean_motion)


# ---------------------------------------------------------------- periodic LQR

BASELINES = json.loads((Path(__file__).parent / "closed_loop" / "baselines.json").read_text())
RELATIVE = 1e-4  # the closed-loop baselines' tolerance (tests/closed_loop/test_closed_loop.py)
# The integration error of the deviations at the end of an orbit (the tolerances of tethercontrol.cases.elliptic),
# below which they are compared absolutely. Dumbbell (rtol 1e-12): the third orbit's deviation moves
# by 5.4e-12 from rtol 1e-12 to 1e-13, stated with 3x. TECS (rtol 1e-10): not measured (a slow
# scenario), 1e-9 as before, under a tenth of its smallest deviation (6e-6).
DEVIATION_NOISE = {"dumbbell_periodic_lqr": 1.5e-11, "tecs_periodic_lqr": 1e-9}


@pytest.fixture(scope="module")
def dumbbell_scenario():
    return PERIODIC_SCENARIOS["dumbbell_periodic_lqr"]()


def _check_periodic_lqr(scenario):
    """The closed loop's multipliers lie inside the unit circle, and the nonlinear loop converges to
    the periodic solution: its deviation at the end of each orbit is the linear sampled-data loop's,
    Phi_cl^k dx_0, to 10 % (the offsets are <= 0.05 rad, so the neglected terms are a few per cent:
    2.1 % on the dumbbell's third orbit; deviations within 10 times the integration error are not
    compared)."""
    design = scenario.design
    orbit = design.orbit
    # The hold intervals' transitions compose to the orbit's monodromy.
    open_loop = design.open_loop_monodromy
    assert np.abs(open_loop - orbit.monodromy).max() < 1e-8 * np.abs(orbit.monodromy).max()
    closed = np.abs(design.multipliers)
    assert closed.max() < 1.0
    deviation = deviations(scenario)
    assert deviation[-1] < 1e-3 * deviation[0]
    offset = scenario.result.state[0] - orbit.state
    for k, found in enumerate(deviation):
        predicted = state_deviation(orbit.model, np.linalg.matrix_power(design.closed_loop_monodromy, k) @ offset, 0.0)
        print(f"{scenario.name}: orbit {k}: deviation {found:.4e}, linear closed loop {predicted:.4e}")
        if found > 10 * DEVIATION_NOISE[scenario.name]:
            assert found == pytest.approx(predicted, rel=0.1), k
    return closed


def _check_baseline(scenario):
    expected = BASELINES[scenario.name]
    figures = periodic_key_figures(scenario)
    assert set(figures) == set(expected)
    for name, value in expected.items():
        floor = DEVIATION_NOISE[scenario.name] if name.startswith("deviation") else 1e-6
        assert abs(figures[name] - value) <= max(RELATIVE * abs(value), floor), (name, figures[name], value)


def test_periodic_lqr_stabilises_every_multiplier_and_the_nonlinear_loop_converges(dumbbell_scenario):
    closed = _check_periodic_lqr(dumbbell_scenario)
    # Every orbit's deviation, the third (3.3e-10) too, was compared with the linear loop's.
    assert deviations(dumbbell_scenario).min() > 10 * DEVIATION_NOISE[dumbbell_scenario.name]
    open_loop = tc.floquet(dumbbell_scenario.design.orbit).max_modulus
    assert open_loop > 1.0 + 1e-9 > closed.max()  # the out-of-plane instability is removed
    analysis = dumbbell_scenario.design.closed_loop_floquet()
    assert sorted(m.kind for m in analysis.multipliers) == ["in-plane libration"] * 2 + ["out-of-plane libration"] * 2
    np.testing.assert_allclose(np.sort(np.abs(analysis.values)), np.sort(closed), rtol=1e-9)


def test_periodic_lqr_dumbbell_matches_its_baseline(dumbbell_scenario):
    _check_baseline(dumbbell_scenario)


def test_periodic_controller_holds_and_indexes_the_gain_by_time(dumbbell_scenario):
    """The contract: absolute values of the named inputs, u_0 - K_k (x - x_p(t_k)) with the gain of
    the hold interval (periodic in t), clipped to the design's bounds."""
    design = dumbbell_scenario.design
    controller = PeriodicLQRController(design)
    assert controller.input_names == ("thrust_2_y", "thrust_2_z")
    assert controller.sample_time == pytest.approx(design.orbit.period / 60)
    k = 7
    t = k * design.sample_time + design.orbit.period  # one period later: the same gain
    x = design.references[k] + 1e-3
    np.testing.assert_allclose(controller.compute(t, x), -design.gains[k] @ (x - design.references[k]), rtol=1e-12)
    clipped = PeriodicLQRController(dataclasses.replace(design, low=np.full(2, -1e-9), high=np.full(2, 1e-9)))
    assert np.abs(clipped.compute(t, x)).max() == pytest.approx(1e-9)


def test_periodic_lqr_refuses_limits_it_cannot_hold_and_unknown_names(dumbbell_scenario):
    orbit = dumbbell_scenario.design.orbit
    with pytest.raises(ValueError, match="limits.tension_window"):
        tc.controllers.periodic_lqr(orbit, ["thrust_2_y"], limits=tc.controllers.Limits(tension_window=(1.0, 2.0)))
    with pytest.raises(KeyError, match="thrust_9_y"):
        tc.controllers.periodic_lqr(orbit, ["thrust_9_y"])
    with pytest.raises(ValueError, match="samples"):
        tc.controllers.periodic_lqr(orbit, ["thrust_2_y"], samples=1)
    with pytest.raises(ValueError, match="weights: unknown name 'theta_9'"):
        tc.controllers.periodic_lqr(orbit, ["thrust_2_y"], weights={"theta_9": 1.0})


# ---------------------------------------------------------------- TECS (slow)


def tecs_on(eccentricity: float) -> tc.TetheredSystem:
    base = tc.presets.tecs(initial=None)
    return dataclasses.replace(base, orbit=with_eccentricity(base.orbit, eccentricity))


@pytest.mark.slow
def test_tecs_periodic_solution_at_e_005_is_stable_with_reciprocal_multipliers():
    """The flexible TECS (15 coordinates, modes up to 720 Omega) at e = 0.05: every multiplier on
    the unit circle (Hamiltonian, and stable), in reciprocal pairs to 1e-8, one pair per mode with
    the kinds of the circular orbit's modes; in-plane libration amplitudes within 10 % of e, the
    linear forced response of a chain with libration frequencies near sqrt(3) Omega."""
    result = tc.floquet(tc.Model(tecs_on(0.05)))
    assert result.orbit.residual < 1e-10
    values = result.values
    assert max(np.min(np.abs(value * values - 1.0)) for value in values) < 1e-8
    assert result.stable
    circular = tc.modal_analysis(tc.linearize(tc.Model(tecs_on(0.0))))
    assert sorted(m.kind for m in result.multipliers) == sorted([mode.kind for mode in circular] * 2)
    for j in (1, 2, 3):
        assert result.libration_amplitude[f"theta_{j}"] == pytest.approx(0.05, rel=0.1)
        assert result.libration_amplitude[f"phi_{j}"] == 0.0


@pytest.mark.slow
def test_periodic_lqr_tecs_at_e_005_stabilises_converges_and_matches_its_baseline():
    scenario = PERIODIC_SCENARIOS["tecs_periodic_lqr"]()
    _check_periodic_lqr(scenario)
    print(scenario.design.closed_loop_floquet())
    assert scenario.result.tension_min.min() > 0.0
    _check_baseline(scenario)


@pytest.mark.slow
def test_branch_past_the_fold_returns_to_the_free_libration_with_the_orbit_period():
    """Continued past its fold, the dumbbell's branch comes back to e = 0, where it ends on the
    circular orbit's free pitch libration whose period is exactly one orbit: amplitude theta_m with
    4 K(sin^2 theta_m) / sqrt(3) = 2 pi (K the complete elliptic integral; 74.2166 deg)."""
    import scipy.special

    branch = tc.periodic_branch(dumbbell(0.0), monodromy=False, max_points=1000)
    assert "returns to the circular orbit" in branch.end
    last = branch.points[-1]
    assert last.eccentricity < 1e-3
    flow = branch.family.flow(last.eccentricity)
    states = flow.states(flow.to_scaled(last.state), np.linspace(0.0, 2.0 * math.pi, 2001)[1:])
    amplitude = np.abs(states[:, 0]).max()
    exact = scipy.optimize.brentq(
        lambda th: 4.0 * scipy.special.ellipk(np.sin(th) ** 2) / math.sqrt(3.0) - 2.0 * math.pi, 0.5, 1.5
    )
    print(
        f"returning branch ends at e = {last.eccentricity:.1e}, amplitude {math.degrees(amplitude):.4f} deg, closed form {math.degrees(exact):.4f}"
    )
    # Near e = 0 the amplitude falls by 0.75 rad per unit e along this branch (its last points), and
    # the last point is below e = 1e-3; 2000 samples resolve the maximum to 1e-6 relative.
    assert amplitude == pytest.approx(exact, abs=1e-3)
