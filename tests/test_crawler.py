"""Crawlers and general reeling (Eq. 1): a body climbing a continuous tether."""

import math

import casadi as ca
import numpy as np
import pytest
import sympy as sp
from scipy.integrate import cumulative_simpson, solve_ivp

import tethercontrol as tc
from tethercontrol.system.profiles import ConstantSpeed, PaperEq32
from tethercontrol.system.variants import crawling

from .conftest import random_state

ORBIT = tc.Orbit(radius=6828.0e3)
BASE = """
name = "TECS with its elevator"
[orbit]
radius = 6828.0e3
[[bodies]]
mass = 1.0e4
[[bodies]]
mass = 3.0e5
[[bodies]]
mass = 5000.0
[[bodies]]
mass = 1.0e4
[[tethers]]
length = 10.5e3
density = 6.0e-3
axial_stiffness = 61575.2
"""
CRAWLER_FILE = (
    BASE
    + """[[tethers]]
length = 1.0e3
density = 6.0e-3
axial_stiffness = 61575.2
[[tethers]]
length = 9.0e3
density = 6.0e-3
axial_stiffness = 61575.2
[[crawlers]]
body = 3
profile = { kind = "paper-eq32", distance = 7000.0, duration = 5600.0, start = 100.0 }
[initial]
theta = [0.02, 0.01, 0.01]
"""
)
TWO_TETHERS_FILE = (
    BASE
    + """[[tethers]]
length = 1.0e3
density = 6.0e-3
axial_stiffness = 61575.2
length_control = "prescribed"
alpha = 0.0
profile = { kind = "paper-eq32", final_length = 8.0e3, duration = 5600.0, start = 100.0 }
[[tethers]]
length = 9.0e3
density = 6.0e-3
axial_stiffness = 61575.2
length_control = "prescribed"
alpha = 1.0
profile = { kind = "paper-eq32", final_length = 2.0e3, duration = 5600.0, start = 100.0 }
[initial]
theta = [0.02, 0.01, 0.01]
"""
)


def test_a_crawler_is_two_complementary_prescribed_tethers():
    """The [[crawlers]] entry and the same motion written by hand as two prescribed tethers (alpha 0
    below the crawler, 1 above, lengths l0 + s and l0' - s) simulate alike, to 1e-10."""
    crawler = tc.loads_system(CRAWLER_FILE)
    by_hand = tc.loads_system(TWO_TETHERS_FILE)
    assert [t.reel_alpha for t in crawler.tethers] == [1.0, 0.0, 1.0]
    times = np.linspace(0.0, 1500.0, 151)
    runs = [tc.simulate(s, 1500.0, t_eval=times, progress=False, rtol=1e-10, atol=1e-10) for s in (crawler, by_hand)]
    np.testing.assert_allclose(runs[0].q, runs[1].q, rtol=1e-10, atol=1e-10 * np.abs(runs[1].q).max())
    np.testing.assert_allclose(runs[0]["crawler_3"], runs[0].lengths[:, 1] - 1.0e3, rtol=1e-12, atol=1e-9)


def test_a_driven_crawler_moved_along_a_law_has_the_prescribed_equations():
    """The driven formulation (s a coordinate over the structure of free lengths, reduced by
    q = E q_r + e0) at s = s(t), s' and s'' of the law: every row but the crawler's equals the
    prescribed model's residual, at random states (1e-10 of its largest entry)."""
    base = tc.presets.tecs(initial=None)
    law = PaperEq32(final_length=7000.0, duration=5600.0, start=100.0)
    driven, prescribed = tc.Model(crawling(base, 3, driven=True)), tc.Model(crawling(base, 3, law))
    slot = driven.coordinate_names.index("crawler_3")
    rng = np.random.default_rng(4)
    for t in (50.0, 900.0, 3000.0, 5600.0):
        s, rate, acceleration = (float(v[0]) for v in law.evaluate(t, 0.0))
        q, qdot = random_state(prescribed, rng)
        qddot = rng.normal(size=prescribed.n_q) * 1e-4
        u = rng.normal(size=prescribed.n_u)
        rows = np.array(
            driven.residual(
                np.insert(q, slot, s),
                np.insert(qdot, slot, rate),
                np.insert(qddot, slot, acceleration),
                np.insert(u, 0, 0.0),
                t,
                0.2,
            )
        ).ravel()
        expected = np.array(prescribed.residual(q, qdot, qddot, u, t, 0.2)).ravel()
        np.testing.assert_allclose(np.delete(rows, slot), expected, rtol=0, atol=1e-10 * np.abs(expected).max())


