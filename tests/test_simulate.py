"""Nonlinear simulation: conservation, dissipation, independent deployment and elliptic-orbit
derivations, linear vs nonlinear, slack detection and failure reporting."""

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

import tethercontrol as tc
from tethercontrol.sim import simulator
from tethercontrol.sim.metrics import key_figures
from tethercontrol.system.profiles import PaperEq32

from .systems import DUMBBELL as GOOD
from .systems import REELED

ORBIT_RADIUS = 6.9e6


@pytest.fixture(scope="module")
def tecs_run(tecs_model):
    fig3 = tc.presets.tecs().initial
    return tc.simulate(tecs_model, 17000.0, fig3, progress=False, rtol=1e-9, atol=1e-9, t_eval=np.linspace(0, 17000, 3401))


def test_hamiltonian_is_conserved_over_three_orbits(tecs_run, tecs_model, tecs_equilibrium):
    """Fig. 3 initial conditions, fixed lengths, undamped: |H(t) - H(0)| < 1e-6 (H(0) - H_eq)."""
    h = tecs_run.hamiltonian
    h_eq = float(tecs_model.hamiltonian(tecs_equilibrium.state[: tecs_model.n_q], np.zeros(tecs_model.n_q), 0.0))
    assert tecs_run.status == "completed"
    assert np.abs(h - h[0]).max() < 1e-6 * (h[0] - h_eq)


def _one_exponential(dissipated_once, dissipated_twice, duration):
    """E and sigma of E (1 - exp(-2 sigma t)) through its values at t = duration and 2 duration."""
    remaining = dissipated_twice / dissipated_once - 1.0  # exp(-2 sigma duration)
    return dissipated_once / (1.0 - remaining), -math.log(remaining) / (2.0 * duration)


def test_damping_removes_the_longitudinal_oscillation_at_its_linear_rate():
    """1.2 % structural damping from Fig. 3's initial state: H never increases, and the energy taken
    out is that of a free longitudinal oscillation decaying as exp(-2 sigma t), with sigma the
    linear model's slowest longitudinal decay rate (tether 1's 21.8 Omega mode, Table 4)."""
    model = tc.Model(tc.presets.tecs(0.012))
    run = tc.simulate(model, 6000.0, progress=False, rtol=1e-9, atol=1e-9, t_eval=np.linspace(0, 6000, 1201))
    h = run.hamiltonian
    still = tc.Model(tc.presets.tecs(0.012, initial=None))
    eq = tc.equilibrium(still)
    perturbation = h[0] - float(model.hamiltonian(eq.state[: model.n_q], np.zeros(model.n_q), 0.0))
    # Integration noise is ~1e-8 of the perturbation energy (see the undamped test); damping removes
    # a finite fraction, so every step must go down or stay within that noise.
    assert np.diff(h).max() < 1e-7 * perturbation
    lin = tc.linearize(still, eq)
    sigma = min(-m.eigenvalue.real for m in tc.modal_analysis(lin).of_kind("longitudinal")) * lin.orbital_rate
    dissipated = {t: h[0] - h[np.searchsorted(run.t, t)] for t in (1500.0, 3000.0, 6000.0)}
    energy, fitted = _one_exponential(dissipated[1500.0], dissipated[3000.0], 1500.0)
    fraction, predicted = dissipated[6000.0] / energy, 1.0 - math.exp(-2.0 * sigma * 6000.0)
    print(
        f"sigma fitted {fitted:.4e} 1/s, linear {sigma:.4e}; by 6000 s {fraction:.4f} of {energy:.2f} J, predicted {predicted:.4f}"
    )
    # Measured: sigma 2.1 % below the linear rate and the fraction (0.980) 1.1 % above 0.970: the
    # forced, libration-driven stretch oscillation dissipates too, slowly, on top of the free one.
    # Asserted with ~2.5x: 5 % and 3 %. (The stretch offset of Fig. 3's state from the equilibrium
    # holds 88 J, more than these 73 J: the rest is its quasi-static, second-order response to the
    # libration, which does not decay.)
    assert fitted == pytest.approx(sigma, rel=0.05)
    assert fraction == pytest.approx(predicted, rel=0.03)


