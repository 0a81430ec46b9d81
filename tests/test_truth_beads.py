"""The bead truth model (tethercontrol.truth, docs/truth-model.md) against independent routes:
closed forms (the rigid dumbbell's sqrt(3) and 2, the octupole correction of exact gravity, the
longitudinal frequency of a rod between two masses, free Kepler orbits of a slack chain),
conservation laws in the inertial frame, and the assumed-mode model (equilibrium, frequencies,
stationkeeping). Tolerances are set from the measured agreement (docs/truth-model.md) with the
margin stated at each."""

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest
import scipy.optimize

import tethercontrol as tc
from tethercontrol.errors import InputError
from tethercontrol.truth import bead_chain, simulate_beads
from tethercontrol.truth.dynamics import ChainSymbols, chain_functions
from tethercontrol.truth.equilibrium import bead_equilibrium
from tethercontrol.truth.frames import centre_of_mass, chord_coordinates, orbit_state
from tethercontrol.truth.initial import initial_state
from tethercontrol.truth.integration import integrate
from tethercontrol.truth.modes import bead_modes

ORBIT = tc.Orbit(radius=7000e3)
PERIOD = 2.0 * math.pi / ORBIT.mean_motion


def soft_dumbbell() -> tc.TetheredSystem:
    """1000 kg and 500 kg on 2 km of 1 g/m tether, EA 1 kN: static stretch 4.7 m, highest axial mode of
    4 beads about 5 rad/s, so an orbit takes ~1e5 Adams steps (a second or two)."""
    return tc.chain([1000.0, 500.0], [2000.0], 1e-3, 1e3, ORBIT)


@pytest.fixture(scope="module")
def stationkeeping():
    """One orbit of the soft dumbbell from theta_1 = 0.1 rad, bead model (4 beads) and design model."""
    system = soft_dumbbell()
    times = np.linspace(0.0, PERIOD, 501)
    beads = simulate_beads(system, PERIOD, beads=4, initial={"theta_1": 0.1}, t_eval=times)
    design = tc.simulate(system, PERIOD, initial={"theta_1": 0.1}, t_eval=times, progress=False)
    return beads, design


def relative_drift(values: np.ndarray) -> float:
    return float(np.max(np.abs(values - values[0])) / np.abs(values[0]))


def momentum(result) -> np.ndarray:
    return np.stack([result[f"angular_momentum_{axis}"] for axis in "xyz"], axis=1)


# ---------------------------------------------------------------- discretisation and force law


def test_chain_masses_and_segments():
    system = tc.presets.tecs(initial=None)
    chain = bead_chain(system, 5)
    assert chain.n_nodes == 4 + 3 * 5 and chain.n_segments == 3 * 6
    assert math.isclose(chain.masses.sum(), system.total_mass, rel_tol=1e-14)
    for j, tether in enumerate(system.tethers):
        segments = chain.tether_segments(j)
        assert math.isclose(chain.rest_lengths[segments].sum(), tether.length, rel_tol=1e-14)
    # A body carries half a segment of each tether it ends.
    half = [0.5 * t.density * t.length / 6 for t in system.tethers]
    assert math.isclose(chain.masses[chain.body_nodes[1]], system.bodies[1].mass + half[0] + half[1], rel_tol=1e-14)


def test_segment_force_law_term_by_term():
    """Two nodes far from the Earth's pull (mu -> tiny): the force along the segment is
    EA (e + c e') when stretched and pulling, zero when slack or when the damper would push."""
    sym = ChainSymbols(2)
    force = ca.Function("f", [sym.x, sym.p], [sym.acceleration()[:, 1] * sym.masses[1]])
    ea, rest, c = 100.0, 10.0, 0.5

    def upper_force(length, rate):
        x = [0, 0, 0, length, 0, 0, 0, 0, 0, rate, 0, 0]
        p = [1e-30, c, 0.0, 1e9, 0.0, 0.0, 2.0, 3.0, ea, rest]
        return np.array(force(x, p)).ravel()

    strain, strain_rate = 0.1, 0.02 / rest
    assert np.allclose(upper_force(11.0, 0.02), [-ea * (strain + c * strain_rate), 0, 0], rtol=1e-14)
    assert np.allclose(upper_force(9.0, 0.0), 0.0)  # slack: no push
    assert np.allclose(upper_force(10.1, -5.0), 0.0)  # stretched, but the damper would push


