"""Mode kinds: participation fractions by kind, and kinds assigned so that every kind gets as many
modes as it has degrees of freedom (tethercontrol/analysis/mode_kinds.py)."""

import json
from collections import Counter

import numpy as np
import pytest
import scipy.optimize

import tethercontrol as tc
from tethercontrol import cli
from tethercontrol.analysis import mode_kinds as kinds

ORBIT = tc.Orbit(radius=6.9e6)
IN_PLANE = "in-plane libration"
LONGITUDINAL = "longitudinal"


def _bead_chain(axial_stiffness: float) -> tc.TetheredSystem:
    """A 10 kg bead between a 1e4 kg and a 1e3 kg body on two 5 km tethers: the bead's in-plane
    libration (~28.6 Omega) hardly depends on EA, the heavy end's longitudinal mode rises through it
    as EA grows."""
    return tc.chain([1.0e4, 10.0, 1.0e3], [5.0e3, 5.0e3], 1.0e-3, axial_stiffness, ORBIT, tc.Modes(1, 1, 1))


def _modes(system: tc.TetheredSystem) -> tc.ModalResult:
    return tc.modal_analysis(tc.linearize(tc.Model(system)))


def _in_plane(modes) -> list:
    """Modes with no out-of-plane motion at all (the planes decouple at the equilibrium): a fact
    about the eigenvectors, independent of the kind assignment."""
    out_of_plane = ("out-of-plane libration", "out-of-plane transverse")
    return [m for m in modes if sum(m.participation[k] for k in out_of_plane) < 1e-12]


def _closest_in_plane_pair(modes) -> tuple[list, float]:
    """The two in-plane modes closest in frequency, and their relative gap."""
    ordered = sorted(_in_plane(modes), key=lambda m: m.frequency_ratio)
    frequencies = np.array([m.frequency_ratio for m in ordered])
    gaps = np.diff(frequencies) / frequencies[1:]
    k = int(np.argmin(gaps))
    return ordered[k : k + 2], float(gaps[k])


@pytest.fixture(scope="module")
def near_degenerate():
    """EA where the libration and the longitudinal mode come closest (minimised, not hand-tuned)."""
    search = scipy.optimize.minimize_scalar(
        lambda ea: _closest_in_plane_pair(_modes(_bead_chain(ea)))[1], bounds=(8.0e3, 1.1e4), method="bounded"
    )
    return _modes(_bead_chain(search.x))


def test_near_degenerate_libration_and_longitudinal_keep_n_minus_1_librations(near_degenerate):
    modes = near_degenerate
    pair, gap = _closest_in_plane_pair(modes)
    assert gap < 0.01  # within 1 % (the minimum found is ~1e-5)
    # The largest share alone would call both members librations (N = 3 in-plane librations):
    assert all(max(m.participation, key=m.participation.get) == IN_PLANE for m in pair)
    # The assignment gives the 3-body chain its N - 1 = 2 librations, and the pair one of each kind.
    counts = Counter(m.kind for m in modes)
    assert counts[IN_PLANE] == 2 and counts["out-of-plane libration"] == 2
    assert counts[LONGITUDINAL] == 2 and counts["in-plane transverse"] == 2 and counts["out-of-plane transverse"] == 2
    assert sorted(m.kind for m in pair) == [IN_PLANE, LONGITUDINAL]


def test_participation_covers_the_vocabulary_and_sums_to_one(tecs_model, tecs_equilibrium):
    modes = tc.modal_analysis(tc.linearize(tecs_model, tecs_equilibrium))
    for mode in modes:
        assert list(mode.participation) == list(kinds.VOCABULARY)
        assert sum(mode.participation.values()) == pytest.approx(1.0, abs=1e-12)
        assert all(share >= 0.0 for share in mode.participation.values())
    counts = Counter(m.kind for m in modes)
    assert counts == Counter({k: v for k, v in kinds.degrees_of_freedom(tecs_model.coordinates).items() if v})


def test_real_modes_count_half_a_degree_of_freedom():
    """Reels at constant tension: each free length gives a real pair +-lambda, both listed, so the
    three lengths take six real modes and the librations keep their three."""
    modes = _modes(tc.presets.tecs_reeled(initial=None))
    lengths = modes.of_kind("length")
    assert len(lengths) == 6 and all(m.eigenvalue.imag == 0.0 for m in lengths)
    assert sorted(m.eigenvalue.real for m in lengths) == pytest.approx(sorted(-m.eigenvalue.real for m in lengths))
    assert len(modes.of_kind(IN_PLANE)) == 3


def test_assignment_trades_the_largest_shares_for_the_right_counts():
    """Two modes leaning to libration for one libration DOF: the one with the larger libration share
    keeps it, the other becomes longitudinal; a real mode takes half a DOF."""
    shares = [
        {IN_PLANE: 0.9, LONGITUDINAL: 0.1, "length": 0.0},
        {IN_PLANE: 0.6, LONGITUDINAL: 0.4, "length": 0.0},
        {IN_PLANE: 0.0, LONGITUDINAL: 0.0, "length": 1.0},
        {IN_PLANE: 0.0, LONGITUDINAL: 0.0, "length": 1.0},
    ]
    assigned = kinds.assign(shares, [False, False, True, True], {IN_PLANE: 1, LONGITUDINAL: 1, "length": 1})
    assert assigned == [IN_PLANE, LONGITUDINAL, "length", "length"]
    with pytest.raises(ValueError, match="degrees of freedom"):
        kinds.assign(shares[:2], [False, True], {IN_PLANE: 1, LONGITUDINAL: 1})


def test_modes_json_and_table_report_participation(capsys):
    assert cli.main(["modes", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    for mode in payload["modes"]:
        assert set(mode["participation"]) == set(kinds.VOCABULARY)
        assert sum(mode["participation"].values()) == pytest.approx(1.0, abs=1e-12)
        assert mode["participation"][mode["kind"]] > 0.5  # TECS's modes are well separated
    assert cli.main(["modes"]) == 0
    table = capsys.readouterr().out.splitlines()
    assert "share" in table[1].split()
    first = table[2].split()
    assert first[4:7] == ["in-plane", "libration", f"{payload['modes'][0]['participation'][IN_PLANE]:.2f}"]
