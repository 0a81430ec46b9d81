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