def test_gravity_and_frame_terms():
    """A lone node (its segment slack) in a frame turning at w: a = -mu r/|r|^3 - 2 w x v - w x (w x r)."""
    sym = ChainSymbols(2)
    acceleration = ca.Function("a", [sym.x, sym.p], [sym.acceleration()[:, 0]])
    r, v, w, mu = np.array([7e6, 1e3, -2e3]), np.array([1.0, 7e3, 3.0]), 1.1e-3, 3.986e14
    x = [*r, *(r + 1.0), *v, *v]  # the segment of 100 m is slack at 1.7 m
    p = [mu, 0.0, w, 0.0, 0.0, 0.0, 5.0, 5.0, 1e3, 100.0]
    axis = np.array([0.0, 0.0, w])
    expected = -mu * r / np.linalg.norm(r) ** 3 - 2 * np.cross(axis, v) - np.cross(axis, np.cross(axis, r))
    assert np.allclose(np.array(acceleration(x, p)).ravel(), expected, rtol=1e-14, atol=0.0)


def test_forces_are_minus_the_energy_gradient_and_damping_dissipates():
    """m a = -dE/dr (undamped, inertial) for a random taut and partly slack state; with damping the
    power of all forces is -c sum EA L0 e'^2 over the taut segments (the Rayleigh function, docs/model.md)."""
    chain = bead_chain(soft_dumbbell(), 3)
    functions = chain_functions(chain.n_nodes)
    rng = np.random.default_rng(3)
    rest = chain.rest_lengths[0]
    heights = np.concatenate([[0.0], np.cumsum(rest * (1.0 + rng.uniform(-0.02, 0.03, chain.n_segments)))])
    r = np.column_stack([7e6 + heights, rng.uniform(-5, 5, chain.n_nodes), rng.uniform(-5, 5, chain.n_nodes)])
    v = rng.uniform(-0.1, 0.1, (chain.n_nodes, 3)) + [0.0, 7.5e3, 0.0]
    x = np.concatenate([r.ravel(), v.ravel()])
    sym = ca.SX.sym("x", x.size)
    undamped = chain.parameters(0.0)
    gradient = np.array(ca.Function("g", [sym], [ca.gradient(functions["energy"](sym, undamped), sym)])(x)).ravel()
    acceleration = np.array(functions["ode"](0.0, x, [], undamped, [])[0]).ravel()[3 * chain.n_nodes :]
    force = np.repeat(chain.masses, 3) * acceleration
    assert np.allclose(force, -gradient[: 3 * chain.n_nodes], rtol=1e-9, atol=1e-9 * np.abs(force).max())
    c = 2.0
    damped = np.array(functions["ode"](0.0, x, [], chain.parameters(c), [])[0]).ravel()[3 * chain.n_nodes :]
    power = np.sum(np.repeat(chain.masses, 3) * (damped - acceleration) * v.ravel())
    d, d_dot = np.diff(r, axis=0), np.diff(v, axis=0)
    length = np.linalg.norm(d, axis=1)
    strain_rate = np.sum(d * d_dot, axis=1) / (length * rest)
    pull = chain.stiffness * (length / rest - 1 + c * strain_rate)
    taut = (length > rest) & (pull > 0)
    rayleigh = np.sum((chain.stiffness * rest * strain_rate**2)[taut])
    assert taut.any() and not taut.all()
    assert math.isclose(power, -c * rayleigh, rel_tol=1e-9)


# ---------------------------------------------------------------- initial state and librations


