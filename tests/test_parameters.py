"""Parameters as data: names, variants that reuse every Function and library, structured Jacobians,
and exact sensitivities against central differences."""

import dataclasses

import casadi as ca
import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.analysis.sensitivity import equilibrium_sensitivity, mode_sensitivity
from tethercontrol.model import compiled
from tethercontrol.model.plant import model_functions
from tethercontrol.system.parameters import parameter_names, parameter_table, structure_of, with_parameters
from tethercontrol.system.profiles import PaperEq32

from .conftest import random_state

TECS_VARIANT = {
    "bodies[1].mass": 1.2e4,
    "bodies[3].mass": 4.0e3,
    "tethers[1].axial_stiffness": 7.0e4,
    "tethers[3].density": 5.0e-3,
    "tethers[2].length": 1.5e3,
    "orbit.radius": 6.9e6,
}


def test_parameter_names_are_system_file_paths():
    names = parameter_names(tc.presets.tecs())
    assert names[:4] == tuple(f"bodies[{i}].mass" for i in range(1, 5))
    assert names[4:7] == ("tethers[1].length", "tethers[1].density", "tethers[1].axial_stiffness")
    assert names[-4:] == ("orbit.radius", "orbit.true_anomaly", "orbit.mu", "structural_damping_ratio")
    held = parameter_names(tc.presets.table2_two_body(2, segments=1))  # body 1 held: its mass is structure
    assert "bodies[1].mass" not in held and "bodies[2].mass" in held
    elliptic = tc.chain([1e3, 400.0], [5e3], 5e-3, 5e4, tc.Orbit(semi_major_axis=7.2e6, eccentricity=0.1))
    assert {"orbit.semi_major_axis", "orbit.eccentricity", "orbit.true_anomaly"} <= set(parameter_names(elliptic))
    profiled = tc.presets.tecs_deployment()
    assert {f"tethers[2].profile.{k}" for k in ("final_length", "duration", "start")} <= set(parameter_names(profiled))


def test_with_parameters_changes_numbers_not_structure():
    tecs = tc.presets.tecs()
    variant = with_parameters(tecs, TECS_VARIANT)
    values = dict(parameter_table(variant))
    assert all(values[name] == value for name, value in TECS_VARIANT.items())
    assert structure_of(variant) == structure_of(tecs)
    assert tc.Model(variant).functions is tc.Model(tecs).functions  # shared, built once
    with pytest.raises(tc.SystemDefinitionError, match="not a parameter"):
        with_parameters(tecs, {"bodies[9].mass": 1.0})
    with pytest.raises(tc.SystemDefinitionError, match=r"tethers\[1\].density"):
        with_parameters(tecs, {"tethers[1].density": -1.0})
    with pytest.raises(tc.SystemDefinitionError, match="structure"):
        with_parameters(tecs, {"bodies[2].mass": float("inf")})
    profiled = with_parameters(tc.presets.tecs_deployment(), {"tethers[2].profile.final_length": 8.0e3})
    assert profiled.tethers[1].profile.final_length == 8.0e3


def test_a_circular_orbit_written_as_semi_major_axis_has_the_radius_parameter():
    radius_form = tc.presets.tecs(initial=None)
    axis_form = dataclasses.replace(radius_form, orbit=tc.Orbit(semi_major_axis=6828.0e3, eccentricity=0.0))
    assert parameter_table(axis_form) == parameter_table(radius_form)
    moved = with_parameters(axis_form, {"orbit.radius": 6.9e6})
    assert moved.orbit.a == 6.9e6 and moved.orbit.is_circular
    np.testing.assert_array_equal(tc.equilibrium(tc.Model(axis_form)).state, tc.equilibrium(tc.Model(radius_form)).state)


def test_a_variant_generates_nothing_and_equals_the_model_with_numbers_as_constants(tmp_path, monkeypatch):
    """TECS, then a variant with other masses, EA, density, one length and orbit radius, in one empty
    cache: the variant reuses TECS's Functions and library. Its equilibrium, modes and a 3,000 s
    simulation equal those of a specialised model (the numbers folded into the code as constants).
    The two codes differ only in round-off, which the integrator amplifies at loose tolerances; at
    rtol = atol = 1e-12 the trajectories agree to 1e-10 of each coordinate's amplitude."""
    monkeypatch.setenv("TETHERCONTROL_CACHE", str(tmp_path))
    model_functions.cache_clear()  # forget the Functions (and loaded libraries) of earlier tests
    tecs = tc.presets.tecs()
    tc.simulate(tecs, 100.0, progress=False)
    after_tecs = dict(compiled.compilations)
    variant = with_parameters(tecs, TECS_VARIANT)
    model = tc.Model(variant)
    eq = tc.equilibrium(model)
    modes = tc.modal_analysis(tc.linearize(model, eq)).eigenvalues
    times = np.linspace(0.0, 3000.0, 301)
    run = tc.simulate(model, 3000.0, progress=False, rtol=1e-12, atol=1e-12, t_eval=times)
    assert compiled.compilations == after_tecs, "the variant generated or compiled code"

    reference = tc.Model(variant, specialise=True)
    eq_ref = tc.equilibrium(reference)
    np.testing.assert_allclose(eq.state, eq_ref.state, rtol=1e-10, atol=1e-10 * np.abs(eq_ref.state).max())
    np.testing.assert_allclose(eq.tension, eq_ref.tension, rtol=1e-10)
    modes_ref = tc.modal_analysis(tc.linearize(reference, eq_ref)).eigenvalues
    np.testing.assert_allclose(modes, modes_ref, rtol=1e-10)
    run_ref = tc.simulate(reference, 3000.0, progress=False, rtol=1e-12, atol=1e-12, t_eval=times)
    amplitude = np.abs(run_ref.q).max(axis=0)
    assert (np.abs(run.q - run_ref.q).max(axis=0) <= 1e-10 * amplitude).all()


