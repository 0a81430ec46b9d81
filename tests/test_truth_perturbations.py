"""Perturbations in the bead truth model (docs/truth-model.md, Perturbations): J2 against the textbook
nodal regression and the conservation laws it keeps, drag against the analytic moment balance of a
trailing dumbbell and against the work it does, each force term against its closed form, and the
system file's keys. Tolerances are set from the measured agreement, the margin stated at each."""

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol import cli
from tethercontrol.system.perturbations import EARTH_J2
from tethercontrol.truth import simulate_beads
from tethercontrol.truth.dynamics import ChainSymbols

ORBIT = tc.Orbit(radius=7000e3)


def dumbbell(orbit: tc.Orbit = ORBIT, **perturbations) -> tc.TetheredSystem:
    """1000 kg and 500 kg on 2 km of 1 g/m tether, EA 1 kN (the soft dumbbell of test_truth_beads)."""
    system = tc.chain([1000.0, 500.0], [2000.0], 1e-3, 1e3, orbit)
    return dataclasses.replace(system, perturbations=tc.Perturbations(**perturbations))


def centre_of_mass(result) -> tuple[np.ndarray, np.ndarray]:
    m = result.chain.masses
    return (np.einsum("n,tnk->tk", m, result.positions) / m.sum(), np.einsum("n,tnk->tk", m, result.velocities) / m.sum())


def angular_momentum(result) -> np.ndarray:
    return np.einsum("n,tnk->tk", result.chain.masses, np.cross(result.positions, result.velocities))


# ---------------------------------------------------------------- J2


@pytest.fixture(scope="module")
def j2_run():
    """Three orbits of the dumbbell at 50 deg inclination under J2 (2 beads), with CVODES Adams at
    rtol 1e-12: the conservation checks below ask more than Verlet's bounded energy error (2.4e-10 of
    E here, from its fixed step on the orbit) would show."""
    orbit = tc.Orbit(radius=7000e3, inclination=math.radians(50.0), argument_of_latitude=0.3)
    period = 2.0 * math.pi / orbit.mean_motion
    system = dumbbell(orbit, j2=EARTH_J2)
    times = np.linspace(0.0, 3.0 * period, 301)
    return orbit, simulate_beads(system, 3.0 * period, beads=2, t_eval=times, method="adams")


def test_j2_regresses_the_node_at_the_textbook_rate(j2_run):
    """dOmega/dt = -3/2 n J2 (R/a)^2 cos i (circular orbit), measured over three whole orbits from the
    ascending node line of the centre of mass's osculating plane: 0.20 % apart, which is the
    first-order theory's own O(J2) (the osculating and mean semi-major axes differ by that much);
    asserted to 0.5 % (the issue asks 1 %)."""
    orbit, result = j2_run
    pole = np.array(orbit.pole)
    position, velocity = centre_of_mass(result)
    node = np.cross(pole, np.cross(position, velocity))
    e1 = node[0] / np.linalg.norm(node[0])
    e2 = np.cross(pole, e1)
    ascending = np.unwrap(np.arctan2(node @ e2, node @ e1))
    measured = ascending[-1] / result.t[-1]
    textbook = -1.5 * orbit.mean_motion * EARTH_J2 * (orbit.surface / orbit.a) ** 2 * math.cos(orbit.inclination)
    assert measured == pytest.approx(textbook, rel=5e-3)


def test_j2_keeps_the_energy_and_the_polar_angular_momentum(j2_run):
    """J2 is a potential that does not turn about the pole: the energy with the J2 potential and the
    angular momentum along the pole are conserved (measured 3e-14 and 1e-14 relative over three
    orbits; asserted 1e-12, the integrator's rtol), while the momentum's tilt, which J2 torques,
    moves (the node turns by 2.8e-3 rad)."""
    orbit, result = j2_run
    energy = result["energy"]
    assert np.max(np.abs(energy - energy[0])) < 1e-12 * abs(energy[0])
    h = angular_momentum(result)
    along = h @ np.array(orbit.pole)
    assert np.max(np.abs(along - along[0])) < 1e-12 * abs(along[0])
    assert np.linalg.norm(h[-1] - h[0]) > 1e-3 * np.linalg.norm(h[0])