def test_initial_state_round_trip():
    """The mapped design state: the chain's centre of mass on the orbit with its Keplerian velocity,
    and the chords' angles, rates and stretches those of the design coordinates."""
    system = tc.presets.tecs(initial=None)
    model = tc.Model(system)
    q = tc.equilibrium(model).state[: model.n_q].copy()
    qdot = np.zeros(model.n_q)
    for name, value in {"theta_1": 0.05, "phi_2": -0.02, "theta_3": 0.01}.items():
        q[model.coordinate_names.index(name)] = value
    for name, value in {"theta_1": 1e-4, "phi_3": -2e-4, "xi_2_1": 0.01}.items():
        qdot[model.coordinate_names.index(name)] = value
    chain = bead_chain(system, 6)
    x = initial_state(model, chain, q, qdot)
    n = chain.n_nodes
    r, v = x[: 3 * n].reshape(1, n, 3), x[3 * n :].reshape(1, n, 3)
    position, velocity = orbit_state(system.orbit)
    centre, centre_rate = centre_of_mass(chain.masses, r, v)
    assert np.allclose(centre, position, rtol=0, atol=1e-8) and np.allclose(centre_rate, velocity, rtol=0, atol=1e-11)
    theta, phi, theta_dot, phi_dot, chord = chord_coordinates(chain.masses, chain.body_nodes, r, v)
    index = [[model.coordinate_names.index(f"{kind}_{j}") for j in (1, 2, 3)] for kind in ("theta", "phi")]
    assert np.allclose(theta[0], q[index[0]], atol=1e-12) and np.allclose(phi[0], q[index[1]], atol=1e-12)
    assert np.allclose(theta_dot[0], qdot[index[0]], atol=1e-14) and np.allclose(phi_dot[0], qdot[index[1]], atol=1e-14)
    stretch = np.array(model.stretches(q)).ravel()
    assert np.allclose(chord[0] - [t.length for t in system.tethers], stretch, atol=1e-8)


def test_elliptic_orbit_state_is_keplerian():
    """On an elliptic orbit the chain's centre of mass starts with the vis-viva energy -mu/(2a) and
    the angular momentum sqrt(mu a (1 - e^2)) per unit mass, at the radius a (1 - e^2)/(1 + e cos nu)
    (closed forms; round-off); a relative equilibrium is refused there, naming orbit.eccentricity."""
    orbit = tc.Orbit(semi_major_axis=7200e3, eccentricity=0.1, true_anomaly=0.7)
    system = tc.chain([1000.0, 500.0], [2000.0], 1e-3, 1e3, orbit)
    model = tc.Model(system)
    chain = bead_chain(system, 3)
    q = tc.equilibrium(tc.Model(tc.chain([1000.0, 500.0], [2000.0], 1e-3, 1e3, tc.Orbit(radius=7200e3)))).state[: model.n_q]
    x = initial_state(model, chain, q, np.zeros(model.n_q))
    n = chain.n_nodes
    centre, rate = centre_of_mass(chain.masses, x[: 3 * n].reshape(n, 3), x[3 * n :].reshape(n, 3))
    a, e, mu = orbit.a, orbit.eccentricity, orbit.mu
    assert np.linalg.norm(centre) == pytest.approx(a * (1 - e * e) / (1 + e * math.cos(0.7)), rel=1e-14)
    assert 0.5 * rate @ rate - mu / np.linalg.norm(centre) == pytest.approx(-mu / (2 * a), rel=1e-12)
    assert np.linalg.norm(np.cross(centre, rate)) == pytest.approx(math.sqrt(mu * a * (1 - e * e)), rel=1e-13)
    with pytest.raises(InputError, match=r"orbit\.eccentricity"):
        bead_equilibrium(system, 3)


# ---------------------------------------------------------------- conservation and closed forms


