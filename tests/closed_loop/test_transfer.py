"""TECS's elevator transfer (issue: the crawler of TECS): the constant-speed law, the optimal law
replayed in the full flexible model, the transfer LQR, and the Coriolis tilt of the chain.

The scenario runs are those of the baselines (``tests/closed_loop/baselines.json``), cached.
"""

from functools import cache

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.cases.circular import SCENARIOS, TRANSFER_BODY, TRANSFER_LAW, optimal_tecs_transfer, transfer_replay
from tethercontrol.cli import main
from tethercontrol.sim.tilt import chain_tilt, quasi_static_tilt
from tethercontrol.system.profiles import ConstantSpeed, PaperEq32

TETHERS = (1, 2, 3)


@cache
def scenario(name):
    return SCENARIOS[name]()


@cache
def undisturbed(law):
    """TECS from its equilibrium with body 3 moved by ``law``, over the transfer and one orbit."""
    return transfer_replay(law)


def residual(result: tc.SimulationResult, tether: int) -> float:
    """max |theta_j| [rad] after the transfer has ended (the last orbit of the run)."""
    after = result.t > TRANSFER_LAW.duration
    return float(np.abs(result[f"theta_{tether}"][after]).max())


def test_constant_speed_law_is_c2_with_the_least_peak_rate_and_eq32_at_half_ramps():
    law = ConstantSpeed(final_length=9.0e3, duration=5600.0, ramp=560.0, start=100.0)
    t = np.linspace(0.0, 6000.0, 60001)
    length, rate, acceleration = law.evaluate(t, 1.0e3)
    assert length[0] == pytest.approx(1.0e3, abs=1e-9) and length[-1] == pytest.approx(9.0e3, rel=1e-14)
    assert rate.max() == pytest.approx(8.0e3 / (5600.0 - 560.0), rel=1e-12)
    # C2: rate and acceleration continuous (steps of O(dt) at most) and zero at both ends of the motion.
    dt = t[1] - t[0]
    assert np.abs(np.diff(rate)).max() < 2.0 * np.abs(acceleration).max() * dt
    assert np.abs(np.diff(acceleration)).max() < 2.0 * (np.pi / 560.0) * np.abs(acceleration).max() * dt
    for edge in (100.0, 5700.0):
        near = np.abs(t - edge) < 0.5 * dt
        assert np.abs(rate[near]).max() < 1e-9 and np.abs(acceleration[near]).max() < 1e-12
    # The rate is the derivative of the length (trapezoid of the exact rate, O(dt^2)).
    integrated = 1.0e3 + np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * dt)])
    np.testing.assert_allclose(integrated, length, atol=1e-4)
    half = ConstantSpeed(final_length=9.0e3, duration=5600.0, ramp=2800.0)
    for got, expected in zip(half.evaluate(t, 1.0e3), PaperEq32(9.0e3, 5600.0).evaluate(t, 1.0e3), strict=True):
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-10)


def test_transfer_lqr_holds_the_librations_on_the_nominal_transfer():
    """From 0.02 rad in-plane librations of every tether. Over the last quarter of the transfer the
    LQR (drive force and reel 1) has brought every tether's libration to within half of the open
    loop's deviation from the nominal transfer (measured 0.03, 0.09, 0.36 of it: the closed loop's
    slowest in-plane pole is ~0.07 Omega, tether 3's libration the least reachable), and one half
    orbit after arrival leaves at most a quarter of the open-loop residual (measured 0.03 to 0.17).
    The crawler arrives and every tension stays positive."""
    open_loop = scenario("tecs_transfer_open_loop").result
    closed_scenario = scenario("tecs_transfer_lqr")
    closed, nominal = closed_scenario.result, closed_scenario.controller.nominal
    for result in (open_loop, closed):
        assert result.status == "completed" and result.tension_min.min() > 0.0
    late = (closed.t >= 0.75 * TRANSFER_LAW.duration) & (closed.t <= TRANSFER_LAW.duration)

    def deviation(result, j):
        reference = np.interp(result.t[late], nominal.t, nominal[f"theta_{j}"])
        return np.abs(result[f"theta_{j}"][late] - reference).max()

    held = [deviation(closed, j) / deviation(open_loop, j) for j in TETHERS]
    rest = closed.t > closed.t[-1] - np.pi / closed.system.orbit.mean_motion
    settled = [np.abs(closed[f"theta_{j}"][rest]).max() / np.abs(open_loop[f"theta_{j}"][rest]).max() for j in TETHERS]
    print("LQR / open loop: deviation late in the transfer", np.round(held, 3), "residual", np.round(settled, 3))
    assert max(held) <= 0.5 and max(settled) <= 0.25
    # The reference stops at 8 km; the crawler coordinate tracks it to within 1 m (0.0125 %) at rest.
    assert abs(closed[f"crawler_{TRANSFER_BODY}"][-1] - TRANSFER_LAW.final_length) < 1.0