def _systems():
    orbit = tc.Orbit(radius=6828.0e3)
    deploy = tc.Tether(1.0e3, 6.0e-3, 61575.2, tc.Modes(2, 1, 1), "prescribed", PaperEq32(3.0e3, 2000.0, 100.0), "upper")
    reel = tc.Tether(2.0e3, 6.0e-3, 61575.2, tc.Modes(1, 2, 1), "tension", None, "upper")
    yield tc.presets.tecs_reeled(initial=None)
    yield tc.TetheredSystem(
        (tc.Body(1.0e4), tc.Body(3.0e5), tc.Body(5.0e3), tc.Body(2.0e3)), (tc.Tether(5.0e3, 6.0e-3, 6.0e4), deploy, reel), orbit
    )
    yield tc.presets.table2_two_body(2, segments=3)
    yield tc.chain([1.0e3, 400.0], [5.0e3], 5.0e-3, 5.0e4, tc.Orbit(semi_major_axis=7.6e6, eccentricity=0.15, true_anomaly=0.4))


@pytest.mark.parametrize("system", list(_systems()), ids=lambda s: s.name)
def test_structured_jacobians_equal_automatic_differentiation_of_the_residual(system):
    """dR/dq, dR/dqdot, dR/du and M assembled from the templates' Jacobians equal CasADi's AD of the
    assembled residual (an independent route) to round-off, 1e-12 of each matrix's largest entry."""
    model = tc.Model(system)
    assembly = model.functions.assembly
    sym = assembly.symbols
    inputs = [sym[k] for k in ("q", "v", "a", "u", "t", "c", "p")]
    by_ad = ca.Function("ad", inputs, [ca.jacobian(assembly.residual, sym[k]) for k in ("q", "v", "u", "a")])
    rng = np.random.default_rng(5)
    for _ in range(3):
        q, qdot = random_state(model, rng)
        for j, sl in enumerate(model.coordinates.tethers):
            if sl.length is not None:
                q[sl.length] = system.tethers[j].length * 1.2
        args = (q, qdot, rng.uniform(-1e-3, 1e-3, model.n_q), rng.uniform(-5.0, 5.0, model.n_u), 400.0, 0.3)
        for structured, reference in zip(model.residual_jacobians(*args), by_ad(*args, model.p), strict=True):
            reference = np.array(reference)
            np.testing.assert_allclose(np.array(structured), reference, rtol=0, atol=1e-12 * np.abs(reference).max())


SENSITIVE = ["bodies[3].mass", "tethers[2].axial_stiffness", "tethers[1].density", "tethers[3].length", "orbit.radius"]


def _eigen(matrix):
    import scipy.linalg

    return scipy.linalg.eig(matrix, left=True, right=True)


def _assert_agree(exact, differenced, what):
    """1e-6 relative where a derivative is at least 1e-3 of the largest (of this parameter); below
    that the differences are round-off dominated, and agreement is to 1e-7 of the largest."""
    largest = np.abs(exact).max()
    tolerance = np.where(np.abs(exact) >= 1e-3 * largest, 1e-6 * np.abs(exact), 1e-7 * largest)
    assert (np.abs(differenced - exact) <= tolerance).all(), (what, np.abs(differenced - exact) / tolerance)


def _matched(left, values, vectors):
    """For each nominal left eigenvector, the perturbed eigenvalue whose right eigenvector overlaps it
    most: near-degenerate pairs (TECS's in- and out-of-plane transverse modes are 1e-5 apart) keep
    their identity where nearest-eigenvalue matching would swap them."""
    overlap = np.abs(left.conj().T @ vectors) / np.outer(np.linalg.norm(left, axis=0), np.linalg.norm(vectors, axis=0))
    return values[np.argmax(overlap, axis=1)]


def _eigenvalues(system):
    model = tc.Model(system)
    eq = tc.equilibrium(model, tolerance=1e-13)
    values, _, vectors = _eigen(tc.linearize(model, eq).A)
    return values, vectors, eq, model.system.orbit.mean_motion