def test_body_masses_follow_eq1_and_the_total_is_constant():
    """A deploying tether shared between its end bodies (alpha = 0.3) and a climbing crawler: along a
    run every body's mass is m0 - rho alpha dl_j + rho (alpha - 1) dl_{j-1} (Eq. 1), the crawler's
    constant, and bodies plus tethers constant to round-off."""
    shared = tc.Tether(5.0e3, 6.0e-3, 61575.2, tc.Modes(1, 1, 1), "prescribed", PaperEq32(6.0e3, 2000.0), alpha=0.3)
    system = tc.TetheredSystem(
        (tc.Body(1.0e4), tc.Body(3.0e5), tc.Body(5.0e3), tc.Body(1.0e4)),
        (shared, tc.Tether(1.0e3, 6.0e-3, 61575.2), tc.Tether(9.0e3, 6.0e-3, 61575.2)),
        ORBIT,
    )
    system = crawling(system, 3, PaperEq32(final_length=4.0e3, duration=2000.0))
    model = tc.Model(system)
    run = tc.simulate(model, 2000.0, t_eval=np.linspace(0.0, 2000.0, 41), progress=False)
    masses = np.array(model.masses.map(len(run.t))(run.q.T, run.t)).T
    change = run.lengths - np.array([t.length for t in system.tethers])
    rho = 6.0e-3
    expected = np.column_stack(
        [
            1.0e4 - rho * 0.3 * change[:, 0],
            3.0e5 + rho * (0.3 - 1.0) * change[:, 0] - rho * 0.0 * change[:, 1],
            5.0e3 + rho * (0.0 - 1.0) * change[:, 1] - rho * 1.0 * change[:, 2],
            1.0e4 + rho * (1.0 - 1.0) * change[:, 2],
        ]
    )
    np.testing.assert_allclose(masses, expected, rtol=1e-13)
    np.testing.assert_allclose(masses[:, 2], 5.0e3, rtol=1e-13)  # material passes through the crawler
    total = masses.sum(axis=1) + rho * run.lengths.sum(axis=1)
    np.testing.assert_allclose(total, total[0], rtol=1e-14)


def test_deployer_is_the_shorthand_of_alpha():
    for deployer, alpha in (("lower", 1.0), ("upper", 0.0)):
        spec = dict(
            length=2.0e3, density=6.0e-3, axial_stiffness=6.0e4, length_control="prescribed", profile=PaperEq32(3.0e3, 1000.0)
        )
        by_name = tc.Model(tc.TetheredSystem((tc.Body(1.0e4), tc.Body(500.0)), (tc.Tether(**spec, deployer=deployer),), ORBIT))
        by_alpha = tc.Model(tc.TetheredSystem((tc.Body(1.0e4), tc.Body(500.0)), (tc.Tether(**spec, alpha=alpha),), ORBIT))
        assert by_name.functions is by_alpha.functions  # one structure
        q, qdot = random_state(by_name, np.random.default_rng(1))
        np.testing.assert_array_equal(
            np.array(by_name.forces(q, qdot, by_name.zero_input(), 300.0, 0.0)),
            np.array(by_alpha.forces(q, qdot, by_alpha.zero_input(), 300.0, 0.0)),
        )