def test_linear_and_nonlinear_responses_agree_to_first_order(tecs_model, tecs_equilibrium):
    """For a perturbation eps, |x_nl - x_lin| = O(eps^2): halving eps divides the error by ~4, i.e. the
    error relative to the response (itself O(eps)) by ~2."""
    lin = tc.linearize(tecs_model, tecs_equilibrium, damped=False)
    period = 2 * math.pi / lin.orbital_rate
    times = np.linspace(0.0, period, 201)
    direction = np.zeros(2 * tecs_model.n_q)
    for name, value in {"theta_1": 1.0, "phi_2": 0.6, "theta_3": -0.8, "xi_1_1": 20.0, "eta_3_1": 5.0}.items():
        direction[tecs_model.coordinates.index(name)] = value
    errors = []
    for eps in (1e-3, 5e-4):
        dx0 = eps * direction
        run = tc.simulate(tecs_model, period, initial=lin.state + dx0, t_eval=times, progress=False, rtol=1e-11, atol=1e-11)
        linear = np.array([scipy.linalg.expm(lin.A * t) @ dx0 for t in times])
        deviation = run.state - lin.state
        errors.append(np.abs(deviation - linear).max(axis=0) / np.abs(linear).max(axis=0).clip(1e-300))
        worst_angle = np.abs(deviation[:, [0, 5, 10]] - linear[:, [0, 5, 10]]).max() / eps
        assert worst_angle < 5e-2  # first order: relative error ~ eps * O(1)
    ratio = np.max(errors[0][:15]) / np.max(errors[1][:15])
    assert 1.8 < ratio < 2.2


def test_deployment_libration_follows_angular_momentum_balance():
    """Rigid, light tether paid out by a held body: d/dt[m2 l^2 (Omega + theta')] = -3 Omega^2 m2 l^2 s c."""
    profile = PaperEq32(final_length=6.0e3, duration=3000.0)
    tether = tc.Tether(1.0e3, 0.0, 1.0e9, tc.Modes(0, 0, 0), "prescribed", profile, "lower")
    system = tc.TetheredSystem((tc.Body(math.inf), tc.Body(500.0)), (tether,), tc.Orbit(radius=ORBIT_RADIUS))
    model = tc.Model(system)
    omega = system.orbit.mean_motion
    times = np.linspace(0.0, 4000.0, 401)
    run = tc.simulate(model, 4000.0, initial={"theta_1": 0.1, "phi_1": 0.0}, t_eval=times, progress=False, rtol=1e-10, atol=1e-12)

    def rhs(t, y):
        length, rate, _ = profile.evaluate(t, 1.0e3)
        theta, theta_dot = y
        return [theta_dot, -2.0 * rate[0] / length[0] * (omega + theta_dot) - 3.0 * omega**2 * math.sin(theta) * math.cos(theta)]

    reference = scipy.integrate.solve_ivp(rhs, (0, 4000.0), [0.1, 0.0], t_eval=times, rtol=1e-11, atol=1e-13, method="DOP853")
    np.testing.assert_allclose(run["theta_1"], reference.y[0], atol=1e-6)
    assert np.abs(run["phi_1"]).max() < 1e-12


def test_elliptic_orbit_dumbbell_follows_independent_pitch_equation():
    """Rigid massless dumbbell on an elliptic orbit: d^2(nu + theta)/dt^2 = -3 (mu/R^3) sin(theta) cos(theta)."""
    orbit = tc.Orbit(semi_major_axis=7.5e6, eccentricity=0.1, true_anomaly=0.3)
    system = tc.chain([1.0e3, 200.0], [5.0e3], 0.0, 1.0e9, orbit, tc.Modes(0, 0, 0))
    model = tc.Model(system)
    n, e, mu = orbit.mean_motion, orbit.eccentricity, orbit.mu
    duration = 2.0 * 2 * math.pi / n
    times = np.linspace(0.0, duration, 301)
    run = tc.simulate(model, duration, initial={"theta_1": 0.2}, t_eval=times, progress=False, rtol=1e-10, atol=1e-12)

    e0 = 2 * math.atan(math.sqrt((1 - e) / (1 + e)) * math.tan(orbit.true_anomaly / 2))
    m0 = e0 - e * math.sin(e0)

    def anomaly(t):
        mean = m0 + n * t
        ecc = mean
        for _ in range(50):
            ecc -= (ecc - e * math.sin(ecc) - mean) / (1 - e * math.cos(ecc))
        nu = 2 * math.atan2(math.sqrt(1 + e) * math.sin(ecc / 2), math.sqrt(1 - e) * math.cos(ecc / 2))
        radius = orbit.a * (1 - e * math.cos(ecc))
        return nu, radius

    def rhs(t, y):
        # y = [psi, psi'] with psi = nu + theta the inertial pitch angle.
        nu, radius = anomaly(t)
        theta = y[0] - nu
        return [y[1], -3.0 * mu / radius**3 * math.sin(theta) * math.cos(theta)]

    nu0, r0 = anomaly(0.0)
    nu_rate0 = math.sqrt(mu * orbit.a * (1 - e * e)) / r0**2
    reference = scipy.integrate.solve_ivp(
        rhs, (0, duration), [nu0 + 0.2, nu_rate0], t_eval=times, rtol=1e-12, atol=1e-12, method="DOP853"
    )
    theta_ref = reference.y[0] - np.array([anomaly(t)[0] for t in times])
    theta_ref = (theta_ref + math.pi) % (2 * math.pi) - math.pi
    np.testing.assert_allclose(run["theta_1"], theta_ref, atol=1e-6)
    assert run.hamiltonian is None  # no Jacobi integral on an elliptic orbit


