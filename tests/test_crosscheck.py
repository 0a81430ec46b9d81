"""The cross-check of the design model against the bead truth model (tethercontrol.truth.crosscheck,
``tethercontrol crosscheck``) on a soft dumbbell: the JSON's shape, and the libration frequencies of
the two models against each other through an independent closed form, the octupole term of exact
gravity that the design model drops (docs/truth-model.md, Closed-form limits): beads / design - 1 =
-J/(R I) in plane and -(3/4) J/(R I) out of plane; what is left is the discretisation error."""

import json
import math

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol import cli
from tethercontrol.truth import bead_chain
from tethercontrol.truth.crosscheck import SMALL_LIBRATION, crosscheck, rerun_beads

RADIUS = 7000e3
DUMBBELL = """name = "soft dumbbell"
[orbit]
semi_major_axis = 7.0e6
eccentricity = 0.0
[[bodies]]
mass = 1000.0
[[bodies]]
mass = 500.0
[[tethers]]
length = 2000.0
density = 1.0e-3
axial_stiffness = 1.0e3
"""
QUARTER_ORBIT = 0.5 * math.pi / math.sqrt(tc.Orbit(radius=RADIUS).mu / RADIUS**3)


def dumbbell(tmp_path, extra: str = ""):
    path = tmp_path / "dumbbell.toml"
    path.write_text(DUMBBELL + extra)
    return path


def octupole_offset(system) -> float:
    """J / (R I) of the straight chain: the bodies and the tether (as 64 beads) at their signed
    distances s from the centre of mass along the chord."""
    chain = bead_chain(system, 64)
    x = np.linspace(0.0, system.tethers[0].length, chain.n_nodes)
    s = x - chain.masses @ x / chain.masses.sum()
    return float(chain.masses @ s**3 / (RADIUS * (chain.masses @ s**2)))


def test_libration_frequencies_agree_within_the_octupole_term_and_discretisation(tmp_path):
    """Soft dumbbell (1000 and 500 kg, 2 km): the octupole offset is -9.52e-5 in plane and -7.14e-5
    out of plane. The remainder beads / design - 1 - offset is the discretisation (and the elastic
    coupling): measured 1.8e-7 at K = 2 and 6.6e-8 at K = 4 in plane, 2.0e-8 and 1.7e-8 out of plane;
    tolerance 1e-6 (docs/truth-model.md, Cross-check)."""
    system = tc.load_system(dumbbell(tmp_path))
    result = crosscheck(system, [2, 4])
    offset = octupole_offset(system)
    pairs = {(p["kind"], p["tether"], p["order"]): p for p in result.pairs}
    in_plane, out_of_plane = pairs["in-plane libration", 1, 1], pairs["out-of-plane libration", 1, 1]
    for k in range(2):
        assert abs(in_plane["difference"][k] + offset) < 1e-6
        assert abs(out_of_plane["difference"][k] + 0.75 * offset) < 1e-6
    # The design ratios are the modal analysis's; the bead ratios those of each table.
    assert in_plane["design"] == pytest.approx(result.design.of_kind("in-plane libration")[0].frequency_ratio, rel=1e-15)
    assert in_plane["beads"][1] == result.beads[1].modes.of_kind("in-plane libration")[0].frequency_ratio
    # Longitudinal: the beads converge at second order from below, to within 1e-6 of the Ritz value.
    axial = pairs["longitudinal", 1, 1]
    assert axial["difference"][0] < axial["difference"][1] < 0.0
    assert abs(axial["extrapolated_difference"]) < 1e-6


def test_crosscheck_json_shape_and_histories(tmp_path, capsys):
    path = dumbbell(tmp_path)
    figure = tmp_path / "cc.png"
    status = cli.main(
        ["crosscheck", str(path), "--beads", "3", "--duration", f"{QUARTER_ORBIT:.6f}", "--json", "--plot", str(figure)]
    )
    captured = capsys.readouterr()
    assert status == 0, captured.err
    payload = json.loads(captured.out)
    assert set(payload) >= {"system", "assumed_modes", "beads", "pairs", "histories"}
    assert payload["system"] == "soft dumbbell"
    keys = {"index", "real", "imag", "frequency_ratio", "damping_ratio", "kind", "tether"}
    assert keys <= set(payload["assumed_modes"]["modes"][0])
    assert payload["beads"]["per_tether"] == 3 and keys <= set(payload["beads"]["modes"][0])
    # 3 beads: 4 longitudinal and 3 transverse per plane, one libration per plane (one row per pair).
    assert len(payload["beads"]["modes"]) == 2 + 4 + 3 + 3
    h = payload["histories"]
    assert h["initial"] == {"theta_1": SMALL_LIBRATION}  # the file has no [initial]
    assert h["status"] == {"design": "completed", "beads": "completed"}
    assert h["t"][-1] == pytest.approx(QUARTER_ORBIT, rel=1e-9)
    # The largest differences are those of the listed histories (an independent recomputation).
    for name, worst in h["largest_difference"].items():
        gap = np.abs(np.array(h["beads"][name]) - np.array(h["design"][name]))
        assert worst["value"] == pytest.approx(gap.max(), rel=1e-12, abs=1e-300)
    # From 0.01 rad, a quarter orbit: theta_1 within 1e-5 rad (measured 1.9e-6 at K = 4), stretch within 5 mm.
    assert h["largest_difference"]["theta_1"]["value"] < 1e-5
    assert h["largest_difference"]["stretch_1"]["value"] < 5e-3
    assert figure.stat().st_size > 0


