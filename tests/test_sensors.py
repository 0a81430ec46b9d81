"""Sensors as named outputs of the model (tethercontrol.analysis.sensors): C and D against central finite
differences of h, readings at the equilibrium against independent closed forms, the checks."""

import dataclasses

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.analysis.sensors import Sensor, output_model, sensor_names, sensor_values, with_sensors


@pytest.fixture(scope="module")
def dumbbell():
    """retrieval_two_body's 20 km reeled tether with one longitudinal mode: theta, phi, length, xi."""
    base = tc.presets.retrieval_two_body()
    system = dataclasses.replace(base, tethers=(dataclasses.replace(base.tethers[0], modes=tc.Modes(1, 0, 0)),))
    model = tc.Model(system)
    return model, tc.linearize(model)


def _central_differences(function, x, u, t, c, step_x, step_u):
    """dh/dx and dh/du by central differences, one column per coordinate."""
    y = lambda x_, u_: np.array(function(x_, u_, t, c)[0]).ravel()  # noqa: E731
    columns_x = [(y(x + e, u) - y(x - e, u)) / (2 * e[k]) for k, e in enumerate(np.diag(step_x))]
    columns_u = [(y(x, u + e) - y(x, u - e)) / (2 * e[k]) for k, e in enumerate(np.diag(step_u))]
    return np.column_stack(columns_x), np.column_stack(columns_u)


@pytest.mark.parametrize("where", ["equilibrium", "moving"])
def test_c_and_d_are_the_jacobians_of_h(dumbbell, where):
    """Measured: the largest difference over a row's largest entry is 1.5e-8 at the equilibrium, 3.0e-9
    off it (steps 1e-4 rad, 1e-2 m,
    1e-3 N, and 1e-6 of those for rates); tolerance 1e-7."""
    model, lin = dumbbell
    names = sensor_names(model)
    if where == "moving":  # a point off the equilibrium, inputs and rates nonzero: every term of h counts
        rng = np.random.default_rng(3)
        x = lin.state + np.concatenate([[0.05, -0.03, 10.0, 0.2], [1e-4, -2e-4, 0.3, 1e-2]])
        u = lin.inputs + rng.uniform(-1.0, 1.0, model.n_u)
        lin = tc.linearize_at(model, x[: model.n_q], x[model.n_q :], u, t=0.0)
    measured = with_sensors(lin, names)
    assert measured.output_names == names
    scale = np.array([1e-4, 1e-4, 1e-2, 1e-2] + [1e-6, 1e-6, 1e-4, 1e-4])
    u_full = lin.inputs if where == "moving" else lin.equilibrium.inputs
    c_fd, d_fd = _central_differences(output_model(model, names), lin.state, u_full, lin.t0, 0.0, scale, np.full(model.n_u, 1e-3))
    for row in range(len(names)):
        reference = max(np.abs(c_fd[row]).max(), np.abs(d_fd[row]).max(), 1e-12)
        assert np.abs(measured.C[row] - c_fd[row]).max() / reference < 1e-7, names[row]
        assert np.abs(measured.D[row] - d_fd[row]).max() / reference < 1e-7, names[row]


def test_readings_at_the_equilibrium_are_the_known_quantities(dumbbell):
    """Tension = tc.equilibrium's (both ends); reel length = the nominal length; reel rate = 0; line of
    sight = theta, phi = 0; positions: the chord is l + xi along X_c and the centre of mass of bodies
    plus the (uniformly stretched) tether is at the origin. Measured agreement ~1e-12 relative."""
    model, lin = dumbbell
    eq = lin.equilibrium
    values = dict(zip(sensor_names(model), sensor_values(lin, sensor_names(model)), strict=True))
    assert values["tension_1_lower"] == pytest.approx(eq.tension[0], rel=1e-12)
    assert values["tension_1_upper"] == pytest.approx(eq.tension_upper[0], rel=1e-12)
    length, stretch = eq.q["length_1"], eq.q["xi_1_1"]
    assert values["reel_length_1"] == pytest.approx(length, rel=1e-14)
    assert values["reel_rate_1"] == 0.0
    assert values["los_theta_1"] == pytest.approx(0.0, abs=1e-14) and values["los_phi_1"] == pytest.approx(0.0, abs=1e-14)
    m1, m2 = (body.mass for body in model.system.bodies)
    rho = model.system.tethers[0].density
    chord = length + stretch
    # m1 x1 + m2 (x1 + chord) + rho l (x1 + chord / 2) = 0
    x1 = -(m2 * chord + rho * length * chord / 2) / (m1 + m2 + rho * length)
    assert values["position_1_x"] == pytest.approx(x1, rel=1e-10)
    assert values["position_2_x"] == pytest.approx(x1 + chord, rel=1e-12)
    for name in ("position_1_y", "position_1_z", "position_2_y", "position_2_z"):
        assert values[name] == pytest.approx(0.0, abs=1e-9)