def test_slack_tether_is_reported_not_integrated(tecs_model):
    """Tether 2 starts stretched 20 m (static 6.5 m): it rebounds through zero tension."""
    with pytest.warns(RuntimeWarning, match="tether 2 went slack"):
        run = tc.simulate(tecs_model, 2000.0, initial={"xi_2_1": 20.0}, progress=False)
    assert run.status == "slack"
    t_slack, message = run.events[0]
    assert "tether 2" in message
    assert 0.0 < t_slack < 2000.0 and run.t[-1] == pytest.approx(t_slack)
    assert run.tension_min[-1, 1] == pytest.approx(0.0, abs=1e-3)
    assert np.all(run.tension_min[:-1, 1] > 0.0)
    with pytest.raises(tc.SlackTetherError) as info:
        tc.simulate(tecs_model, 2000.0, initial={"xi_2_1": 20.0}, progress=False, on_slack="raise")
    assert info.value.result.t[-1] == pytest.approx(t_slack, rel=1e-6)


@pytest.mark.parametrize("long_call_from", [10**9, 1])
def test_integrator_calls_double_in_length_and_follow_one_call(tecs_model, monkeypatch, long_call_from):
    """401 outputs at chunk = 10: six calls that double in length (boundaries at outputs 0, 10, 30,
    70, 150, 310), or, where the system has at least ``ONE_LONG_CALL_FROM`` IDAS unknowns (lowered
    here), two (10 outputs, then the rest). Either trajectory is the single call's (chunk = 401)
    within the integration tolerance: relative to each one's largest value, theta_1 2.3e-10, phi_2
    2.4e-9, xi_3_1 1.2e-8 for the six calls (bound 4e-8: two step sequences at rtol 1e-8 differ by
    a few rtol globally; coordinates near atol, such as eta_2_1, are left out)."""
    monkeypatch.setattr(simulator, "ONE_LONG_CALL_FROM", long_call_from)
    times = np.linspace(0.0, 4000.0, 401)
    runs = [tc.simulate(tecs_model, 4000.0, tc.presets.tecs().initial, t_eval=times, progress=False, chunk=c) for c in (10, 401)]
    assert [r.stats["integrator_calls"] for r in runs] == [6 if long_call_from > 1 else 2, 1]
    for name in ("theta_1", "phi_2", "xi_3_1"):
        difference = np.abs(runs[0][name] - runs[1][name]).max() / np.abs(runs[1][name]).max()
        assert difference < 4e-8, (name, difference)


def test_integrator_failure_raises_with_partial_result(tecs_model):
    times = np.concatenate([np.linspace(0.0, 1.0, 11), [5000.0]])
    with pytest.raises(tc.SimulationError, match="integrator failed") as info:
        tc.simulate(tecs_model, 5000.0, tc.presets.tecs().initial, t_eval=times, progress=False, chunk=1, max_steps=200)
    partial = info.value.result
    assert partial.status == "failed"
    assert partial.t[-1] == pytest.approx(1.0)


def test_result_exports(tecs_run, tmp_path):
    frame = tecs_run.to_dataframe()
    for column in ("t", "theta_1", "xi_3_1", "length_2", "stretch_1", "tension_3", "hamiltonian"):
        assert column in frame.columns
    tecs_run.to_csv(tmp_path / "run.csv")
    data = np.genfromtxt(tmp_path / "run.csv", delimiter=",", names=True)
    np.testing.assert_allclose(data["theta_1"], tecs_run["theta_1"], rtol=1e-11)