def test_several_k_give_a_list(tmp_path, capsys):
    assert cli.main(["crosscheck", str(dumbbell(tmp_path)), "--beads", "1", "2", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert [b["per_tether"] for b in payload["beads"]] == [1, 2] and payload["histories"] is None
    assert all(len(p["beads"]) == 2 for p in payload["pairs"])


@pytest.mark.parametrize(
    ("arguments", "named"),
    [
        (["--beads", "0"], "--beads"),
        (["--beads", "2.5"], "--beads"),
        (["--plot", "/proc/nope/fig.png"], "--plot"),
        (["--plot", "fig.nothing"], "--plot"),
        (["--duration", "-1"], "--duration"),
    ],
)
def test_bad_flags_exit_2_naming_the_flag(tmp_path, capsys, arguments, named):
    status = cli.main(["crosscheck", str(dumbbell(tmp_path)), *arguments])
    err = capsys.readouterr().err
    assert status == cli.EXIT_BAD_INPUT and named in err and len(err.strip().splitlines()) == 1


def test_a_system_the_bead_model_refuses_exits_2_naming_the_key(tmp_path, capsys):
    elliptic = dumbbell(tmp_path).read_text().replace("eccentricity = 0.0", "eccentricity = 0.05")
    path = tmp_path / "elliptic.toml"
    path.write_text(elliptic)
    massless = tmp_path / "massless.toml"
    massless.write_text(
        DUMBBELL.replace("density = 1.0e-3", "density = 0.0\nmodes = { longitudinal = 0, in_plane = 0, out_of_plane = 0 }")
    )
    for file, key in ((path, "orbit.eccentricity"), (massless, "tethers[1].density")):
        status = cli.main(["crosscheck", str(file), "--beads", "2"])
        err = capsys.readouterr().err
        assert status == cli.EXIT_BAD_INPUT and key in err and len(err.strip().splitlines()) == 1, err


def test_slack_message_points_to_the_bead_model_and_its_command_runs(tmp_path, capsys):
    """Compressed by 50 m at t = 0 (static stretch 4.7 m), the dumbbell goes slack at once: simulate
    exits 3 and names the crosscheck command, which runs both models; the beads go through the slack
    phase to the end."""
    path = dumbbell(tmp_path, "[initial]\nxi = [[-50.0]]\n")
    status = cli.main(["simulate", str(path), "--duration", "600", "--no-progress"])
    err = capsys.readouterr().err
    assert status == cli.EXIT_SLACK
    hint = err.split("tethercontrol crosscheck ")[1].splitlines()[0].split()
    assert hint[0] == str(path) and hint[1] == "--beads" and hint[3:5] == ["--duration", "600"]
    assert int(hint[2]) == rerun_beads(tc.load_system(path), 600.0) >= 1
    assert cli.main(["crosscheck", *hint, "--json"]) == 0
    h = json.loads(capsys.readouterr().out)["histories"]
    assert h["status"] == {"design": "slack", "beads": "completed"}
    assert h["initial"] == {"xi_1_1": -50.0}
    assert h["t"][-1] == pytest.approx(600.0) and len(h["beads"]["stretch_1"]) == len(h["t"]) > len(h["design"]["stretch_1"])
    assert h["snap_loads"] and min(h["beads"]["stretch_1"]) < 0.0  # slack (chord shorter than l), then retightened


def test_rerun_beads_fits_the_resolution_guard_and_refuses_what_the_beads_refuse():
    from tethercontrol.truth.result import check_axial_resolution

    system = tc.presets.tecs(initial=None)
    for duration in (100.0, 1e5, 1e6):
        k = rerun_beads(system, duration)
        if k is None:  # even one bead is too stiff for it
            with pytest.raises(tc.errors.InputError):
                check_axial_resolution(bead_chain(system, 1), duration)
            continue
        check_axial_resolution(bead_chain(system, k), duration)  # accepted
        if k < 10:
            with pytest.raises(tc.errors.InputError):
                check_axial_resolution(bead_chain(system, k + 2), duration)
    assert rerun_beads(tc.presets.tecs_reeled(initial=None), 100.0) >= 1  # its reels run on the beads
    massless = tc.chain([1000.0, 500.0], [2000.0], 0.0, 1e3, tc.Orbit(radius=7e6), modes=tc.Modes(0, 0, 0))
    assert rerun_beads(massless, 100.0) is None  # no tether mass to put on beads


def test_three_body_chain_pairs_every_design_mode_and_librations_converge():
    """1000, 300 and 500 kg on 2 km and 1.5 km: every design mode finds its bead partner of the same
    kind and tether; the four librations differ by less than l_total / R = 5e-4 (the size of exact
    gravity's first-order term, whose dumbbell form J / (R I) is below max |s| / R; measured 1.1e-4
    at K = 4, and 1.8e-4 at K = 2 for the upper in-plane pair, which shrinks with K: discretisation);
    the longitudinal pairs extrapolate (second order) to within 2e-6 of the Ritz values (measured
    2.7e-7 and 1.1e-6)."""
    system = tc.chain([1000.0, 300.0, 500.0], [2000.0, 1500.0], 1e-3, 1e3, tc.Orbit(radius=RADIUS))
    result = crosscheck(system, [2, 4])
    assert len(result.pairs) == len([m for m in result.design if m.eigenvalue.imag >= 0.0])
    assert all(None not in pair["beads"] for pair in result.pairs)
    librations = [p for p in result.pairs if p["kind"].endswith("libration")]
    assert len(librations) == 4
    for pair in librations:
        assert abs(pair["difference"][1]) < 3500.0 / RADIUS
        assert abs(pair["difference"][1]) <= abs(pair["difference"][0]) + 1e-7
    for pair in (p for p in result.pairs if p["kind"] == "longitudinal"):
        assert abs(pair["extrapolated_difference"]) < 2e-6
