"""Nothing underground (surface.py): at the equilibrium a system is refused, in a run it stops."""

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol import cli
from tethercontrol.model import surface
from tethercontrol.system.orbit import EARTH_EQUATORIAL_RADIUS
from tethercontrol.system.profiles import PaperEq32

M1, M2 = 1.0e4, 2.5e3  # kg: body 1 hangs m2 l / (m1 + m2) = l / 5 below the centre of mass (massless link)


def _dumbbell(length: float, altitude: float, eccentricity: float = 0.0) -> tc.TetheredSystem:
    """A rigid massless dumbbell whose centre of mass flies ``altitude`` [m] above the equator (on a
    circular orbit; else that is its semi-major axis's altitude)."""
    size = EARTH_EQUATORIAL_RADIUS + altitude
    orbit = tc.Orbit(radius=size) if eccentricity == 0.0 else tc.Orbit(semi_major_axis=size, eccentricity=eccentricity)
    return tc.chain([M1, M2], [length], 0.0, 1.0e5, orbit, tc.Modes(0, 0, 0))


def _dumbbell_file(length: float, altitude: float, orbit: str = "", tether: str = "") -> str:
    """The system file of :func:`_dumbbell` (circular), with more ``orbit`` and ``tether`` lines."""
    return f"""name = "dumbbell"
[orbit]
radius = {EARTH_EQUATORIAL_RADIUS + altitude!r}
{orbit}
[[bodies]]
mass = {M1!r}
[[bodies]]
mass = {M2!r}
[[tethers]]
length = {length!r}
density = 0.0
axial_stiffness = 1.0e5
modes = {{ longitudinal = 0, in_plane = 0, out_of_plane = 0 }}
{tether}
"""


@pytest.mark.parametrize(("length", "altitude"), [(5.0e3, 600.0), (1.0e6, 182.0e3)])
def test_an_equilibrium_with_a_body_underground_is_refused_naming_it(length, altitude):
    """Along the local vertical body 1 is at X_1 = -m2 l / (m1 + m2): 5 km with the centre of mass at
    600 m puts it 400 m underground, 1,000 km at 182 km 18 km underground. The message names the body,
    gives that altitude R_c + X_1 - R_E (to its 6 printed digits) and the orbit key that fixes it."""
    expected = altitude - M2 * length / (M1 + M2)
    with pytest.raises(tc.SystemDefinitionError, match=r"raise orbit\.radius") as info:
        tc.equilibrium(_dumbbell(length, altitude))
    assert info.value.field == "bodies[1]"
    assert f"at altitude {expected:.6g} m, below the surface" in str(info.value)


def test_a_surface_radius_set_in_the_file_moves_the_surface(tmp_path):
    """``[orbit] surface_radius`` overrides the Earth's radius: the 5 km dumbbell 400 m underground
    stands with the surface 1 km lower (at 600 m altitude), and a negative radius is refused by key."""
    surface = f"surface_radius = {EARTH_EQUATORIAL_RADIUS - 1.0e3!r}"
    text = _dumbbell_file(5.0e3, 600.0, orbit=surface)
    system = tc.loads_system(text)
    assert system.orbit.surface == EARTH_EQUATORIAL_RADIUS - 1.0e3
    eq = tc.equilibrium(system)
    assert eq.tension[0] > 0.0
    with pytest.raises(tc.SystemDefinitionError, match=r"orbit\.surface_radius: must be >= 0"):
        tc.loads_system(text.replace(surface, "surface_radius = -1.0"))


def test_an_elliptic_orbit_is_checked_at_perigee():
    """The 5 km dumbbell hangs 1,000 m below its centre of mass: with a = R_E + 1.5 km it stands on the
    circular orbit, but e = 1e-4 brings the perigee 638 m lower and body 1 below the surface there.
    The fix the message gives (the perigee a (1 - e) up by the depth) is enough: 1 m more flies."""
    system = _dumbbell(5.0e3, 1.5e3)
    tc.equilibrium(system)  # circular: 500 m up
    e = 1.0e-4
    expected = 1.5e3 - e * (EARTH_EQUATORIAL_RADIUS + 1.5e3) - 1.0e3
    with pytest.raises(tc.SystemDefinitionError, match=r"at perigee.*raise orbit\.semi_major_axis") as info:
        tc.simulate(_dumbbell(5.0e3, 1.5e3, e), 10.0, progress=False)
    raise_by = -expected / (1.0 - e)
    assert info.value.field == "bodies[1]"
    assert f"at altitude {expected:.6g} m" in str(info.value) and f"by more than {raise_by:.6g} m" in str(info.value)
    assert tc.simulate(_dumbbell(5.0e3, 1.5e3 + raise_by + 1.0, e), 10.0, progress=False).status == "completed"


