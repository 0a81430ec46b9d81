"""A body held at the centre of mass (infinite mass: the paper's Table 2 cases 2-3) on the bead
truth model (tethercontrol.truth.chain.body_masses): its node weighs HELD times the rest of the
system. The beads' librations about it carry exact gravity's octupole term, its string harmonics
converge to the paper's table, and a sampled loop around a held middle body runs as around a very
heavy one. Tolerances stated next to the measured values."""

import dataclasses
import math

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.truth.chain import HELD, bead_chain, body_masses
from tethercontrol.truth.crosscheck import crosscheck


def kind_frequencies(modes: list[dict], kind: str, count: int = 1) -> list[float]:
    return [mode["frequency_ratio"] for mode in modes if mode["kind"] == kind][:count]


@pytest.fixture(scope="module")
def table2_case2():
    """Table 2 case 2 (20 km of 5.76 kg/km from a held body to 576 kg, R = 6657 km), the design
    model with four transverse modes a plane, and its cross-check at K = 16 and 32."""
    system = tc.presets.table2_two_body(case=2, segments=1, modes=tc.Modes(1, 4, 4))
    return system, crosscheck(system, beads=(16, 32)).to_dict()


def test_a_held_bodys_node_is_the_centre_of_mass():
    """Its node mass is HELD (1e20) times the rest of the system's, so the nodes' centre of mass is
    its node to 1e-20 of the tether's length and the tether moves it by 1e-20 of the other end."""
    system = tc.presets.table2_two_body(case=2, segments=1)
    rest = 576.0 + 5.76e-3 * 2.0e4
    assert body_masses(system)[0] == HELD * rest
    chain = bead_chain(system, 4)
    assert chain.masses[0] == HELD * rest + 0.5 * chain.masses[1]
    assert math.isfinite(chain.masses.sum())


def test_the_librations_about_a_held_body_carry_exact_gravitys_octupole(table2_case2):
    """The beads' libration frequencies lie below the design model's by exact gravity's octupole
    term (docs/truth-model.md, "Closed-form limits"): -J/(R I) in plane and -(3/4) J/(R I) out of
    plane, with I and J the second and third moments about the held body (the centre of mass), for
    the uniform tether and the end mass J/(R I) = (l/R)(m2 + rho l/4)/(m2 + rho l/3) = 2.96e-3. At K =
    16 and 32 the offsets are that to 2 % of the offset (measured 0.32 % and 0.36 %)."""
    system, check = table2_case2
    tether, m2, radius = system.tethers[0], system.bodies[1].mass, system.orbit.radius
    length, rho = tether.length, tether.density
    ratio = length * (m2 + rho * length / 4.0) / (radius * (m2 + rho * length / 3.0))
    design = check["assumed_modes"]["modes"]
    for beads in check["beads"]:
        for kind, factor in (("in-plane libration", 1.0), ("out-of-plane libration", 0.75)):
            offset = kind_frequencies(beads["modes"], kind)[0] / kind_frequencies(design, kind)[0] - 1.0
            assert abs(offset / (-factor * ratio) - 1.0) < 0.02, (beads["per_tether"], kind)


def test_the_string_harmonics_about_a_held_body_converge_to_the_papers_table(table2_case2):
    """The first three in-plane transverse frequencies (over the orbital rate) converge at second
    order in K (for each, the change from K = 8 to 16 is 3.5 times that from 16 to 32; Richardson's
    extrapolation from 16 and 32 takes the error as (K + 1)^-2) to within 0.5 % of the paper's
    Table 2 ("present": 12.777, 25.245, 37.795; measured 0.16 %, 0.21 %, 0.27 % below, of the
    size of exact gravity's first-order term l/R = 3.0e-3 that the paper's model leaves out)."""
    _, check = table2_case2
    k16, k32 = (kind_frequencies(b["modes"], "in-plane transverse", 3) for b in check["beads"])
    for coarse, fine, paper in zip(k16, k32, (12.777, 25.245, 37.795), strict=True):
        assert coarse < fine < paper  # from below
        assert abs((fine + (fine - coarse) / 3.0) / paper - 1.0) < 5e-3