def test_tabulated_profile_replays_eq32(tmp_path):
    """Eq. (32) sampled at 41 points and replayed as a C2 spline from a CSV file: the deployment
    dynamics agree with the analytic law (spline error ~1e-4 m in l, ~1e-7 m/s^2 in l'')."""
    from tethercontrol.system.profiles import TabulatedProfile

    analytic = PaperEq32(final_length=6.0e3, duration=3000.0)
    times = np.linspace(0.0, 3000.0, 41)
    lengths, _, _ = analytic.evaluate(times, 1.0e3)
    TabulatedProfile(tuple(times), tuple(lengths)).to_csv(tmp_path / "profile.csv")
    text = f"""
[orbit]
radius = {ORBIT_RADIUS}
[[bodies]]
mass = inf
[[bodies]]
mass = 500.0
[[tethers]]
length = 1.0e3
density = 0.0
axial_stiffness = 1.0e9
modes = {{ longitudinal = 0, in_plane = 0, out_of_plane = 0 }}
length_control = "prescribed"
profile = {{ kind = "table", file = "profile.csv" }}
"""
    (tmp_path / "deploy.toml").write_text(text)
    tabulated = tc.load_system(tmp_path / "deploy.toml")
    assert isinstance(tabulated.tethers[0].profile, TabulatedProfile)
    exact = dataclasses.replace(tabulated, tethers=(dataclasses.replace(tabulated.tethers[0], profile=analytic),))
    out = np.linspace(0.0, 4000.0, 201)
    runs = [
        tc.simulate(s, 4000.0, {"theta_1": 0.1}, t_eval=out, progress=False, rtol=1e-10, atol=1e-12) for s in (tabulated, exact)
    ]
    np.testing.assert_allclose(runs[0].lengths, runs[1].lengths, atol=1e-2)
    np.testing.assert_allclose(runs[0]["theta_1"], runs[1]["theta_1"], atol=1e-5)
    assert runs[0].lengths[-1, 0] == pytest.approx(6.0e3, abs=1e-6)  # holds the last length


def test_tabulated_rates_reproduce_a_piecewise_quadratic_exactly(tmp_path):
    """With a rate column the table is the C1 cubic Hermite interpolant through lengths and rates,
    which is a piecewise quadratic itself where the data come from one: l, l' and the jumping l''
    are reproduced to round-off between and at the knots (the C2 spline cannot follow the jumps)."""
    from tethercontrol.system.profiles import TabulatedProfile

    times, accel = np.array([0.0, 100.0, 250.0, 400.0]), np.array([2e-3, -1e-3, -0.5e-3])
    lengths, rates = [1.0e3], [0.0]
    for k, a in enumerate(accel):
        tau = times[k + 1] - times[k]
        lengths.append(lengths[-1] + rates[-1] * tau + 0.5 * a * tau**2)
        rates.append(rates[-1] + a * tau)
    TabulatedProfile(tuple(times), tuple(lengths), rates=tuple(rates)).to_csv(tmp_path / "p.csv")
    profile = TabulatedProfile.from_csv(tmp_path / "p.csv")
    assert profile.rates is not None and profile.breakpoints(1.0e3) == tuple(times[1:])
    t = ca.SX.sym("t")
    expression = profile.expression(t, 1.0e3)
    law = ca.Function("law", [t], [expression, ca.jacobian(expression, t), ca.hessian(expression, t)[0]])
    for k, a in enumerate(accel):
        for tau in np.linspace(0.0, times[k + 1] - times[k], 7)[:-1]:
            length, rate, second = (float(v) for v in law(times[k] + tau))
            assert length == pytest.approx(lengths[k] + rates[k] * tau + 0.5 * a * tau**2, abs=1e-9)
            assert rate == pytest.approx(rates[k] + a * tau, abs=1e-12)
            assert second == pytest.approx(a, abs=1e-12)


def test_bad_profile_table_names_the_field(tmp_path):
    (tmp_path / "p.csv").write_text("t,length\n0,1000\n10,900\n5,800\n20,700\n")
    text = GOOD_PRESCRIBED.replace("PROFILE", 'profile = { kind = "table", file = "p.csv" }')
    (tmp_path / "s.toml").write_text(text)
    with pytest.raises(tc.ConfigError, match=r"tethers\[1\]\.profile\.file: times must increase strictly"):
        tc.load_system(tmp_path / "s.toml")


GOOD_PRESCRIBED = GOOD + 'length_control = "prescribed"\nPROFILE\n'


def test_the_result_carries_the_nominal_inputs_its_control_energy_is_measured_from():
    """Every input no controller sets is held at the run's nominal value: the equilibrium's reel
    tension, or the value given; a run held there spends no control energy (exactly 0)."""
    model = tc.Model(tc.loads_system(GOOD + REELED))
    eq = tc.equilibrium(model)
    held = tc.simulate(model, 60.0, progress=False)
    np.testing.assert_array_equal(held.nominal_inputs, eq.inputs)
    assert held.to_dict()["nominal_inputs"]["tension_1"] == eq.inputs[0]
    given = {"tension_1": 1.1 * eq.inputs[0]}
    pushed = tc.simulate(model, 60.0, inputs=given, progress=False)
    assert pushed.nominal_inputs[0] == given["tension_1"]
    assert key_figures(pushed)["control_energy_tension"] == 0.0