def test_a_body_that_would_run_out_of_tether_is_named():
    tether = tc.Tether(2.0e3, 6.0e-3, 6.0e4, tc.Modes(1, 0, 0), "prescribed", PaperEq32(5.0e4, 1000.0), alpha=0.0)
    with pytest.raises(tc.SystemDefinitionError, match=r"empties body 2 \(mass 100 kg\)"):
        tc.TetheredSystem((tc.Body(1.0e4), tc.Body(100.0)), (tether,), ORBIT)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (("body = 3", "body = 1"), r"crawlers\[1\].body: must be a body with a tether below and above it"),
        (
            ("length = 9.0e3\ndensity = 6.0e-3", "length = 9.0e3\ndensity = 5.0e-3"),
            r"tethers\[3\].density: must equal tethers\[2\].density",
        ),
        (("length = 1.0e3\n", 'length = 1.0e3\nlength_control = "tension"\n'), r"tethers\[2\].length_control: set by crawler 3"),
        (
            ('profile = { kind = "paper-eq32", distance = 7000.0, duration = 5600.0, start = 100.0 }', "driven = 1"),
            r"crawlers\[1\].driven: must be true or false",
        ),
        # The crawler rides between body 2 (1 km below) and body 4 (9 km above): the key the user wrote
        # and the open range it must stay in.
        *[
            (
                ("distance = 7000.0", f"distance = {d}"),
                rf"crawlers\[1\].profile.distance: must keep body 3 between its neighbours, in \(-1000, 9000\) m \(got {d:g}\)",
            )
            for d in (9500.0, 9000.0, -1000.0, -2000.0)
        ],
        (
            ("[initial]", "[[crawlers]]\nbody = 2\ndriven = true\n[initial]"),
            r"crawlers\[2\].body: body 2 shares a tether with the crawler on body 3",
        ),
    ],
)
def test_bad_crawler_entries_name_the_key(change, message):
    with pytest.raises(tc.ConfigError, match=message):
        tc.loads_system(CRAWLER_FILE.replace(*change))


def test_the_equilibrium_of_a_crawler_moved_by_a_law_names_the_crawler():
    with pytest.raises(tc.SystemDefinitionError, match=r"crawlers\[1\].profile: crawler 3 moves by a law of s\(t\)"):
        tc.equilibrium(tc.loads_system(CRAWLER_FILE))


def test_a_constant_speed_crawler_in_a_system_file_and_its_bad_ramp_named():
    law = 'profile = { kind = "constant-speed", distance = 7000.0, duration = 5600.0, ramp = RAMP }'
    text = CRAWLER_FILE.replace('profile = { kind = "paper-eq32", distance = 7000.0, duration = 5600.0, start = 100.0 }', law)
    system = tc.loads_system(text.replace("RAMP", "560.0"))
    assert system.tethers[1].profile == ConstantSpeed(8.0e3, 5600.0, 560.0)  # 1 km + s
    assert system.tethers[2].profile == ConstantSpeed(2.0e3, 5600.0, 560.0)  # 9 km - s
    for ramp in ("0.0", "3000.0"):  # the law's own key is named where the user wrote it
        with pytest.raises(tc.ConfigError, match=r"crawlers\[1\]\.profile\.ramp: must be in \(0, duration/2\]"):
            tc.loads_system(text.replace("RAMP", ramp))


class Climb(tc.ContinuousController):
    """Drive force tracking an Eq. (32) climb: F = F_hold + m (w^2 (s_ref - s) + 1.4 w (s_ref' - s'))."""

    input_names = ("drive_3",)

    def __init__(self, hold: float, law: PaperEq32, mass: float = 5.0e3, period: float = 600.0):
        self.hold, self.target, self.mass, self.rate = hold, law, mass, 2.0 * math.pi / period

    def parameters(self) -> np.ndarray:
        return np.array([self.hold, self.mass, self.rate])

    def structure(self) -> tuple:
        return ("climb", repr(self.target))

    def law(self, model, x, t, p):
        n, k = model.n_q, model.coordinates.index("crawler_3")
        reference = self.target.expression(t, 0.0)
        return ca.vertcat(p[0] + p[1] * (p[2] ** 2 * (reference - x[k]) + 1.4 * p[2] * (ca.jacobian(reference, t) - x[n + k])))