def test_j2_term_is_the_textbook_acceleration():
    """A lone node (its segment slack) at a point off the equator: a = -mu r/r^3 - 3/2 mu J2 R^2/r^4
    [(1 - 5 z^2/r^2) x/r, (1 - 5 z^2/r^2) y/r, (3 - 5 z^2/r^2) z/r] in axes with z along the pole."""
    sym = ChainSymbols(2, air_points=2)
    acceleration = ca.Function("a", [sym.x, sym.p], [sym.acceleration()[:, 0]])
    mu, radius, j2 = 3.986e14, 6378e3, EARTH_J2
    r, pole = np.array([5e6, 2e6, 4e6]), np.array([0.0, 0.0, 1.0])
    x = [*r, *(r + 1.0), *np.zeros(6)]  # the segment of 100 m is slack at 1.7 m
    no_air = [0.0, 1.0, 2.0, -1000.0, -1000.0]  # w_a, two radii, two ln densities: rho = 0
    p = [mu, 0.0, 0.0, 0.0, 0.0, 0.0, 5.0, 5.0, 1e3, 100.0, mu * j2 * radius**2, *pole, *no_air, 0.0, 0.0, 0.0]
    d = np.linalg.norm(r)
    ratio = (r[2] / d) ** 2
    expected = -mu * r / d**3 - 1.5 * mu * j2 * radius**2 / d**4 * np.array(
        [(1 - 5 * ratio) * r[0] / d, (1 - 5 * ratio) * r[1] / d, (3 - 5 * ratio) * r[2] / d]
    )
    assert np.allclose(np.array(acceleration(x, p)).ravel(), expected, rtol=1e-14, atol=0.0)


# ---------------------------------------------------------------- drag


def test_drag_terms_are_their_closed_forms():
    """Body drag -beta rho |v_r| v_r with the air turning at w_a k x r, and a segment's cross-flow drag
    -beta_t rho(mid) |v_n|^2 L on its normal, half to each end; along the wind a segment feels none."""
    sym = ChainSymbols(2, air_points=2)
    force = ca.Function("f", [sym.x, sym.p], [sym.drag_force()])
    rho_0, r_0, height, w_a, beta, beta_t = 1e-11, 6.8e6, 6e4, 7.29e-5, 3.0, 0.01
    pole = np.array([0.0, 0.6, 0.8])

    def parameters(node_drag, segment_drag):
        table = [r_0, r_0 + height, math.log(rho_0), math.log(rho_0) - 1.0]  # the exponential as two points
        head = [3.986e14, 0.0, 0.0, 0.0, 0.0, 0.0, 5.0, 5.0, 1e3, 100.0, 0.0, *pole, w_a]
        return [*head, *table, *node_drag, segment_drag]

    def density(r):
        return rho_0 * math.exp(-(np.linalg.norm(r) - r_0) / height)

    lower, upper = np.array([7e6, 0.0, 0.0]), np.array([7e6 + 60.0, 80.0, 0.0])
    v_lower, v_upper = np.array([1.0, 7.5e3, 2.0]), np.array([-3.0, 7.6e3, 5.0])
    x = [*lower, *upper, *v_lower, *v_upper]
    relative = v_lower - w_a * np.cross(pole, lower)
    body = np.array(force(x, parameters([beta, 0.0], 0.0)))
    assert np.allclose(body[:, 0], -beta * density(lower) * np.linalg.norm(relative) * relative, rtol=1e-13, atol=0.0)
    assert np.all(body[:, 1] == 0.0)
    middle, d = 0.5 * (lower + upper), upper - lower
    wind = 0.5 * (v_lower + v_upper) - w_a * np.cross(pole, middle)
    unit = d / np.linalg.norm(d)
    normal = wind - (wind @ unit) * unit
    expected = -0.5 * beta_t * density(middle) * np.linalg.norm(normal) * normal * np.linalg.norm(d)
    tether = np.array(force(x, parameters([0.0, 0.0], beta_t)))
    assert np.allclose(tether, np.stack([expected, expected], axis=1), rtol=1e-13, atol=0.0)
    # Along the wind at its lower end, only the air's shear across the half segment is normal to it:
    # w_a 50 m = 3.6e-3 m/s against 4.5e3 m/s above, so (8e-7)^2 = 6e-13 of the force (measured 5.4e-13).
    along = [*lower, *(lower + 100.0 * relative / np.linalg.norm(relative)), *v_lower, *v_lower]
    direct = np.array(force(along, parameters([0.0, 0.0], beta_t)))
    assert np.max(np.abs(direct)) < 2e-12 * np.max(np.abs(expected))