def test_slack_chain_nodes_fly_kepler_orbits():
    """A chain whose segments are slack is free particles: after its own Kepler period (closed form,
    from a = 1 / (2/r - v^2/mu)) each node is back where it started, to 5 cm of the 44,000 km flown
    (measured up to 1.1 cm, along-track: CVODES's phase error at rtol 1e-12)."""
    system = tc.chain([1000.0, 500.0], [1.0e6], 1e-3, 1e3, ORBIT)  # 500 km segments: nodes 300 m apart stay slack
    chain = bead_chain(system, 1)
    position, velocity = orbit_state(ORBIT)
    r = position + np.outer([0.0, 300.0, 600.0], [1.0, 0.0, 0.0])
    x0 = np.concatenate([r.ravel(), np.tile(velocity, 3)])
    for k in range(3):
        a = 1.0 / (2.0 / np.linalg.norm(r[k]) - velocity @ velocity / ORBIT.mu)
        period = 2.0 * math.pi * math.sqrt(a**3 / ORBIT.mu)
        run = integrate(chain, x0, np.array([0.0, period]), chain.parameters(0.0))
        assert run.status == "completed"
        assert np.linalg.norm(run.states[-1][3 * k : 3 * k + 3] - r[k]) < 0.05


def test_energy_and_momentum_conserved_through_slack(stationkeeping):
    """Undamped (velocity Verlet, the default): inertial energy and angular momentum drift < 1e-8
    relative per orbit (the issue's bound), taut (measured 5.6e-14, 2.8e-14; CVODES Adams at rtol
    1e-12: 4e-12, 2e-12) and with every segment slack and retightening (a 0.5 m/s inward stretch
    rate; measured 2.0e-11, 2.2e-14; Adams 1.3e-10, 6e-11)."""
    beads, _ = stationkeeping
    assert relative_drift(beads["energy"]) < 1e-10 and not beads.snap_loads
    assert np.max(np.linalg.norm(momentum(beads) - momentum(beads)[0], axis=1)) / np.linalg.norm(momentum(beads)[0]) < 1e-10
    initial = {"theta_1": 0.1, "xi_1_1_dot": -0.5}
    slack = simulate_beads(
        soft_dumbbell(), PERIOD, beads=4, initial=initial, t_eval=np.linspace(0, PERIOD, 501), refine_snaps=False
    )
    assert slack.snap_loads and any("went slack" in text for _, text in slack.events)
    static = tc.equilibrium(soft_dumbbell()).tension[0]
    assert max(snap["peak_tension"] for snap in slack.snap_loads) > 2.0 * static  # a snap, not a creep
    assert relative_drift(slack["energy"]) < 1e-8
    h = momentum(slack)
    assert np.max(np.linalg.norm(h - h[0], axis=1)) / np.linalg.norm(h[0]) < 1e-8


def test_snap_peak_located_between_output_times():
    """The first snap of the slack run (outputs 11 s apart): its peak, refined between the output
    times, is the one a run with outputs 0.1 s apart samples, to 1e-4 (measured 3.8e-5; sampled every
    11 s it was 4.4 % low). With CVODES Adams at rtol 1e-12, whose trajectory does not depend on the
    output times (Verlet's fixed steps are cut to fit them, which moves this peak by 0.2 %)."""
    initial = {"theta_1": 0.1, "xi_1_1_dot": -0.5}
    adams = {"method": "adams"}
    coarse = simulate_beads(soft_dumbbell(), 300.0, beads=4, initial=initial, t_eval=np.linspace(0, 300.0, 28), **adams)
    fine = simulate_beads(
        soft_dumbbell(), 300.0, beads=4, initial=initial, t_eval=np.linspace(0, 300.0, 3001), refine_snaps=False, **adams
    )
    first = [snap for snap in coarse.snap_loads if snap["segment"] == 1][0]
    reference = [snap for snap in fine.snap_loads if snap["segment"] == 1 and snap["taut_at"] < first["peak_at"]][-1]
    assert first["peak_tension"] == pytest.approx(reference["peak_tension"], rel=1e-4)
    assert first["peak_at"] == pytest.approx(reference["peak_at"], abs=0.5)


def test_stationkeeping_librations_agree_with_the_design_model(stationkeeping):
    """One orbit from theta_1 = 0.1 rad: the chords' angles agree with tc.simulate's to 1e-3 rad
    (measured 1.0e-4 rad, the octupole gravity term and the tether's flexibility) and the stretch to
    1 % of the static stretch (measured 1.1e-3 m of 4.66 m)."""
    beads, design = stationkeeping
    assert isinstance(beads, tc.SimulationResult) and beads.status == "completed"
    assert np.max(np.abs(beads["theta_1"] - design["theta_1"])) < 1e-3
    assert np.max(np.abs(beads["phi_1"] - design["phi_1"])) < 1e-9
    assert np.max(np.abs(beads["stretch_1"] - design["stretch_1"])) < 0.01 * design["stretch_1"][0]
    assert set(beads.columns()) >= {"t", "theta_1", "phi_1", "theta_1_dot", "stretch_1", "tension_1", "energy"}