def test_the_hamiltonian_changes_by_the_work_of_the_drive_force():
    """A driven climb of 2 km: with no reels, thrust or damping, H(t) - H(0) = int F s' dt (Simpson on
    0.1 s samples) to 1e-8 of the work done (integrator at 1e-10)."""
    model = tc.Model(crawling(tc.presets.tecs(initial=None), 3, driven=True))
    hold = float(tc.equilibrium(model).inputs[model.input_names.index("drive_3")])
    times = np.linspace(0.0, 2500.0, 25001)
    controller = Climb(hold, PaperEq32(final_length=2.0e3, duration=2000.0))
    run = tc.simulate(
        model, 2500.0, controller=controller, t_eval=times, progress=False, rtol=1e-10, atol=1e-10, chunk=len(times)
    )
    assert run["crawler_3"][-1] == pytest.approx(2.0e3, rel=0.05)
    work = cumulative_simpson(run["drive_3"] * run["crawler_3_dot"], x=run.t, initial=0.0)
    np.testing.assert_allclose(run.hamiltonian - run.hamiltonian[0], work, rtol=0, atol=1e-8 * np.abs(work).max())
    np.testing.assert_allclose(run["drive_power_3"], run["drive_3"] * run["crawler_3_dot"])


class ClimbAndReel(Climb):
    """Climb, with reel 1 at its equilibrium tension + 20 N sin(2 pi t / 1500 s)."""

    input_names = ("drive_3", "tension_1")

    def __init__(self, hold: float, reel: float, law: PaperEq32):
        super().__init__(hold, law)
        self.reel = reel

    def parameters(self) -> np.ndarray:
        return np.append(super().parameters(), self.reel)

    def law(self, model, x, t, p):
        return ca.vertcat(super().law(model, x, t, p), p[3] + 20.0 * ca.sin(2.0 * math.pi * t / 1500.0))


def test_the_hamiltonian_changes_by_the_work_of_the_drive_force_and_the_reel():
    """The climb of 2 km with tether 1 on its reel (reeling 3.5 km in; Eq. (1) material flux at the
    lower platform): H(t) - H(0) = int q' . Q_u dt, Q_u the generalised forces of the inputs
    (f(q, q', u) - f(q, q', 0)), to 1e-8 of the work (measured 2.6e-9; integrator at 1e-10)."""
    model = tc.Model(crawling(tc.presets.tecs_reeled(initial=None), 3, driven=True))
    equilibrium = tc.equilibrium(model)
    hold, reel = (float(equilibrium.inputs[model.input_names.index(name)]) for name in ("drive_3", "tension_1"))
    times = np.linspace(0.0, 2500.0, 25001)
    controller = ClimbAndReel(hold, reel, PaperEq32(final_length=2.0e3, duration=2000.0))
    run = tc.simulate(
        model, 2500.0, controller=controller, t_eval=times, progress=False, rtol=1e-10, atol=1e-10, chunk=len(times)
    )
    assert abs(run["length_1"][-1] - run["length_1"][0]) > 1.0e3  # the reel moves
    inputs = np.zeros((len(times), model.n_u))
    for column, name in enumerate(run.input_names):
        inputs[:, model.input_names.index(name)] = run.inputs[:, column]
    forces = model.forces.map(len(times))
    args = (run.q.T, run.qdot.T)
    generalised = np.array(forces(*args, inputs.T, times, 0.0)) - np.array(forces(*args, np.zeros_like(inputs.T), times, 0.0))
    work = cumulative_simpson((run.qdot.T * generalised).sum(axis=0), x=run.t, initial=0.0)
    np.testing.assert_allclose(run.hamiltonian - run.hamiltonian[0], work, rtol=0, atol=1e-8 * np.abs(work).max())