DEPLOYMENT = PaperEq32(final_length=6.0e3, duration=6.0e3)
START_ALTITUDE = 700.0  # m: body 1 starts 300 m up (l = 2 km), would end 500 m down (l = 6 km)


def _descending() -> tc.TetheredSystem:
    """The dumbbell paid out from 2 to 6 km at body 1 (Eq. 32 over 6,000 s): body 1 goes down."""
    tether = tc.Tether(2.0e3, 0.0, 1.0e5, tc.Modes(0, 0, 0), "prescribed", DEPLOYMENT, "lower")
    orbit = tc.Orbit(radius=EARTH_EQUATORIAL_RADIUS + START_ALTITUDE)
    return tc.TetheredSystem((tc.Body(M1), tc.Body(M2)), (tether,), orbit, name="deploying dumbbell")


def _body_altitudes(run) -> np.ndarray:
    """Independent geometry: the bodies of a massless dumbbell are at -m2/(m1 + m2) l e1 and
    +m1/(m1 + m2) l e1 from the centre of mass (e1 the chord, docs/conventions.md), so their altitudes
    are |R_c e_X + X_i| - R_E from the run's theta, phi and l [m], samples x bodies."""
    theta, phi, length = run["theta_1"], run["phi_1"], run.lengths[:, 0]
    chord = np.stack([np.cos(phi) * np.cos(theta), np.cos(phi) * np.sin(theta), np.sin(phi)], axis=1)
    altitudes = []
    for share in (-M2 / (M1 + M2), M1 / (M1 + M2)):
        body = share * length[:, None] * chord
        body[:, 0] += EARTH_EQUATORIAL_RADIUS + START_ALTITUDE
        altitudes.append(np.linalg.norm(body, axis=1) - EARTH_EQUATORIAL_RADIUS)
    return np.stack(altitudes, axis=1)


def test_a_body_deployed_into_the_ground_stops_the_run_there():
    """Body 1 (the geometry of :func:`_body_altitudes`) is above the ground at every kept sample and
    at it at the last, to 1 mm (bisection to 1e-9 t s, at a descent below 1 m/s), where the run stops
    ("below surface", the results kept up to there, well before the end)."""
    with pytest.warns(RuntimeWarning, match="bodies\\[1\\] reached the surface"):
        run = tc.simulate(_descending(), 6000.0, progress=False, rtol=1e-10, atol=1e-10)
    assert run.status == "below surface" and run.message == run.events[-1][1]
    assert 100.0 < run.t[-1] < 5000.0 and len(run.t) == len(run.q) > 100
    altitude = _body_altitudes(run)[:, 0]
    assert altitude[0] == pytest.approx(START_ALTITUDE - 2.0e3 / 5, abs=1e-6)
    assert altitude[:-1].min() > 0.0
    assert abs(altitude[-1]) < 1e-3


def test_a_run_that_goes_on_past_a_slack_tether_still_stops_at_the_ground():
    """Swung backwards (theta' = -1.8 Omega) the deploying dumbbell goes slack (reported, on_slack =
    "warn") and tumbles: the run goes on until body 2, now the lower one, reaches the ground (the
    geometry of :func:`_body_altitudes`, to 1 mm), checked in the integrator call where it went slack."""
    initial = {"theta_1_dot": -1.8 * _descending().orbit.mean_motion}
    with pytest.warns(RuntimeWarning) as warned:
        run = tc.simulate(_descending(), 6000.0, initial=initial, progress=False, rtol=1e-10, atol=1e-10, on_slack="warn")
    assert [str(w.message) for w in warned] == [text for _, text in run.events]
    assert run.status == "below surface" and "bodies[2] reached the surface" in run.message
    assert "went slack" in run.events[0][1] and run.events[0][0] < run.t[-1]
    altitude = _body_altitudes(run)
    assert altitude[:-1].min() > 0.0
    assert abs(altitude[-1, 1]) < 1e-3 and altitude[-1, 0] > 0.0