def trailing_system() -> tc.TetheredSystem:
    """The dumbbell with 10 m^2 of drag on the lower body (C_D 2.2) in still air of 2.2e-10 kg/m^3 at
    the orbit's altitude (scale height 60 km): a trailing angle of 0.020 rad."""
    air = tc.Atmosphere(density=2.2e-10, altitude=ORBIT.radius - ORBIT.surface, scale_height=60e3, rotating=False)
    system = dumbbell(atmosphere=air)
    bodies = (dataclasses.replace(system.bodies[0], drag_area=10.0), system.bodies[1])
    return dataclasses.replace(system, bodies=bodies)


def moment_balance(system: tc.TetheredSystem, result) -> np.ndarray:
    """The static in-plane angle at each output time: gravity gradient 3 W^2 I sin(theta) cos(theta)
    against the drag moment -cos(theta) sum_i s_i D_i about the centre of mass (Hill's equations; a
    drag along -Y at the node s_i along the chord), so sin(theta) = -sum_i s_i D_i / (3 W^2 I), with
    W^2 = mu / R_c^3, I = sum_i m_i s_i^2 and D_i the drag of body i in still air at its state."""
    chain, r, v = result.chain, result.positions, result.velocities
    position, _ = centre_of_mass(result)
    chord = r[:, chain.body_nodes[1]] - r[:, chain.body_nodes[0]]
    chord /= np.linalg.norm(chord, axis=1)[:, None]
    s = np.einsum("tnk,tk->tn", r - position[:, None, :], chord)
    inertia = np.einsum("n,tn->t", chain.masses, s**2)
    factor = np.zeros(chain.n_nodes)
    factor[chain.body_nodes] = [body.drag_factor for body in system.bodies]
    air = system.perturbations.atmosphere
    density = air.density * np.exp(-(np.linalg.norm(r, axis=2) - system.orbit.surface - air.altitude) / air.scale_height)
    drag = factor * density * np.sum(v * v, axis=2)
    rate = system.orbit.mu / np.linalg.norm(position, axis=1) ** 3
    return np.arcsin(-np.einsum("tn,tn->t", s, drag) / (3.0 * rate * inertia))


def test_drag_trails_the_dumbbell_at_the_moment_balance_angle():
    """Started at the balance angle, the bead dumbbell stays within 0.28 % of it over an orbit (the
    balance itself moves 1.7 % as the orbit decays 1 km); with a wrong drag the libration would swing
    about another centre by the error. Asserted to 0.6 % (the issue asks 1 %)."""
    system = trailing_system()
    period = 2.0 * math.pi / ORBIT.mean_motion
    start = moment_balance(system, simulate_beads(system, 1.0, beads=2, t_eval=[0.0, 1.0]))[0]
    assert start == pytest.approx(0.0199, rel=0.01)  # the case is what its docstring says
    result = simulate_beads(system, period, beads=2, initial={"theta_1": start}, t_eval=np.linspace(0.0, period, 401))
    balance = moment_balance(system, result)
    assert np.max(np.abs(result["theta_1"] - balance)) < 6e-3 * start
    assert np.ptp(balance) > 0.01 * start  # the orbit decays: the comparison follows it
    assert np.max(np.abs(result["phi_1"])) == 0.0  # still air in the orbit plane: nothing out of it