def _point_mass_climb(masses, lengths, law, rate):
    """Independent derivation: three point masses in the orbital plane on two rigid massless links of
    lengths l_a(t) = L_a + s(t), l_b(t) = L_b - s(t), positions from the centre of mass, in the
    frame rotating at Omega; Lagrange's equations by sympy. Returns f(t, y) for y = (th_a, th_b, rates)."""
    t = sp.symbols("t")
    th = sp.symbols("th1:3")
    thd = sp.symbols("thd1:3")
    distance, duration = law.final_length, law.duration
    s = distance / duration * (t - duration / (2 * sp.pi) * sp.sin(2 * sp.pi * t / duration))
    links = [
        (lengths[0] + s) * sp.Matrix([sp.cos(th[0]), sp.sin(th[0])]),
        (lengths[1] - s) * sp.Matrix([sp.cos(th[1]), sp.sin(th[1])]),
    ]
    points = [sp.zeros(2, 1), links[0], links[0] + links[1]]
    centre = sum((m * p for m, p in zip(masses, points, strict=True)), sp.zeros(2, 1)) / sum(masses)
    kinetic = potential = 0
    for m, p in zip(masses, points, strict=True):
        r = p - centre
        v = r.diff(t) + sum((r.diff(a) * b for a, b in zip(th, thd, strict=True)), sp.zeros(2, 1))
        inertial = v + rate * sp.Matrix([-r[1], r[0]])
        kinetic += sp.Rational(1, 2) * m * (inertial.T * inertial)[0]
        potential += sp.Rational(1, 2) * m * rate**2 * ((r.T * r)[0] - 3 * r[0] ** 2)
    lagrangian = kinetic - potential
    momentum = sp.Matrix([lagrangian.diff(v) for v in thd])
    mass = momentum.jacobian(thd)
    forces = sp.Matrix([lagrangian.diff(a) for a in th]) - momentum.jacobian(th) * sp.Matrix(thd) - momentum.diff(t)
    mass_fn, force_fn = sp.lambdify([t, th, thd], mass, "numpy"), sp.lambdify([t, th, thd], forces, "numpy")

    def rhs(time, y):
        accel = np.linalg.solve(
            np.array(mass_fn(time, y[:2], y[2:]), float), np.array(force_fn(time, y[:2], y[2:]), float).ravel()
        )
        return np.concatenate([y[2:], accel])

    return rhs


def test_a_climbing_body_tilts_a_massless_rigid_chain_as_point_masses_predict():
    """Rigid massless tethers: the Coriolis tilt of the chain while the middle body climbs 3 km in
    3,000 s, against an independent Lagrangian of three point masses (sympy, scipy Radau at 1e-12):
    the librations agree to 1e-7 rad."""
    masses, lengths = (1.0e4, 5.0e3, 1.0e4), (1.0e3, 9.0e3)
    law = PaperEq32(final_length=3.0e3, duration=3.0e3)
    chain = tc.chain(list(masses), list(lengths), 0.0, 1.0e5, ORBIT, tc.Modes(0, 0, 0))
    system = crawling(chain, 2, law)
    times = np.linspace(0.0, 3000.0, 61)
    run = tc.simulate(system, 3000.0, t_eval=times, progress=False, rtol=1e-11, atol=1e-11)
    reference = solve_ivp(
        _point_mass_climb(masses, lengths, law, ORBIT.mean_motion),
        (0.0, 3000.0),
        np.zeros(4),
        "Radau",
        times,
        rtol=1e-12,
        atol=1e-14,
    )
    assert np.abs(run["theta_1"]).max() > 1e-3  # it does tilt
    np.testing.assert_allclose(run["theta_1"], reference.y[0], rtol=0, atol=1e-7)
    np.testing.assert_allclose(run["theta_2"], reference.y[1], rtol=0, atol=1e-7)


