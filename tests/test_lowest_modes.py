"""``modal_analysis(lin, lowest=K)`` (``tethercontrol modes --lowest K``): the K modes nearest zero by
shift-invert ARPACK on the second-order pieces M, D, K (A never formed) agree with the dense
decomposition's: eigenvalues to 1e-9 relative (measured 2e-12 to 1.4e-11 on TECS and the 21-body
probe, 5.5e-11 on the 201-body one), participations to 1e-9 (measured 4e-11), the same kinds, tethers
and reachability. A state matrix replaced since linearising (a closed loop) is solved as it is."""

import dataclasses
import json
import pickle

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol import cli
from tethercontrol.analysis import mode_kinds

LOWEST = 10
AGREEMENT = 1e-9  # relative, eigenvalues and participations


@pytest.fixture(scope="module", params=["tecs", "probe", "damped"])
def linear(request):
    if request.param == "probe":
        return tc.linearize(tc.Model(tc.presets.table2_two_body(1, segments=20)))
    return tc.linearize(
        tc.Model(tc.presets.tecs(structural_damping_ratio=0.01 if request.param == "damped" else 0.0, initial=None))
    )


def _agree(part, full):
    nearest = sorted(full, key=lambda m: abs(m.eigenvalue))[: len(part)]
    assert {round(abs(m.eigenvalue), 6) for m in nearest} == {round(abs(m.eigenvalue), 6) for m in part}
    for mode in part:
        twin = min(full, key=lambda f: abs(f.eigenvalue - mode.eigenvalue))
        assert abs(mode.eigenvalue - twin.eigenvalue) <= AGREEMENT * abs(twin.eigenvalue)
        assert max(abs(mode.participation[k] - twin.participation[k]) for k in mode.participation) <= AGREEMENT
        assert (mode.kind, mode.tether) == (twin.kind, twin.tether)
        assert mode.controllable == twin.controllable


def test_the_lowest_modes_are_the_dense_ones(linear):
    part = tc.modal_analysis(linear, lowest=LOWEST)
    assert len(part) == LOWEST
    _agree(part, tc.modal_analysis(linear))


def test_the_lowest_modes_never_form_the_state_matrix(linear, monkeypatch):
    """A fresh linearisation carries A unformed; the lowest modes do not form it (forming raises here)."""
    fresh = tc.linearize(linear.model, linear.equilibrium, damped=linear.damping_coefficient > 0)
    assert fresh.second_order_form() is fresh.second_order

    def refuse(*_):
        raise AssertionError("A formed")

    monkeypatch.setattr(mode_kinds.SecondOrder, "state_matrix", refuse)
    assert len(tc.modal_analysis(fresh, lowest=LOWEST)) == LOWEST
    with pytest.raises(AssertionError, match="A formed"):
        _ = fresh.A


def test_an_unformed_state_matrix_pickles_and_is_formed_once(linear):
    """A linearisation pickles before A is formed (a controller holding it goes to a worker), and a
    ``select_inputs`` copy shares the one A formed."""
    fresh = tc.linearize(linear.model, linear.equilibrium, damped=linear.damping_coefficient > 0)
    sub = fresh.select_inputs(list(fresh.input_names[:1]))
    back = pickle.loads(pickle.dumps(fresh))
    assert np.array_equal(back.A, linear.A) and np.array_equal(back.C, np.eye(linear.A.shape[0]))
    assert sub.A is fresh.A


def test_the_second_order_and_dense_shift_inverts_agree(linear):
    """The same Arnoldi iteration on A directly (the path of a model without its pieces)."""
    pieces = mode_kinds.lowest_eigenmodes(linear.second_order, linear.orbital_rate, LOWEST)
    dense = mode_kinds.lowest_eigenmodes(linear.A, linear.orbital_rate, LOWEST)
    for value in pieces.eigenvalues:
        assert np.min(np.abs(dense.eigenvalues - value)) <= AGREEMENT * abs(value)


def test_a_closed_loop_is_solved_as_it_is(linear):
    """A - B G with a small gain (1e-3 per state unit) moves the lowest eigenvalues by 1e-7 and more;
    its lowest modes are those of the closed loop, not of the pieces of the open loop (against the
    dense eigenvalues, measured 1.7e-11 on TECS, 1.3e-10 on the probe, 4.6e-12 damped, with ARPACK's
    fixed start; its process-wide random start gave the probe up to 1.1e-9 depending on the solves
    run before)."""
    gain = np.full((linear.B.shape[1], linear.A.shape[0]), 1e-3)
    closed = dataclasses.replace(linear, A=linear.A - linear.B @ gain)
    assert closed.second_order_form() is None
    part = tc.modal_analysis(closed, lowest=LOWEST)
    open_loop = tc.modal_analysis(linear, lowest=LOWEST)
    moved = max(np.min(np.abs(open_loop.eigenvalues - v)) / abs(v) for v in part.eigenvalues)
    assert moved > 1e-7
    full = np.linalg.eigvals(closed.A) / closed.orbital_rate
    for value in part.eigenvalues:
        assert np.min(np.abs(full - value)) <= AGREEMENT * abs(value)


def test_the_command_line_lists_the_lowest(capsys):
    assert cli.main(["modes", "--lowest", "4", "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["modes"]) == 4


@pytest.mark.parametrize("lowest", [0, 10**6, 2.5])
def test_a_bad_count_is_named(linear, lowest):
    with pytest.raises(tc.InputError) as error:
        tc.modal_analysis(linear, lowest=lowest)
    assert error.value.field == "lowest"


@pytest.mark.slow
def test_the_lowest_50_of_201_bodies_are_the_dense_ones():
    """The 201-body probe (2,000 states; the dense decomposition takes ~9 s): measured 5.5e-11."""
    lin = tc.linearize(tc.Model(tc.presets.table2_two_body(1, segments=200)))
    _agree(tc.modal_analysis(lin, lowest=50), tc.modal_analysis(lin))
