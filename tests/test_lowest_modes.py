"""``modal_analysis(lin, lowest=K)`` (``tethercontrol modes --lowest K``): the K modes nearest zero by
shift-invert ARPACK agree with the dense decomposition's, eigenvalues to 1e-9 relative (measured
4e-12 on TECS and 1e-11 on the 21-body probe), with the same kinds and tethers."""

import json

import pytest

import tethercontrol as tc
from tethercontrol import cli

LOWEST = 10


@pytest.fixture(scope="module", params=["tecs", "probe"])
def linear(request):
    system = tc.presets.tecs(initial=None) if request.param == "tecs" else tc.presets.table2_two_body(1, segments=20)
    return tc.linearize(tc.Model(system))


def test_the_lowest_modes_are_the_dense_ones(linear):
    full = tc.modal_analysis(linear)
    part = tc.modal_analysis(linear, lowest=LOWEST)
    assert len(part) == LOWEST
    nearest = sorted(full, key=lambda m: abs(m.eigenvalue))[:LOWEST]
    assert {round(abs(m.eigenvalue), 6) for m in nearest} == {round(abs(m.eigenvalue), 6) for m in part}
    for mode in part:
        twin = min(full, key=lambda f: abs(f.eigenvalue - mode.eigenvalue))
        assert abs(mode.eigenvalue - twin.eigenvalue) <= 1e-9 * abs(twin.eigenvalue)
        assert (mode.kind, mode.tether) == (twin.kind, twin.tether)
        assert mode.controllable == twin.controllable


def test_the_command_line_lists_the_lowest(capsys):
    assert cli.main(["modes", "--lowest", "4", "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["modes"]) == 4


@pytest.mark.parametrize("lowest", [0, 10**6, 2.5])
def test_a_bad_count_is_named(linear, lowest):
    with pytest.raises(tc.InputError) as error:
        tc.modal_analysis(linear, lowest=lowest)
    assert error.value.field == "lowest"