def _driven_climber_chain(modes, density, axial_stiffness):
    """Three bodies (1e4, 5e3, 1e4 kg) on tethers of 1 and 9 km, the middle one a driven crawler."""
    chain = tc.chain([1.0e4, 5.0e3, 1.0e4], [1.0e3, 9.0e3], density, axial_stiffness, ORBIT, modes)
    return crawling(chain, 2, driven=True)


def test_a_driven_crawler_on_rigid_links_carries_the_tensions_of_its_stiff_flexible_twin():
    """Stationkeeping: the crawler's drive F holds it against the gravity gradient, so the tension
    jumps by F across it. Massless rigid links carry (closed form, x from the centre of mass)
    T_1 = 3 Omega^2 (m_2 x_2 + m_3 x_3), T_2 = 3 Omega^2 m_3 x_3, F = T_2 - T_1 (to 1e-10, round-off),
    and a flexible twin (EA = 1e9 N, 1e-6 kg/m) the same to 1e-5: its stretch moves the bodies by
    T l / EA ~ 2e-7 of the lengths and its tethers weigh ~1e-6 of the crawler."""
    rigid = tc.equilibrium(_driven_climber_chain(tc.Modes(0, 0, 0), 0.0, 1.0e5))
    flexible = tc.equilibrium(_driven_climber_chain(tc.Modes(1, 0, 0), 1.0e-6, 1.0e9))
    masses, x = np.array([1.0e4, 5.0e3, 1.0e4]), np.array([0.0, 1.0e3, 1.0e4])
    x -= np.dot(masses, x) / masses.sum()
    pull = 3.0 * ORBIT.mean_motion**2
    expected = np.array([pull * np.dot(masses[1:], x[1:]), pull * masses[2] * x[2]])
    drive = rigid.inputs[0]  # drive_2, the only input besides thrusts
    np.testing.assert_allclose(rigid.tension, expected, rtol=1e-10)
    np.testing.assert_allclose(rigid.tension_upper, expected, rtol=1e-10)
    assert drive == pytest.approx(expected[1] - expected[0], rel=1e-10)
    np.testing.assert_allclose(flexible.tension, rigid.tension, rtol=1e-5)
    assert flexible.inputs[0] == pytest.approx(drive, rel=1e-5)


def test_a_driven_crawler_on_rigid_links_has_the_tensions_of_its_prescribed_twin():
    """Moving: the driven crawler at s, s', s'' of a law, with the drive that the law needs
    (``crawler_drive`` of the prescribed model), has the rigid tensions of the prescribed crawler,
    whose two tethers' constraint forces come from each length row separately (rigid_tension.py),
    at random librating states (1e-9 of the largest tension: round-off through two routes)."""
    law = PaperEq32(final_length=3.0e3, duration=3.0e3)
    chain = tc.chain([1.0e4, 5.0e3, 1.0e4], [1.0e3, 9.0e3], 0.0, 1.0e5, ORBIT, tc.Modes(0, 0, 0))
    driven, prescribed = tc.Model(crawling(chain, 2, driven=True)), tc.Model(crawling(chain, 2, law))
    slot = driven.coordinate_names.index("crawler_2")
    rng = np.random.default_rng(7)
    for t in (300.0, 1500.0, 2700.0):
        s, rate, acceleration = (float(v[0]) for v in law.evaluate(t, 0.0))
        q, qdot = random_state(prescribed, rng)
        u = prescribed.zero_input()
        qddot = prescribed.acceleration(q, qdot, u, t)
        drive = float(prescribed.crawler_drive(q, qdot, qddot, u, t, 0.0))
        expected = np.array(prescribed.tether_tension(q, qdot, qddot, u, t, 0.0))
        tension = driven.tether_tension(
            np.insert(q, slot, s),
            np.insert(qdot, slot, rate),
            np.insert(qddot, slot, acceleration),
            np.insert(u, 0, drive),
            t,
            0.0,
        )
        assert expected.min() > 0.0
        np.testing.assert_allclose(np.array(tension), expected, rtol=0, atol=1e-9 * np.abs(expected).max())