def _check_against_central_differences(system, names):
    """Each exact d(frequency ratio)/dp against central differences with a step of 1e-5 of the value
    (:func:`_assert_agree`)."""
    model = tc.Model(system)
    eq = tc.equilibrium(model, tolerance=1e-13)
    lin = tc.linearize(model, eq)
    exact = mode_sensitivity(lin, names)
    eq_exact = equilibrium_sensitivity(model, eq, names)
    values = dict(parameter_table(system))
    _, left, _ = _eigen(lin.A)
    upper = exact.eigenvalues.imag > 0
    for k, name in enumerate(names):
        h = 1e-5 * abs(values[name])
        plus, plus_vectors, eq_plus, rate_plus = _eigenvalues(with_parameters(system, {name: values[name] + h}))
        minus, minus_vectors, eq_minus, rate_minus = _eigenvalues(with_parameters(system, {name: values[name] - h}))
        ups, downs = _matched(left, plus, plus_vectors), _matched(left, minus, minus_vectors)
        differenced = (ups.imag / rate_plus - downs.imag / rate_minus) / (2 * h)
        _assert_agree(exact.frequency_ratio[upper, k], differenced[upper], name)
        stretch = (eq_plus.stretch - eq_minus.stretch) / (2 * h)
        np.testing.assert_allclose(eq_exact.stretch[:, k], stretch, rtol=1e-6, atol=1e-6 * np.abs(stretch).max())
        tension = (eq_plus.tension - eq_minus.tension) / (2 * h)
        np.testing.assert_allclose(eq_exact.tension[:, k], tension, rtol=1e-6, atol=1e-6 * np.abs(tension).max())


def test_sensitivities_of_tecs_equal_central_differences():
    _check_against_central_differences(tc.presets.tecs(initial=None), SENSITIVE)


@pytest.mark.slow
def test_sensitivities_of_a_segmented_chain_equal_central_differences():
    base = tc.chain([1.0e4, 5.0e3, 500.0], [4.0e3, 2.0e4], 5.76e-3, 2.8e5, tc.Orbit(radius=6657.0e3))
    system = tc.segmented(base, 2, 4)  # 6 bodies
    _check_against_central_differences(
        system, ["bodies[6].mass", "tethers[3].axial_stiffness", "tethers[2].density", "tethers[1].length", "orbit.radius"]
    )


def test_damped_and_closed_loop_sensitivities_equal_central_differences():
    """With damping, c = 2 zeta / omega_L1 moves with the parameters; with a fixed gain K the
    closed-loop eigenvalues of A - B K. Both against central differences of the eigenvalues."""
    system = tc.presets.tecs_reeled(initial=None)
    system = with_parameters(system, {"structural_damping_ratio": 0.012})
    model = tc.Model(system)
    eq = tc.equilibrium(model, tolerance=1e-13)
    lin = tc.linearize(model, eq).select_inputs(["tension_1", "tension_2", "tension_3"])
    import control

    gain, _, _ = control.lqr(lin.A, lin.B, np.eye(lin.A.shape[0]), np.eye(3))
    names = ["tethers[2].axial_stiffness", "structural_damping_ratio"]
    exact = mode_sensitivity(lin, names, gain=gain)
    values = dict(parameter_table(system))
    _, left, _ = _eigen(lin.A - lin.B @ gain)

    def closed(value_of):
        variant = tc.Model(with_parameters(system, value_of))
        e = tc.equilibrium(variant, tolerance=1e-13)
        lin_v = tc.linearize(variant, e).select_inputs(["tension_1", "tension_2", "tension_3"])
        values_v, _, vectors_v = _eigen(lin_v.A - lin_v.B @ gain)
        return _matched(left, values_v, vectors_v)

    for k, name in enumerate(names):
        h = 1e-5 * values[name]
        plus, minus = closed({name: values[name] + h}), closed({name: values[name] - h})
        _assert_agree(exact.eigenvalue[:, k], (plus - minus) / (2 * h), name)


def test_cli_modes_reports_sensitivities(capsys):
    import json

    from tethercontrol.cli import main

    assert main(["modes", "--json", "--sensitivity", "orbit.radius", "bodies[3].mass"]) == 0
    payload = json.loads(capsys.readouterr().out)
    longitudinal = [m for m in payload["modes"] if m["kind"] == "longitudinal"]
    radius = 6828.0e3
    # omega/Omega_c of an elastic mode scales as R_c^(3/2) (Omega_c ~ R_c^-3/2, the tether's own
    # frequency barely depends on the orbit): d ln(ratio) / d ln R_c ~ 1.5.
    for mode in longitudinal:
        assert mode["sensitivity"]["orbit.radius"] * radius / mode["frequency_ratio"] == pytest.approx(1.5, abs=0.01)
    assert main(["modes", "--sensitivity", "bodies[9].mass"]) == 2