def test_a_sampled_loop_around_a_held_middle_body_runs_as_around_a_heavy_one():
    """500 kg, a held body and 400 kg on 5 and 4 km (5 kg/km, EA 2e5 N, R = 7000 km), the sampled
    LQR on thrust_3_y/z (T = 10 s) from theta_2 = 0.02 over 3000 s: on 4 beads per tether theta_2
    follows the design loop within 2e-5 rad (measured 9.05e-6; with the middle body 1e7 kg instead,
    9.14e-6). The beads' design state weighs the held node as the rest of the system: at its own
    mass the least-squares fit lost the other nodes' rows (6.4e-4 rad)."""
    system = tc.chain([500.0, math.inf, 400.0], [5000.0, 4000.0], 5e-3, 2e5, tc.Orbit(radius=7000e3))
    lqr = tc.controllers.lqr(tc.linearize(system), ["thrust_3_y", "thrust_3_z"], sample_time=10.0)
    times = np.linspace(0.0, 3000.0, 61)
    start = {"theta_2": 0.02}
    design = tc.simulate(system, 3000.0, initial=start, controller=lqr, t_eval=times, progress=False)
    beads = tc.simulate(system, 3000.0, initial=start, controller=lqr, t_eval=times, truth="beads", beads=4)
    assert np.max(np.abs(beads["theta_2"] - design["theta_2"])) < 2e-5
    assert abs(beads["theta_2"][-1]) < 0.1 * start["theta_2"]


@pytest.mark.parametrize("case", [2, 3])
def test_the_beads_continuum_string_harmonics_side_with_the_design_model_not_the_table(case):
    """Table 2's held cases, where the design model's string harmonics lie below the paper's by a gap
    growing with n (docs/validation.md): the bead model, an independent discretisation, converged in
    K (Richardson on (K + 1)^-2 from K = 32 and 48) and with exact gravity's first-order term taken out
    (the orbit radius at 4 and 16 times the paper's, extrapolated linearly in l/R to 0, the
    quadrupole gravity of Eq. (12)), gives n = 1..4 within 5e-4 of the 20-segment design model
    (measured at most 2.5e-4 and 2.7e-4 for cases 2 and 3, at n = 4, where the design model's 20 and
    40 segments differ by 3.4e-4) and below the paper for n = 3, 4 by more than 6e-4 (measured
    -9.3e-4 and -1.29e-3 in case 2, -7.2e-4 and -8.4e-4 in case 3)."""
    base = tc.presets.table2_two_body(case=case, segments=1, modes=tc.Modes(1, 4, 4))
    limits = {}
    for scale in (4, 16):
        system = dataclasses.replace(base, orbit=dataclasses.replace(base.orbit, radius=scale * base.orbit.radius))
        check = crosscheck(system, beads=(32, 48)).to_dict()
        coarse, fine = (np.array(kind_frequencies(b["modes"], "in-plane transverse", 4)) for b in check["beads"])
        limits[scale] = fine + (fine - coarse) * 33**2 / (49**2 - 33**2)
    quadrupole = (16.0 * limits[16] - 4.0 * limits[4]) / 12.0  # A l/R + B at l/R -> 0
    segmented = tc.linearize(tc.Model(tc.presets.table2_two_body(case, segments=20)))
    in_plane = [m.frequency_ratio for m in tc.modal_analysis(segmented) if m.kind == "in-plane libration"]
    design = np.array(in_plane[1:5])  # the segments' librations: the string harmonics n = 1..4
    paper = list(tc.presets.paper_tables()["table2_two_body_in_plane"]["cases"].values())[case - 1]["present"][1:5]
    assert np.max(np.abs(quadrupole / design - 1.0)) < 5e-4
    assert np.all(quadrupole[2:] / np.array(paper[2:]) - 1.0 < -6e-4)