def test_damping_matches_the_design_model():
    """zeta = 0.05, tether stretched 2 m over its static stretch: the bead model with the design
    model's c = 2 zeta / omega_L1 follows the design model's stretch to 3 mm over 1000 s with either
    method (measured 0.58 mm, while the damping itself moves the stretch by 1.69 m). With Adams its
    inertial energy never rises by more than 0.01 J between outputs (measured 2.6e-4 J, integration
    noise) while it dissipates the ~1 J of the perturbation (measured 1.10 J); BDF (the default when
    damped) has an orbital-energy error of ~5e-12 of E, 0.2 J here, too coarse for that balance."""
    system = tc.chain([1000.0, 500.0], [2000.0], 1e-3, 1e3, ORBIT, structural_damping_ratio=0.05)
    initial = {"xi_1_1": tc.equilibrium(system).stretch[0] + 2.0}
    times = np.linspace(0.0, 1000.0, 501)
    design = tc.simulate(system, 1000.0, initial=initial, t_eval=times, progress=False)
    for method in ("bdf", "adams"):
        beads = simulate_beads(system, 1000.0, beads=4, initial=initial, t_eval=times, method=method)
        assert np.max(np.abs(beads["stretch_1"] - design["stretch_1"])) < 3e-3, method
    energy = beads["energy"]
    assert np.max(np.diff(energy)) < 1e-2 and energy[0] - energy[-1] > 0.8


# ---------------------------------------------------------------- equilibrium and frequencies


def test_equilibrium_agrees_with_the_design_model():
    """Relative equilibrium of TECS: chord stretches within 0.2 % of the design model's (measured
    0.13-0.15 %, its uniform strain against the beads' varying one), frame rate within 1e-6 of the
    mean motion (measured 2.1e-7: O((l/R)^2))."""
    system = tc.presets.tecs(initial=None)
    eq = bead_equilibrium(system, 6)
    design = tc.equilibrium(system)
    assert np.allclose(eq.stretch, design.stretch, rtol=2e-3)
    assert abs(eq.rate / system.orbit.mean_motion - 1.0) < 1e-6
    assert np.all(eq.tension > 0.0)


def libration_ratios(system, beads):
    table, orbit = bead_modes(bead_equilibrium(system, beads))
    assert len(orbit) >= 3  # the centre of mass's three degrees of freedom, set apart
    return [m.frequency_ratio for m in table.of_kind("in-plane libration")], [
        m.frequency_ratio for m in table.of_kind("out-of-plane libration")
    ]


def test_light_stiff_dumbbell_librates_at_sqrt3_and_2():
    """Equal masses (no octupole term), 1 km, 0.1 g/m, EA 1e7 N: sqrt(3) and 2 times the frame
    rate to 2e-7 (measured -1.1e-7 and +2.6e-9: the elastic coupling, (Omega/omega_L)^2 ~ 6e-8, and
    (l/R)^2 ~ 2e-8)."""
    system = tc.chain([1000.0, 1000.0], [1000.0], 1e-4, 1e7, ORBIT)
    in_plane, out_of_plane = libration_ratios(system, 2)
    assert abs(in_plane[0] / math.sqrt(3.0) - 1.0) < 2e-7
    assert abs(out_of_plane[0] / 2.0 - 1.0) < 2e-7


