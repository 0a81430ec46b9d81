"""Observability per sensor set (tethercontrol.analysis.observation) on a reeled dumbbell, against the PBH rank
test on [A - lambda I; C] computed directly (no eigenvectors)."""

import dataclasses

import numpy as np
import pytest

import tethercontrol as tc


@pytest.fixture(scope="module")
def lin():
    """retrieval_two_body's 20 km reeled tether with one longitudinal mode: theta, phi, length, xi."""
    base = tc.presets.retrieval_two_body()
    system = dataclasses.replace(base, tethers=(dataclasses.replace(base.tethers[0], modes=tc.Modes(1, 0, 0)),))
    return tc.linearize(tc.Model(system))


def _pbh_rank_deficiency(lin, sensors, eigenvalue):
    """The smallest singular value of [A - lambda I; C], A in units of Omega_c, unit sensor rows and
    the state scaled as the modal analysis does, over the largest (the stiff longitudinal entry,
    ~(560)^2): round-off (~1e-16) where the mode is unseen."""
    measured = tc.with_sensors(lin, sensors)
    n = lin.A.shape[0]
    scale = tc.modal._state_scale(lin)
    a = (scale[:, None] * lin.A / scale[None, :]) / lin.orbital_rate
    c = measured.C / scale[None, :]
    c = c / np.linalg.norm(c, axis=1, keepdims=True)
    singular = np.linalg.svd(np.vstack([a - eigenvalue * np.eye(n), c]), compute_uv=False)
    return singular[-1] / singular[0]


def test_length_encoder_misses_the_out_of_plane_libration_and_line_of_sight_sees_it(lin):
    """Measured: the encoder's observability of the out-of-plane pair is 8e-38 (the other modes 1.2e-3
    .. 0.53); the PBH rank test agrees mode by mode: singular value ratio <= 5e-18 where a mode is
    unseen, >= 2.8e-9 where seen (4.6e-7 for the out-of-plane pair through los_phi_1); cut at 1e-12."""
    encoder = tc.observability(lin, ["reel_length_1"])
    unseen = encoder.unseen
    assert [m.kind for m in unseen] == ["out-of-plane libration"]
    assert encoder.ranked[-1].mode.kind == "out-of-plane libration"
    sight = tc.observability(lin, ["los_phi_1"])
    (phi_mode,) = [o for o in sight if o.mode.kind == "out-of-plane libration"]
    assert phi_mode.observed and sight.ranked[0].mode.kind == "out-of-plane libration"
    # the line of sight's phi sees nothing in the plane (phi decouples at first order)
    assert {m.kind for m in sight.unseen} == {"in-plane libration", "length", "longitudinal"}
    lam = phi_mode.mode.eigenvalue
    assert _pbh_rank_deficiency(lin, ["reel_length_1"], lam) < 1e-12
    assert _pbh_rank_deficiency(lin, ["los_phi_1"], lam) > 1e-8
    for observation in encoder:  # every mode the PBH route calls seen, observation calls seen
        deficient = _pbh_rank_deficiency(lin, ["reel_length_1"], observation.mode.eigenvalue) < 1e-12
        assert observation.observed != deficient, observation.mode.kind


def test_a_full_sensor_set_sees_every_mode_and_the_default_uses_lin_outputs(lin):
    names = ["los_theta_1", "los_phi_1", "reel_length_1", "tension_1_lower"]
    result = tc.observability(tc.with_sensors(lin, names))
    assert result.unseen == [] and result.sensor_names == tuple(names)
    assert "NOT SEEN" not in str(result)
    with pytest.raises(tc.InputError) as err:
        tc.observability(lin, ["los_phi_1"], tolerance=0.0)
    assert err.value.field == "tolerance"


def _finite_horizon_gramian(a: np.ndarray, c: np.ndarray, horizon: float) -> np.ndarray:
    """W(T) = int_0^T e^(A^T t) C^T C e^(A t) dt by Van Loan's block exponential (no eigenvectors)."""
    import scipy.linalg

    n = a.shape[0]
    block = np.block([[-a.T, c.T @ c], [np.zeros((n, n)), a]])
    exponential = scipy.linalg.expm(block * horizon)
    return exponential[n:, n:].T @ exponential[:n, n:]


@pytest.mark.parametrize(("preset", "horizon"), [("retrieval", 600.0), ("tecs-damped", 200.0)])
def test_the_gramian_measure_is_the_modal_diagonal_of_the_finite_horizon_gramian(lin, preset, horizon):
    """g = v^H W(T) v / |v|^2 in the balanced state with unit sensor rows, W(T) by Van Loan's method:
    the reeled dumbbell (its length mode grows at 1.29 Omega) over 600 s, damped TECS over 200 s.
    Measured on the seen modes: agreement to 5e-12 relative (dumbbell) and 3.6e-10 (TECS, a weakly
    seen transverse mode); tolerance 1e-8. Over a whole orbit the dumbbell's growing length mode
    (e^(2 sigma T) ~ 1e7) costs the block exponential 1e-5 on the others, which is why 600 s."""
    model_lin = lin if preset == "retrieval" else tc.linearize(tc.Model(tc.presets.resolve_system(preset)))
    sensors = ["reel_length_1", "los_theta_1"] if preset == "retrieval" else ["tension_1_lower", "los_theta_3", "position_4_y"]
    result = tc.observability(model_lin, sensors, horizon=horizon)
    measured = tc.with_sensors(model_lin, sensors)
    scale = tc.modal._state_scale(model_lin)
    a = scale[:, None] * model_lin.A / scale[None, :]
    c = measured.C / scale[None, :]
    c = c / np.linalg.norm(c, axis=1, keepdims=True)
    gramian = _finite_horizon_gramian(a, c, horizon)
    for observation in (o for o in result if o.observed):
        v = observation.mode.vector * scale
        expected = float(np.real(v.conj() @ gramian @ v) / np.real(v.conj() @ v))
        assert observation.gramian == pytest.approx(expected, rel=1e-8)
    ranked = [o.gramian for o in result.ranked_by_gramian if o.observed]
    assert ranked == sorted(ranked, reverse=True) and len(ranked) == len(result) - len(result.unseen)


def test_the_gramian_horizon_is_one_orbit_by_default_and_a_neutral_mode_gives_its_seen_share_times_it(lin):
    """An undamped mode (sigma = 0 to round-off) gives observability^2 T; a damped one less, a growing
    one more (the dumbbell's length pair at -+1.29 Omega)."""
    result = tc.observability(lin, ["reel_length_1", "los_theta_1"])
    assert result.horizon == pytest.approx(2 * np.pi / lin.orbital_rate, rel=1e-15)
    assert result.to_dict()["horizon"] == result.horizon
    for observation in result:
        sigma = observation.mode.eigenvalue.real
        share = observation.observability**2 * result.horizon
        if abs(sigma) < 1e-12:
            assert observation.gramian == pytest.approx(share, rel=1e-12)
        elif observation.observed:
            assert (observation.gramian < share) == (sigma < 0)
    with pytest.raises(tc.InputError) as err:
        tc.observability(lin, ["los_phi_1"], horizon=-1.0)
    assert err.value.field == "horizon"