def test_drag_takes_the_energy_its_work_says():
    """E(t) - E(0) = -int beta rho |v|^3 dt (still air, drag on the lower body only): the trapezoid
    rule on 401 points of an orbit leaves 2e-5 of the loss; asserted 1e-4."""
    system = trailing_system()
    period = 2.0 * math.pi / ORBIT.mean_motion
    result = simulate_beads(system, period, beads=2, t_eval=np.linspace(0.0, period, 401))
    node = result.chain.body_nodes[0]
    r, v = result.positions[:, node], result.velocities[:, node]
    air = system.perturbations.atmosphere
    density = air.density * np.exp(-(np.linalg.norm(r, axis=1) - ORBIT.surface - air.altitude) / air.scale_height)
    power = -system.bodies[0].drag_factor * density * np.linalg.norm(v, axis=1) ** 3
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(result.t))])
    loss = result["energy"] - result["energy"][0]
    assert np.max(np.abs(loss - work)) < 1e-4 * abs(work[-1])


# ---------------------------------------------------------------- declaring them


PERTURBED = """
name = "dragged dumbbell"
[orbit]
radius = 6.9e6
inclination = 0.9
argument_of_latitude = 0.2
[[bodies]]
mass = 1000.0
drag_area = 4.0
[[bodies]]
mass = 500.0
[[tethers]]
length = 2000.0
density = 1e-3
axial_stiffness = 1e3
diameter = 1e-3
drag_coefficient = 2.0
[perturbations]
j2 = 1.08262668e-3
[perturbations.atmosphere]
density = 1e-11
altitude = 5.2e5
scale_height = 6e4
"""


def test_the_system_file_declares_the_perturbations():
    system = tc.loads_system(PERTURBED)
    assert system.perturbations.j2 == EARTH_J2
    air = system.perturbations.atmosphere
    assert (air.density, air.altitude, air.scale_height, air.rotating) == (1e-11, 5.2e5, 6e4, True)
    assert system.bodies[0].drag_factor == pytest.approx(0.5 * 2.2 * 4.0)
    assert system.tethers[0].drag_factor == pytest.approx(0.5 * 2.0 * 1e-3)
    assert (system.orbit.inclination, system.orbit.argument_of_latitude) == (0.9, 0.2)
    w = 0.2  # argument of perigee: the argument of latitude less the true anomaly (0)
    assert np.allclose(system.orbit.pole, [math.sin(0.9) * math.sin(w), math.sin(0.9) * math.cos(w), math.cos(0.9)])
    assert not tc.loads_system(
        PERTURBED.split("[perturbations]")[0].replace("drag_area = 4.0", "").replace("diameter = 1e-3", "")
    ).perturbations.any


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("drag_area = 4.0", "drag_area = -4.0", "bodies[1].drag_area"),
        ("drag_coefficient = 2.0", "drag_coefficient = -2.0", "tethers[1].drag_coefficient"),
        ("diameter = 1e-3", "diameter = -1e-3", "tethers[1].diameter"),
        ("scale_height = 6e4", "scale_height = 0.0", "perturbations.atmosphere.scale_height"),
        ("density = 1e-11", "density = -1e-11", "perturbations.atmosphere.density"),
        ("altitude = 5.2e5", "", "perturbations.atmosphere.altitude"),
        ("scale_height = 6e4", "scale_height = 6e4\nrotating = 1", "perturbations.atmosphere.rotating"),
        ("scale_height = 6e4", "scale_height = 6e4\nmodel = 'msis'", "perturbations.atmosphere.model"),
        ("j2 = 1.08262668e-3", "j2 = -1.0", "perturbations.j2"),
        ("inclination = 0.9", "inclination = 4.0", "orbit.inclination"),
        ("[perturbations.atmosphere]\ndensity = 1e-11\naltitude = 5.2e5\nscale_height = 6e4\n", "", "bodies[1].drag_area"),
    ],
)
def test_bad_perturbations_name_the_key(old, new, field):
    text = PERTURBED.replace(old, new)
    assert text != PERTURBED
    with pytest.raises(tc.InputError) as error:
        tc.loads_system(text)
    assert error.value.field == field