def test_coriolis_tilt_follows_the_quasi_static_estimate_while_cruising():
    """While the crawler cruises (between the ramps), the chain's tilt averages the quasi-static
    -I'/(3 Omega I): the ramps start an in-plane libration of the chain around it, whose amplitude
    (~0.003 rad, measured) averages out over the cruise (~1 libration period of 0.58 orbit), so the
    means agree within 15 % (the estimate, first order in I'/(Omega I) ~ 0.03, neglects the rate and
    acceleration of the tilt)."""
    run = undisturbed(TRANSFER_LAW)
    tilt, inertia = chain_tilt(run)
    estimate = quasi_static_tilt(run.t, inertia, run.system.orbit.mean_motion)
    cruise = (run.t >= TRANSFER_LAW.ramp) & (run.t <= TRANSFER_LAW.duration - TRANSFER_LAW.ramp)
    print(f"mean tilt while cruising {tilt[cruise].mean():.5f} rad, quasi-static {estimate[cruise].mean():.5f} rad")
    assert estimate[cruise].mean() < 0.0  # an outward climb lags behind (towards -Y_c)
    assert tilt[cruise].mean() == pytest.approx(estimate[cruise].mean(), rel=0.15)


@pytest.mark.slow
def test_optimal_transfer_leaves_a_tenth_of_the_constant_speed_residual():
    """The optimal law s(t) (rigid reduced OCP) replayed in the full flexible model: the residual
    libration of every tether at most 1/10 of the constant-speed law's at the same duration; the
    crawler brakes throughout (drive force along +s negative: it rides up, where the gravity gradient
    pulls it outwards, and never needs a push) and every tension stays positive."""
    solution = optimal_tecs_transfer()
    optimal = undisturbed(solution.profile())
    constant = undisturbed(TRANSFER_LAW)
    ratios = [residual(optimal, j) / residual(constant, j) for j in TETHERS]
    print(f"{solution.status} after {solution.iterations} iterations; residual optimal / constant:", np.round(ratios, 4))
    assert max(ratios) <= 0.1
    drive = optimal[f"drive_{TRANSFER_BODY}"]
    assert drive.max() < 0.0 and solution.drive.max() < 0.0
    assert optimal.tension_min.min() > 0.0 and solution.tensions.min() > 0.0


THREE_BODIES = """
name = "three bodies, the middle one climbs"
[orbit]
radius = 7000.0e3
[[bodies]]
mass = 1.0e4
[[bodies]]
mass = 2.0e3
[[bodies]]
mass = 5.0e3
[[tethers]]
length = 1.0e3
density = 5.0e-3
axial_stiffness = 6.0e4
modes = { longitudinal = 0, in_plane = 0, out_of_plane = 0 }
[[tethers]]
length = 4.0e3
density = 5.0e-3
axial_stiffness = 6.0e4
modes = { longitudinal = 0, in_plane = 0, out_of_plane = 0 }
"""


def test_cli_writes_a_transfer_that_replays_as_a_crawler_table(tmp_path, capsys):
    """``optimize-transfer`` writes t, s, s_dot, ... and the predicted drive force; the CSV is the
    crawler's ``kind = "table"`` law: s reaches the distance at rest, and the crawler's tethers follow."""
    system, out = tmp_path / "three.toml", tmp_path / "transfer.csv"
    system.write_text(THREE_BODIES)
    argv = ["optimize-transfer", str(system), "--crawler", "2", "--distance", "2500", "--duration", "3000"]
    options = ["--intervals", "8", "--tension-floor", "1.0", "--out", str(out), "--no-progress"]
    assert main([*argv, *options]) == 0, capsys.readouterr().err
    header = out.read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "s", "s_dot", "s_ddot"] and "predicted_drive_2" in header
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    assert table[-1, 1] == pytest.approx(2500.0, abs=1e-6) and table[-1, 2] == pytest.approx(0.0, abs=1e-9)
    replay = tc.loads_system(THREE_BODIES + f'[[crawlers]]\nbody = 2\nprofile = {{ kind = "table", file = "{out}" }}\n')
    below, above = (tether.profile for tether in replay.tethers)
    assert below.max_length == pytest.approx(3.5e3) and above.length_range(4.0e3)[0] == pytest.approx(1.5e3)


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda s: tc.controllers.optimal_transfer(s, ["tension_1"], distance=8e3, duration=5600.0), r"inputs: .*drive_2"),
        (
            lambda s: tc.controllers.optimal_transfer(s, ["drive_3"], distance=9e3, duration=5600.0),
            r"distance: .*\(-1000, 9000\)",
        ),
        (lambda s: tc.controllers.optimal_transfer(s, ["drive_3"], distance=0.0, duration=5600.0), r"distance: must be nonzero"),
        (lambda s: tc.controllers.optimal_transfer(s, ["drive_3"], distance=8e3, duration=-1.0), r"duration: must be positive"),
        (lambda s: tc.controllers.transfer_lqr(s, ["tension_1"], profile=TRANSFER_LAW), r"inputs: .*one crawler drive"),
        (lambda s: tc.controllers.transfer_lqr(s, ["drive_3"], profile=TRANSFER_LAW, stations=1), r"stations, knots"),
        (
            lambda s: tc.controllers.transfer_lqr(s, ["drive_3"], profile=ConstantSpeed(9.5e3, 5600.0, 560.0)),
            r"profile \(as tethers\[3\]'s law\)\.final_length",
        ),
    ],
)
def test_bad_transfer_requests_name_the_argument(build, message):
    with pytest.raises((ValueError, tc.SystemDefinitionError), match=message):
        build(tc.presets.tecs(initial=None))