def test_unequal_dumbbell_shows_the_octupole_term():
    """Exact gravity adds the third-order term U3 = mu J P3(cos gamma) / R^4 (J = sum m s^3 about the
    centre of mass along the chord) that the design model's Eq. (12) drops: in-plane
    d(omega)/omega = -J / (R I), out of plane -(3/4) J / (R I) (docs/truth-model.md); 1000 kg and
    100 kg on 5 km give -5.86e-4 and -4.40e-4, met to 2 % of the offset (measured 0.4 %: (l/R)^2)."""
    masses, length = np.array([1000.0, 100.0]), 5000.0
    system = tc.chain(list(masses), [length], 1e-5, 1e8, ORBIT)
    s = np.array([0.0, length]) - masses @ [0.0, length] / masses.sum()
    offset = (masses @ s**3) / (ORBIT.a * (masses @ s**2))
    in_plane, out_of_plane = libration_ratios(system, 1)
    assert in_plane[0] / math.sqrt(3.0) - 1.0 == pytest.approx(-offset, rel=0.02)
    assert out_of_plane[0] / 2.0 - 1.0 == pytest.approx(-0.75 * offset, rel=0.02)


def test_tecs_librations_agree_with_the_design_model():
    """TECS (6 beads per tether): the four chain librations within 1e-4 of the assumed-mode ones
    (measured 2.6e-5 to 6.1e-5), the two of the elevator pair at 8.4 Omega within 1e-3 (measured
    6.6e-4; the design model with 3 modes per direction moves them by 1e-6, so this is not its
    truncation: it is first order in l / R, exact gravity's octupole term, as the next test shows), and the
    two lowest longitudinal modes within 1e-4 (measured 4.5e-6 and 1.6e-5: light tethers, where the
    Ritz mode X_1 = s is nearly exact)."""
    system = tc.presets.tecs(initial=None)
    design = tc.modal_analysis(tc.linearize(system))
    table, orbit = bead_modes(bead_equilibrium(system, 6))
    assert len(orbit) >= 3
    for kind, bounds in (
        ("in-plane libration", (1e-4, 1e-4, 1e-3)),
        ("out-of-plane libration", (1e-4, 1e-4, 1e-3)),
        ("longitudinal", (1e-4, 1e-4)),
    ):
        beads = np.array([m.frequency_ratio for m in table.of_kind(kind)][: len(bounds)])
        reference = np.array([m.frequency_ratio for m in design.of_kind(kind)][: len(bounds)])
        error = np.abs(beads / reference - 1.0)
        assert np.all(error < bounds), (kind, error)


def test_tecs_upper_pair_offset_is_first_order_in_l_over_r():
    """The 8.4 Omega pair's difference from the design model, d(R) = A l/R + B, is the exact
    gravity's first-order (octupole) term: fitted at R and 4 R (TECS's orbit radius scaled), it
    predicts 16 R to 10 % (measured 1 %), and A dominates (measured A = -6.44e-4, B = -2.1e-5; B,
    independent of R, is the discretisation and elasticity: below 20 |B| fails)."""
    base = tc.presets.tecs(initial=None)
    offsets = []
    for scale in (1.0, 4.0, 16.0):
        system = dataclasses.replace(base, orbit=tc.Orbit(radius=base.orbit.a * scale))
        design = tc.modal_analysis(tc.linearize(system)).of_kind("in-plane libration")[2].frequency_ratio
        beads = bead_modes(bead_equilibrium(system, 6))[0].of_kind("in-plane libration")[2].frequency_ratio
        offsets.append(beads / design - 1.0)
    a = (offsets[0] - offsets[1]) / (1.0 - 1.0 / 4.0)
    b = offsets[0] - a
    assert abs(a) > 20 * abs(b)
    assert a / 16 + b == pytest.approx(offsets[2], rel=0.1)


def rod_frequency(m1: float, m2: float, rho: float, length: float, ea: float) -> float:
    """The lowest longitudinal frequency [rad/s] of a uniform rod between two point masses (closed
    form): with a = m_i / (rho l) and z = k l, (a1 + a2) z cos z + (1 - a1 a2 z^2) sin z = 0,
    omega = z sqrt(EA / rho) / l."""
    a1, a2 = m1 / (rho * length), m2 / (rho * length)
    z = scipy.optimize.brentq(lambda z: (a1 + a2) * z * np.cos(z) + (1 - a1 * a2 * z * z) * np.sin(z), 1e-3, np.pi)
    return z * math.sqrt(ea / rho) / length