def test_line_of_sight_sees_the_chord_angles(dumbbell):
    """The transverse shapes vanish at s = 1, so the chord lies along e1 (docs/conventions.md): the line
    of sight reads theta and phi exactly, at large angles too (measured to 1e-15 rad)."""
    model, _ = dumbbell
    h = output_model(model, ["los_theta_1", "los_phi_1"])
    x = np.array([0.7, -0.4, 2.0e4, 3.0, 0.0, 0.0, 0.0, 0.0])
    theta, phi = np.array(h(x, np.zeros(model.n_u), 0.0, 0.0)[0]).ravel()
    assert theta == pytest.approx(0.7, abs=1e-12) and phi == pytest.approx(-0.4, abs=1e-12)


def test_sensor_checks_name_the_field(dumbbell):
    model, lin = dumbbell
    for field, kwargs in [
        ("noise", {"noise": -1.0}),
        ("bias", {"bias": float("nan")}),
        ("sample_period", {"sample_period": 0.0}),
        ("latency", {"latency": -0.1}),
    ]:
        with pytest.raises(tc.InputError) as err:
            Sensor("tension_1_lower", **kwargs)
        assert err.value.field == field
    with pytest.raises(tc.InputError) as err:
        Sensor("speedometer")
    assert err.value.field == "name"
    with pytest.raises(KeyError):  # a well-formed name the model does not have: tether 2
        with_sensors(lin, ["tension_2_lower"])
    with pytest.raises(tc.InputError) as err:
        with_sensors(lin, "los_phi_1")
    assert err.value.field == "sensors"
    fixed = tc.Model(tc.chain([1.0e3, 200.0], [5.0e3], 0.0, 1.0e9, model.system.orbit, tc.Modes(0, 0, 0)))
    assert "reel_length_1" not in sensor_names(fixed)


def test_prescribed_reel_reads_its_length_law_and_a_rigid_tether_its_constraint_force(dumbbell):
    """A prescribed length law (PaperEq32, 1 -> 6 km in 3000 s): reel_length and reel_rate equal the
    profile's own length and rate at any t (measured to 1e-12 relative). A rigid reeled tether: the
    tension sensors read tc.equilibrium's constraint force (measured to 1e-12), the reel input."""
    from tethercontrol.system.profiles import PaperEq32

    model, _ = dumbbell
    profile = PaperEq32(final_length=6.0e3, duration=3000.0)
    tether = tc.Tether(1.0e3, 1e-3, 1.0e9, tc.Modes(0, 0, 0), "prescribed", profile, "lower")
    prescribed = tc.Model(tc.TetheredSystem((tc.Body(1.0e4), tc.Body(500.0)), (tether,), model.system.orbit))
    h = output_model(prescribed, ["reel_length_1", "reel_rate_1"])
    x = np.array([0.1, 0.05, 1e-4, -2e-4])
    for t in (0.0, 700.0, 1800.0):
        length, rate, _ = profile.evaluate(t, 1.0e3)
        reading = np.array(h(x, np.zeros(prescribed.n_u), t, 0.0)[0]).ravel()
        np.testing.assert_allclose(reading, [length[0], rate[0]], rtol=1e-12, atol=1e-12)
    rigid_system = dataclasses.replace(
        model.system, tethers=(dataclasses.replace(model.system.tethers[0], modes=tc.Modes(0, 0, 0)),)
    )
    rigid = tc.linearize(tc.Model(rigid_system))
    readings = sensor_values(rigid, ["tension_1_lower", "tension_1_upper"])
    np.testing.assert_allclose(readings, [rigid.equilibrium.tension[0], rigid.equilibrium.tension_upper[0]], rtol=1e-12)
    # where the motion satisfies the length row, a rigid reeled tether's tension is the reel input:
    # C = 0 and D = 1 on tension_1 (the sensor reads what the reel sets and sees no mode)
    measured = with_sensors(rigid, ["tension_1_lower"])
    assert np.abs(measured.C).max() < 1e-9  # measured 1.5e-11 N s: round-off of 2 m2 l Omega ~ 2e4 N s
    np.testing.assert_allclose(measured.D[0], np.eye(rigid.model.n_u)[0], atol=1e-12)


def test_d_follows_the_selected_inputs(dumbbell):
    """with_sensors on a model with a selection of inputs keeps D's columns of those inputs."""
    _, lin = dumbbell
    names = ["tension_1_lower", "position_2_y"]
    full = with_sensors(lin, names)
    chosen = ["thrust_2_y", "tension_1"]
    part = with_sensors(lin.select_inputs(chosen), names)
    columns = [lin.input_names.index(name) for name in chosen]
    np.testing.assert_array_equal(part.D, full.D[:, columns])
    np.testing.assert_array_equal(part.C, full.C)
    assert not full.D.any()  # an elastic tether's strain tension and a position depend on q alone
