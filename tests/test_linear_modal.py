"""Eq. (31) and modal analysis against python-control (the paper's tables: tests/test_paper_tables.py)."""

import control
import numpy as np
import pytest

import tethercontrol as tc


def test_damping_coefficient_gives_the_requested_ratio():
    model = tc.Model(tc.presets.tecs(0.012, initial=None))
    equilibrium = tc.equilibrium(model)
    undamped = tc.modal_analysis(tc.linearize(model, equilibrium, damped=False))
    damped = tc.modal_analysis(tc.linearize(model, equilibrium))
    c = tc.linear.damping_coefficient(model, equilibrium)
    assert c * undamped.of_kind("longitudinal")[0].frequency / 2.0 == pytest.approx(0.012, rel=1e-12)
    # In the coupled system the lowest longitudinal mode keeps that ratio to within 1 %.
    assert damped.of_kind("longitudinal")[0].damping_ratio == pytest.approx(0.012, rel=1e-2)


def test_out_of_plane_modes_are_unreachable_by_reel_tension_alone():
    tethers = list(tc.presets.tecs(initial=None).tethers)
    tethers[1] = tc.Tether(1.0e3, 6.0e-3, 61575.2, tc.Modes(1, 1, 1), "tension")
    system = tc.TetheredSystem(tc.presets.tecs().bodies, tuple(tethers), tc.presets.tecs().orbit)
    model = tc.Model(system)
    lin = tc.linearize(model).select_inputs(["tension_2"])
    modes = tc.modal_analysis(lin)
    for mode in modes:
        if mode.kind.startswith("out-of-plane"):
            assert not mode.controllable, mode
    assert all(m.controllable for m in modes.of_kind("in-plane libration"))
    assert modes.of_kind("length"), "a tension-controlled length shows up as a mode"


def test_eigenvalues_agree_with_python_control_damp(tecs_model, tecs_equilibrium):
    lin = tc.linearize(tecs_model, tecs_equilibrium, damped=False)
    _, _, poles = control.damp(lin.ss, doprint=False)
    ours = np.sort_complex(np.linalg.eigvals(lin.A))
    np.testing.assert_allclose(np.sort_complex(poles), ours, rtol=1e-12, atol=1e-12 * np.abs(ours).max())
    modal = tc.modal_analysis(lin).eigenvalues * lin.orbital_rate
    upper = np.sort_complex(ours[ours.imag > 0])
    np.testing.assert_allclose(np.sort_complex(modal), upper, rtol=1e-12)


def test_state_space_is_named(tecs_model, tecs_equilibrium, tmp_path):
    lin = tc.linearize(tecs_model, tecs_equilibrium)
    ss = lin.ss
    assert ss.state_labels[0] == "theta_1" and ss.state_labels[15] == "theta_1_dot"
    assert "thrust_4_z" in ss.input_labels
    lin.to_npz(tmp_path / "lin.npz")
    lin.to_mat(tmp_path / "lin.mat")
    loaded = np.load(tmp_path / "lin.npz")
    np.testing.assert_array_equal(loaded["A"], lin.A)
    assert list(loaded["state_names"]) == list(lin.state_names)


def test_equilibrium_linearisation_equals_general_operating_point_route(tecs_model, tecs_equilibrium):
    """Eq. (31) from the static Jacobians vs Eq. (30) at the same point (two code paths)."""
    for c in (0.0, 0.9):
        at_rest = tc.linear._linearize_at_equilibrium(tecs_model, tecs_equilibrium, c)
        general = tc.linearize_at(tecs_model, tecs_equilibrium.state[: tecs_model.n_q], None, tecs_equilibrium.inputs, 0.0, c)
        np.testing.assert_allclose(at_rest.A, general.A, rtol=1e-9, atol=1e-12 * np.abs(general.A).max())
        np.testing.assert_allclose(at_rest.B, general.B, rtol=1e-9, atol=1e-12 * np.abs(general.B).max())


def test_mode_kinds_are_counted_right_with_many_modes():
    """With 8 modes per direction each direction's modes keep their kind (the polynomial basis
    s^(2k-1) is far from orthogonal: raw amplitudes would mislabel transverse modes)."""
    system = tc.presets.table2_two_body(1, segments=1, modes=tc.Modes(8, 8, 8))
    modes = tc.modal_analysis(tc.linearize(tc.Model(system)))
    counts = {kind: len(modes.of_kind(kind)) for kind in tc.modal.KINDS.values()}
    assert counts == {
        "in-plane libration": 1,
        "out-of-plane libration": 1,
        "length": 0,
        "longitudinal": 8,
        "in-plane transverse": 8,
        "out-of-plane transverse": 8,
    }