def test_longitudinal_frequency_converges_at_second_order():
    """A heavy tether (its mass equal to each end mass): the lowest longitudinal frequency
    approaches the rod's closed form as (K + 1)^-2 (observed order 1.98-2.00 over K = 2..8, the
    lumped mass's second order), from below (the lumped mass errs low), while the assumed-mode
    model's one longitudinal mode (Rayleigh-Ritz with X_1 = s) is 0.21 % above it: the two models
    bracket the closed form."""
    m, rho, length, ea = 100.0, 0.05, 2000.0, 1e4
    system = tc.chain([m, m], [length], rho, ea, ORBIT)
    exact = rod_frequency(m, m, rho, length, ea)
    errors = []
    for beads in (2, 4, 8):
        table, _ = bead_modes(bead_equilibrium(system, beads))
        errors.append(table.of_kind("longitudinal")[0].frequency / exact - 1.0)
    orders = [math.log(errors[k] / errors[k + 1]) / math.log((2 * b + 1) / (b + 1)) for k, b in enumerate((2, 4))]
    assert all(1.9 < order < 2.1 for order in orders), orders
    assert all(error < 0 for error in errors) and abs(errors[-1]) < 2e-3
    design = tc.modal_analysis(tc.linearize(system)).of_kind("longitudinal")[0].frequency
    assert 0.0 < design / exact - 1.0 < 3e-3


def test_tecs_longitudinal_converges_to_the_assumed_mode_frequency():
    """TECS's lowest longitudinal mode at K = 4, 6, 10: f(K) = L - C / (K + 1)^2 fitted to K = 4 and
    10 predicts K = 6 to 1e-9 (measured 2.7e-11: second order on TECS too), and the limit L is
    within 2e-5 of the assumed-mode value (measured -6.2e-6: the Ritz mode X_1 = s errs high, by the
    tethers' small mass)."""
    system = tc.presets.tecs(initial=None)
    design = tc.modal_analysis(tc.linearize(system)).of_kind("longitudinal")[0].frequency_ratio
    f = {k: bead_modes(bead_equilibrium(system, k))[0].of_kind("longitudinal")[0].frequency_ratio for k in (4, 6, 10)}
    c = (f[10] - f[4]) / (1 / 25 - 1 / 121)
    limit = f[4] + c / 25
    assert abs((limit - c / 49) / f[6] - 1.0) < 1e-9
    assert abs(limit / design - 1.0) < 2e-5


# ---------------------------------------------------------------- bad input


def test_bad_input_names_the_argument():
    system = soft_dumbbell()
    for beads in (0, -3, 2.5, [3, 3]):
        with pytest.raises(InputError) as error:
            simulate_beads(system, 100.0, beads=beads)
        assert error.value.field in ("beads", "beads[1]", "beads[2]")
    with pytest.raises(InputError, match=r"beads: .*use beads <= \d+"):
        simulate_beads(tc.presets.tecs(initial=None), 1e5, beads=400)
    with pytest.raises(InputError, match="duration"):
        simulate_beads(system, -1.0, beads=2)
    with pytest.raises(InputError, match="method"):
        simulate_beads(system, 10.0, beads=2, method="rk4")
    reeled = dataclasses.replace(tc.presets.tecs_reeled(initial=None), structural_damping_ratio=0.012)
    with pytest.raises(InputError, match="^method"):  # damped: Verlet does not take it
        simulate_beads(reeled, 10.0, beads=2, method="verlet")
    with pytest.raises(InputError, match=r"tethers\[2\]\.profile"):  # a length law: no relative equilibrium
        tc.truth.bead_equilibrium(tc.presets.tecs_deployment(initial=None), 2)
    massless = tc.chain([1000.0, 500.0], [2000.0], 0.0, 1e3, ORBIT, modes=tc.Modes(0, 0, 0))
    with pytest.raises(InputError, match=r"tethers\[1\]\.density"):
        simulate_beads(massless, 10.0, beads=2)