def test_the_cli_exits_with_its_own_status_when_a_body_goes_underground(tmp_path, capsys):
    """The same descent from a system file: exit status EXIT_BELOW_SURFACE, one warning line, the
    results up to the crossing written."""
    path, out = tmp_path / "descent.toml", tmp_path / "descent.csv"
    deployment = 'length_control = "prescribed"\ndeployer = "lower"\n'
    deployment += 'profile = { kind = "paper-eq32", final_length = 6.0e3, duration = 6.0e3, start = 0.0 }'
    path.write_text(_dumbbell_file(2.0e3, START_ALTITUDE, tether=deployment))
    status = cli.main(["simulate", str(path), "--duration", "6000", "--out", str(out), "--no-progress"])
    captured = capsys.readouterr()
    assert status == cli.EXIT_BELOW_SURFACE, captured.err
    assert "bodies[1] reached the surface" in captured.err and "Traceback" not in captured.err
    assert "status below surface" in captured.out
    assert len(out.read_text().splitlines()) > 100  # header and the rows up to the crossing


def test_a_sagging_tether_is_found_below_the_ground_between_its_bodies():
    """A horizontal 20 km tether (theta = pi/2) sagging by its in-plane mode (eta = 600 m: the
    midpoint sqrt(2) 600 m below the chord, since e2 = -X_c there) with the centre of mass at 300 m:
    the bodies are up, the midpoint is down. Geometry: the midpoint at (r_1 + r_2)/2 + sqrt(2) eta e2
    from the bodies' positions (to 1 um, round-off on 6.4e6 m); the check names the lowest point, and
    finds nothing once the sag is 141 m."""
    system = tc.chain([M1, M1], [2.0e4], 6.0e-3, 1.0e5, tc.Orbit(radius=EARTH_EQUATORIAL_RADIUS + 300.0), tc.Modes(0, 1, 0))
    model = tc.Model(system)
    q = np.zeros(model.n_q)
    q[model.coordinate_names.index("theta_1")], q[model.coordinate_names.index("eta_1_1")] = np.pi / 2, 600.0
    bodies = np.array(model.body_positions(q, 0.0))
    middle = bodies.mean(axis=1) + np.sqrt(2.0) * 600.0 * np.array([-1.0, 0.0, 0.0])
    expected = np.hypot(EARTH_EQUATORIAL_RADIUS + 300.0 + middle[0], middle[1]) - EARTH_EQUATORIAL_RADIUS
    heights = surface.altitudes(model, np.zeros(1), q[None, :])[0]
    labels = surface.point_labels(model)
    assert heights[:2].min() > 0.0 and expected < -500.0
    assert heights[labels.index("tethers[1] at s = 0.50")] == pytest.approx(expected, abs=1e-6)
    assert surface.first_below(model, np.zeros(1), q[None, :]) == (0, labels[int(np.argmin(heights))])
    q[model.coordinate_names.index("eta_1_1")] = 100.0  # 141 m of sag: everything up
    assert surface.first_below(model, np.zeros(1), q[None, :]) is None


def test_the_equilibrium_check_finds_a_sagging_tether_below_between_bodies_above():
    """``require_above_surface`` evaluates the tether points only where the bodies leave them room to be
    below (the bound of ``first_below``): the 600 m sag of the test above is refused, naming the lowest
    tether point; the 141 m sag passes."""
    system = tc.chain([M1, M1], [2.0e4], 6.0e-3, 1.0e5, tc.Orbit(radius=EARTH_EQUATORIAL_RADIUS + 300.0), tc.Modes(0, 1, 0))
    model = tc.Model(system)
    q = np.zeros(model.n_q)
    q[model.coordinate_names.index("theta_1")], q[model.coordinate_names.index("eta_1_1")] = np.pi / 2, 600.0
    lowest = surface.point_labels(model)[int(np.argmin(surface.altitudes(model, np.zeros(1), q[None, :])[0]))]
    with pytest.raises(tc.SystemDefinitionError, match="below the surface, here") as info:
        surface.require_above_surface(model, q, system.orbit, "here")
    assert info.value.field == lowest and lowest.startswith("tethers[1] at s = ")
    q[model.coordinate_names.index("eta_1_1")] = 100.0
    surface.require_above_surface(model, q, system.orbit, "here")
