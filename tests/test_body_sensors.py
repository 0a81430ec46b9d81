"""The relative GPS (``relative_i_k_x|y|z``), accelerometer (``specific_force_i_x|y|z``) and crawler
odometer (``crawler_i``) sensors (tethercontrol.analysis.sensors): a body's position relative to
another, against the two positions, on the design model and the beads, and the names refused; a
body's acceleration less gravity against the forces on it (the tether's end tension along the
chord, the thrust) on a rigid tether, where that tension is the constraint force, and on a nearly
massless elastic one at equilibrium; the odometer against the crawler's coordinate and its law.
Their C and D are checked with every sensor's in tests/test_sensors.py (central differences), the
relative positions on the beads with every bead sensor's in tests/test_truth_measured.py."""

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.analysis.sensors import output_model, sensor_names, sensor_values
from tethercontrol.system.profiles import PaperEq32

ORBIT = tc.Orbit(semi_major_axis=7200e3, eccentricity=0.05)


@pytest.mark.parametrize(("density", "thrust", "bound"), [(1e-3, (0.0, 0.0), 1e-12), (1e-9, (0.3, -0.2), 1e-9)])
def test_on_a_rigid_tether_the_accelerometers_read_the_tension_and_the_thrust(density, thrust, bound):
    """The rigid dumbbell (1000 and 500 kg on 2 km of tether) on an orbit of e = 0.05, off its
    equilibrium with rates: m_i f_i equals the tether's pull T c along the chord (c from body 1 to
    body 2; T the rigid tether's constraint tension at that end) plus body 2's thrust. Without
    thrust on 1 g/m: measured 4.2e-16 of the largest force (round-off; bound 1e-12). With 0.3 N
    along y and -0.2 N along z, on 1e-9 kg/m: 1.5e-10 (bound 1e-9), the straight rod's own shear
    at its ends, linear in its mass (1.8e-4 on 1 g/m). Without the thrusts' resultant over the
    system's mass (the centre of mass's own specific force) body 1 would read 9 % off."""
    system = tc.chain([1000.0, 500.0], [2000.0], density, 1e5, ORBIT, modes=tc.Modes(0, 0, 0))
    model = tc.Model(system)
    x = np.array([0.2, -0.1, 3e-4, 2e-4])
    u = np.zeros(model.n_u)
    u[model.input_names.index("thrust_2_y")], u[model.input_names.index("thrust_2_z")] = thrust
    names = [*(f"specific_force_{i}_{axis}" for i in (1, 2) for axis in "xyz"), "tension_1_lower", "tension_1_upper"]
    values = np.array(output_model(model, names)(x, u, 1234.0, 0.0)[0]).ravel()
    positions = np.array(model.body_positions(x[:2], 1234.0))
    chord = (positions[:, 1] - positions[:, 0]) / np.linalg.norm(positions[:, 1] - positions[:, 0])
    expected = [values[6] * chord / 1000.0, (-values[7] * chord + np.array([0.0, *thrust])) / 500.0]
    scale = max(np.abs(e).max() for e in expected)
    for got, want in zip((values[0:3], values[3:6]), expected, strict=True):
        assert np.abs(got - want).max() <= bound * scale, (got, want)


def test_on_a_nearly_massless_elastic_tether_they_read_its_tension_at_equilibrium():
    """1e-9 kg/m of elastic tether (one longitudinal mode): at the stationkeeping equilibrium
    m_1 f_1 = +T and m_2 f_2 = -T along X_c (measured to 1e-9, the tether's mass over the bodies');
    bound 1e-8. (With 2 kg of tether its strain tension, the modes' expansion, misses the end values
    by 1e-4 at 4 modes: the accelerometers read the dynamics, not the expansion.)"""
    system = tc.chain([1000.0, 500.0], [2000.0], 1e-9, 1e5, tc.Orbit(radius=7000e3))
    lin = tc.linearize(tc.Model(system))
    f1, f2, lower, upper = sensor_values(lin, ["specific_force_1_x", "specific_force_2_x", "tension_1_lower", "tension_1_upper"])
    assert f1 * 1000.0 == pytest.approx(lower, rel=1e-8) and f2 * 500.0 == pytest.approx(-upper, rel=1e-8)


def test_the_odometer_reads_the_distance_the_crawler_has_travelled():
    """TECS with body 3 crawling: driven, ``crawler_3`` is its coordinate exactly; moved by a law
    (Eq. 32 to 7 km in 5600 s, from 100 s), it is the law's distance at t (1e-9 m); only a system
    with the crawler offers it."""
    base = tc.presets.tecs(initial=None)
    driven = tc.Model(tc.crawling(base, 3, driven=True))
    slot = driven.coordinate_names.index("crawler_3")
    x = np.zeros(2 * driven.n_q)
    x[slot] = 123.4
    assert float(output_model(driven, ["crawler_3"])(x, np.zeros(driven.n_u), 10.0, 0.0)[0]) == pytest.approx(123.4, abs=1e-9)
    law = PaperEq32(final_length=7000.0, duration=5600.0, start=100.0)
    prescribed = tc.Model(tc.crawling(base, 3, law))
    assert "crawler_3" in sensor_names(prescribed) and "crawler_3" not in sensor_names(tc.Model(base))
    for t in (50.0, 900.0, 3000.0):
        s = float(law.evaluate(t, 0.0)[0][0])
        reading = float(
            output_model(prescribed, ["crawler_3"])(np.zeros(2 * prescribed.n_q), np.zeros(prescribed.n_u), t, 0.0)[0]
        )
        assert reading == pytest.approx(s, abs=1e-9), t


def test_a_relative_position_is_the_difference_of_the_two_bodies_positions():
    """TECS off its equilibrium: ``relative_3_1_y`` is position_3_y - position_1_y to the bit, in
    either order of the pair; a body against itself or a body the system lacks is refused, naming
    the declaration."""
    model = tc.Model(tc.presets.tecs(initial=None))
    lin = tc.linearize(model)
    x = lin.state + 1e-3 * np.arange(lin.state.size)
    names = ["relative_3_1_y", "relative_1_3_y", "position_3_y", "position_1_y"]
    a, b, three, one = np.array(output_model(model, names)(x, lin.inputs, 0.0, 0.0)[0]).ravel()
    assert a == three - one and b == one - three
    for name, words in (("relative_2_2_x", "relative to another body"), ("relative_2_7_x", "no body 7")):
        with pytest.raises(tc.SystemDefinitionError) as error:
            model.system.with_sensors([name])
        assert error.value.field == "sensors[1].name" and words in str(error.value)