def test_j2_needs_a_surface_radius():
    orbit = tc.Orbit(radius=7e6, mu=1e14)  # not the Earth's mu: no default surface
    with pytest.raises(tc.InputError) as error:
        dumbbell(orbit, j2=1e-3)
    assert error.value.field == "perturbations.j2"


def test_simulate_beads_runs_the_truth_model_with_the_perturbations(tmp_path, capsys):
    """``simulate FILE --beads K`` runs the bead model, through a slack phase (compressed 50 m at
    t = 0) with its snap loads printed; without ``--beads`` the design model says that its orbit is
    prescribed and stops at the slack (exit 3), naming the ``--beads`` command; a bad count exits 2
    naming it."""
    path = tmp_path / "dragged.toml"
    path.write_text(PERTURBED + "[initial]\nxi = [[-50.0]]\n")
    assert cli.main(["simulate", str(path), "--duration", "600", "--beads", "3"]) == 0
    out = capsys.readouterr().out
    assert "status completed" in out and "snap load: tether 1 segment" in out
    assert cli.main(["simulate", str(path), "--duration", "600", "--no-progress"]) == cli.EXIT_SLACK
    err = capsys.readouterr().err
    assert "on its prescribed orbit" in err and f"tethercontrol simulate {path} --beads" in err
    assert cli.main(["simulate", str(path), "--duration", "600", "--beads", "0"]) == cli.EXIT_BAD_INPUT
    assert "--beads" in capsys.readouterr().err


# ---------------------------------------------------------------- density tables


def test_a_table_is_log_linear_between_and_beyond_its_points():
    """The model's density (CasADi, through the chain's drag) at altitudes inside, between and beyond
    a three-point table with two scale heights equals the closed form rho_k (rho_k+1 / rho_k)^((h - h_k)
    / (h_k+1 - h_k)) of the interval (the end one beyond the ends), to 1e-13."""
    air = tc.Atmosphere(altitudes=(3e5, 4e5, 6e5), densities=(2e-11, 3e-12, 1e-13), rotating=False)
    system = dataclasses.replace(dumbbell(atmosphere=air), bodies=(tc.Body(1000.0, drag_area=2.0), tc.Body(500.0)))
    chain = tc.truth.bead_chain(system, 1)
    sym = ChainSymbols(chain.n_nodes, chain.air_points)
    force = ca.Function("f", [sym.x, sym.p], [sym.drag_force()[:, 0]])
    p = chain.parameters(perturbed=True)
    heights, densities = np.array(air.altitudes), np.array(air.densities)
    for h in (2.5e5, 3e5, 3.3e5, 4e5, 5.1e5, 6e5, 7e5):
        k = int(np.clip(np.searchsorted(heights, h) - 1, 0, 1))
        expected = densities[k] * (densities[k + 1] / densities[k]) ** ((h - heights[k]) / (heights[k + 1] - heights[k]))
        r = np.array([ORBIT.surface + h, 0.0, 0.0])
        x = [*r, *(r + [0.0, 0.0, 3.0]), *(r + [0.0, 0.0, 6.0]), 0.0, 7.5e3, 0.0, *np.zeros(6)]  # body 1 moves
        drag = np.array(force(x, p)).ravel()
        assert drag[1] == pytest.approx(-1.0 * 2.2 * expected * 7.5e3**2, rel=1e-13)
        assert air.density_at(h) == pytest.approx(expected, rel=1e-13)


def test_an_exponential_as_a_table_runs_the_same_orbit():
    """The trailing dumbbell's atmosphere sampled as a five-point table (log-linear: exact for an
    exponential) gives the same orbit as the exponential model, to 1e-9 rad in theta (round-off in the
    log-linear interpolation)."""
    system = trailing_system()
    air = system.perturbations.atmosphere
    heights = air.altitude + np.linspace(-2e4, 2e4, 5)
    table = tc.Atmosphere(altitudes=tuple(heights), densities=tuple(air.density_at(heights)), rotating=False)
    tabled = dataclasses.replace(system, perturbations=tc.Perturbations(atmosphere=table))
    times = np.linspace(0.0, 3000.0, 101)
    a, b = (simulate_beads(s, 3000.0, beads=2, t_eval=times) for s in (system, tabled))
    assert np.max(np.abs(a["theta_1"] - b["theta_1"])) < 1e-9
    assert np.max(np.abs(a["theta_1"])) > 1e-3  # drag moved it


def test_the_system_file_reads_a_density_table(tmp_path):
    table = tmp_path / "density.csv"
    table.write_text("altitude,density\n3.0e5,2.0e-11\n5.0e5,6.0e-13\n8.0e5,1.0e-14\n")
    text = PERTURBED.replace("density = 1e-11\naltitude = 5.2e5\nscale_height = 6e4\n", 'table = "density.csv"\n')
    path = tmp_path / "system.toml"
    path.write_text(text)
    air = tc.load_system(path).perturbations.atmosphere
    assert air.altitudes == (3e5, 5e5, 8e5) and air.densities == (2e-11, 6e-13, 1e-14)
    inline = PERTURBED.replace(
        "density = 1e-11\naltitude = 5.2e5\nscale_height = 6e4\n",
        "altitudes = [3e5, 5e5, 8e5]\ndensities = [2e-11, 6e-13, 1e-14]\n",
    )
    assert tc.loads_system(inline).perturbations.atmosphere.densities == air.densities


@pytest.mark.parametrize(
    ("rows", "field", "words"),
    [
        ("altitude,density\n3e5,2e-11\n5e5,6e-13\n4e5,1e-12\n", "perturbations.atmosphere.table", "must increase"),
        ("altitude,density\n3e5,2e-11\n5e5,-6e-13\n", "perturbations.atmosphere.table", "not positive"),
        ("altitude,density\n3e5,2e-11\n", "perturbations.atmosphere.table", "at least two"),
        ("height,density\n3e5,2e-11\n5e5,6e-13\n", "perturbations.atmosphere.table", "needs columns"),
        ("altitude,density\n6e5,2e-11\n8e5,6e-13\n", "perturbations.atmosphere.table", "below the table's lowest"),
    ],
)
def test_bad_density_tables_name_the_key(tmp_path, rows, field, words):
    (tmp_path / "density.csv").write_text(rows)
    path = tmp_path / "system.toml"
    path.write_text(PERTURBED.replace("density = 1e-11\naltitude = 5.2e5\nscale_height = 6e4\n", 'table = "density.csv"\n'))
    with pytest.raises(tc.InputError) as error:
        tc.load_system(path)
    assert error.value.field == field and words in str(error.value)


def test_an_atmosphere_is_exponential_or_a_table_not_both():
    both = PERTURBED.replace("scale_height = 6e4\n", "scale_height = 6e4\naltitudes = [3e5, 5e5]\ndensities = [1e-11, 1e-12]\n")
    with pytest.raises(tc.InputError) as error:
        tc.loads_system(both)
    assert error.value.field == "perturbations.atmosphere.density"


def test_info_lists_the_perturbations(tmp_path, capsys):
    path = tmp_path / "dragged.toml"
    path.write_text(PERTURBED)
    assert cli.main(["info", str(path)]) == 0
    line = [text for text in capsys.readouterr().out.splitlines() if text.startswith("perturbations")][0]
    assert "J2 = 0.00108263" in line and "scale height 60000 m" in line and "drag on body 1, tether 1" in line
