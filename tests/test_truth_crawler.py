"""Crawlers on the bead truth model (tethercontrol.truth.crawlers): TECS's elevator moved 1 km up
its tether by Eq. (32) in 2000 s, on the beads against the design model (librations, lengths, the
crawler's signals and odometer), the crawler's node keeping its mass; a driven elevator's response
to a step of its drive in both models; and what the beads refuse.
Tolerances stated next to the measured values."""

import dataclasses

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.errors import InputError
from tethercontrol.system.profiles import PaperEq32
from tethercontrol.truth.crosscheck import crosscheck, rerun_beads

LAW = PaperEq32(final_length=1000.0, duration=2000.0)
START = {"theta_1": 0.01}
TIMES = np.linspace(0.0, 3000.0, 121)


def crawler_system() -> tc.TetheredSystem:
    """TECS (fixed tethers, from its equilibrium) with the elevator (body 3) a crawler under LAW."""
    return tc.crawling(tc.presets.tecs(initial=None), 3, LAW)


@pytest.fixture(scope="module")
def runs():
    """(design, beads K = 4, beads K = 8, design without the crawl) over 3000 s from theta_1 = 0.01."""
    system = crawler_system()
    design = tc.simulate(system, 3000.0, initial=START, t_eval=TIMES, progress=False)
    beads = {k: tc.simulate(system, 3000.0, initial=START, t_eval=TIMES, truth="beads", beads=k) for k in (4, 8)}
    still = tc.simulate(tc.presets.tecs(initial=None), 3000.0, initial=START, t_eval=TIMES, progress=False)
    return design, beads[4], beads[8], still


def test_a_prescribed_crawler_on_the_beads_follows_the_design_model(runs):
    """The crawl swings theta_2 by 0.025 rad (against the same start without it). On 4 beads per
    tether the librations follow the design model within 1.5e-4 rad (measured theta_1 8.6e-5,
    theta_2 5.0e-5, theta_3 4.1e-5; without the crawl the models differ by 8.0e-5, 1.2e-5, 1.3e-5:
    the propagated orbit and the beads). The gap does not shrink with K (2 to 16) nor with the design
    model's modes (1 to 3 per direction), as in the reeled deployment (docs/truth-model.md). The
    lengths equal the laws (the reels' rest lengths, to 1e-9 m)."""
    design, beads, _, still = runs
    assert np.max(np.abs(design["theta_2"] - still["theta_2"])) > 0.02
    for name in ("theta_1", "theta_2", "theta_3"):
        assert np.max(np.abs(beads[name] - design[name])) < 1.5e-4, name
    assert np.max(np.abs(beads.lengths - design.lengths)) < 1e-9


def test_the_crawlers_signals_on_the_beads_are_the_design_models(runs):
    """``crawler_3`` and its rate equal the design model's (the law's); the tensions on both sides
    of the crawler agree within 2 % of their 420 N (measured 2.7 and 1.3 N at K = 4, at most 1.1 %: the beads' tensions carry
    the small elastic transients of every birth and absorption); the drive that moves it (the jump
    in tension across it) swings to 45 N and its work over the run, -2.83e4 J in the design model,
    agrees within 1.5 % (measured 0.5 % at K = 4, 0.8 % at K = 8)."""
    design, beads, finer, _ = runs
    for name in ("crawler_3", "crawler_3_dot"):
        np.testing.assert_allclose(beads[name], design[name], rtol=0, atol=1e-12)
    for name in ("tension_below_3", "tension_above_3"):
        assert np.max(np.abs(beads[name] - design[name])) < 0.02 * np.max(design[name]), name
    work = {key: np.trapezoid(run["drive_power_3"], run.t) for key, run in (("design", design), (4, beads), (8, finer))}
    assert work["design"] < -2e4
    for k in (4, 8):
        assert abs(work[k] / work["design"] - 1.0) < 0.015, k


def test_the_crawlers_node_keeps_its_mass_and_the_chain_its_angular_momentum(runs):
    """The two reels on the crawler's node pass the material through it: its mass at the end is
    its mass at the start exactly, and so is the chain's; 4 beads are born below it and one is
    absorbed from above (K = 4), and the
    angular momentum drifts by 2.4e-9 at K = 4 and 1.6e-9 at K = 8 (bound 5e-9: first order in
    L0, the lumping of the mass in transit, as in the reeled deployment)."""
    _, beads, finer, _ = runs
    system = crawler_system()
    for run, k in ((beads, 4), (finer, 8)):
        start = tc.simulate(system, 1.0, initial=START, truth="beads", beads=k)
        node = run.chain.body_nodes[2]
        assert run.chain.masses[node] == start.chain.masses[node]
        assert run.chain.masses.sum() == start.chain.masses.sum()
        drift = np.max(np.abs(run["angular_momentum_z"] / run["angular_momentum_z"][0] - 1.0))
        assert drift < 5e-9, k
    assert beads["beads_out_2"][-1] > beads["beads_out_2"][0] and beads["beads_out_3"][-1] < beads["beads_out_3"][0]


def test_the_beads_read_the_crawlers_odometer():
    """A measured controller reading ``crawler_3`` (noise 0) is given the distance the crawler has
    covered, as in the design model: the readings agree to 1e-9 m over 600 s (measured 0)."""
    system = crawler_system()
    times = np.linspace(0.0, 600.0, 13)
    design, beads = (
        tc.simulate(system, 600.0, initial=START, controller=Odometer(), t_eval=times, **options)
        for options in ({"progress": False}, {"truth": "beads", "beads": 2})
    )
    assert np.max(np.abs(beads["measured_crawler_3"] - design["measured_crawler_3"])) < 1e-9
    assert design["measured_crawler_3"][-1] > 10.0


def test_a_driven_crawler_on_the_beads_answers_its_drive_as_the_design_model_does():
    """TECS with a driven elevator, its drive held at the stationkeeping equilibrium's (-19.0 N) and
    stepped by +1 N at 50 s, 600 s (T = 10 s). The response (the stepped run less the held one) on
    K = 2 and 4 beads: the crawler climbs 31.71 and 31.73 m against the design model's 31.57 m
    (bound 1.5 %, measured 0.5 %) and theta_2 moves by -3.42e-3 against -3.40e-3 rad (bound 2 %,
    measured 0.8 %). The grip holds the tension jump across the crawler at the drive to 1e-12 N
    (measured 1.4e-14) and the angular momentum drifts by 1.3e-10 and 7.8e-11 (bound 1e-9). Held
    alone, the beads' crawler drifts 2.5-3.1 m down: the design model's equilibrium drive is 0.09 N
    off the beads' own balance, and the gravity gradient along the tether is a negative stiffness."""
    system = tc.crawling(tc.presets.tecs(initial=None), 3, driven=True)
    held = tc.linearize(system).inputs[tc.Model(system).input_names.index("drive_3")]
    times = np.linspace(0.0, 600.0, 61)
    runs = {}
    for step in (0.0, 1.0):
        law = DriveStep(held, step)
        runs["design", step] = tc.simulate(system, 600.0, controller=law, t_eval=times, progress=False)
        for k in (2, 4):
            runs[k, step] = tc.simulate(system, 600.0, controller=law, t_eval=times, truth="beads", beads=k)
    climb = {key: runs[key, 1.0]["crawler_3"][-1] - runs[key, 0.0]["crawler_3"][-1] for key in ("design", 2, 4)}
    swing = {key: runs[key, 1.0]["theta_2"][-1] - runs[key, 0.0]["theta_2"][-1] for key in ("design", 2, 4)}
    assert climb["design"] > 30.0
    for k in (2, 4):
        assert abs(climb[k] / climb["design"] - 1.0) < 0.015, k
        assert abs(swing[k] / swing["design"] - 1.0) < 0.02, k
        stepped = runs[k, 1.0]
        drive = stepped.inputs[:, stepped.input_names.index("drive_3")]
        assert np.max(np.abs(stepped["drive_3"] - drive)) < 1e-12
        assert np.max(np.abs(stepped["angular_momentum_z"] / stepped["angular_momentum_z"][0] - 1.0)) < 1e-9


def test_a_driven_crawlers_drive_through_its_actuator_is_the_design_models():
    """The same drive step through a 0.01 rad/s lag limited to 0.005 N/s (the drive motor: a ramp for
    100 s, then the lag's exponential) over 300 s, K = 2: the force the grip holds (the tension jump
    across the crawler, to 1e-9 N; measured 2.8e-14) equals the design simulator's integrated
    actuator state to 1e-6 N (measured 5.3e-10) and lags the command (by 0.11 N at 300 s)."""
    system = tc.crawling(tc.presets.tecs(initial=None), 3, driven=True)
    held = tc.linearize(system).inputs[tc.Model(system).input_names.index("drive_3")]
    motor = (tc.Actuator("drive_3", 0.01, rate_limit=0.005),)
    times = np.linspace(0.0, 300.0, 31)
    options = {"controller": DriveStep(held, 1.0), "t_eval": times, "actuators": motor}
    design = tc.simulate(system, 300.0, progress=False, **options)
    beads = tc.simulate(system, 300.0, truth="beads", beads=2, **options)
    k = design.input_names.index("drive_3")
    assert np.max(np.abs(beads.inputs[:, k] - design.inputs[:, k])) < 1e-6
    np.testing.assert_allclose(beads["drive_3"], beads.inputs[:, k], rtol=0, atol=1e-9)
    assert beads["command_drive_3"][-1] - beads.inputs[-1, k] > 0.1


@pytest.mark.slow
def test_the_elevators_transfer_on_the_beads_follows_the_design_model():
    """The README's elevator transfer (examples/elevator_transfer.py, (a)): 8 km in 5600 s at
    constant speed with 560 s ramps, then an orbit at rest, on K = (4, 4, 14) beads (tether 3 shrinks
    to 1 km, above the 1.5 pieces the beads keep out). During the transfer the librations follow the
    design model within 1e-3 rad (measured 3.2e-5, 1.8e-4, 4.6e-4 of peaks 8.2e-3, 0.052, 0.063); the
    drive's work agrees within 2 % (1.0 %) and the least tension within 2 % (335 against 338 N).
    After the stop the gap grows to 2.0e-3 rad in theta_3 (bound 4e-3): the final chain's 1 km
    tether librates at 9.77 Omega in the design model, 7e-4 (bound 1.5e-3) lower on the beads
    (``crosscheck``, K = (4, 28, 4)), about 0.04 rad of phase over the orbit at rest."""
    from tethercontrol.cases.circular import TRANSFER_BODY, TRANSFER_LAW, transfer_duration

    system = tc.crawling(tc.presets.tecs(initial=None), TRANSFER_BODY, TRANSFER_LAW)
    duration = transfer_duration(system)
    times = np.linspace(0.0, duration, 121)
    design = tc.simulate(system, duration, t_eval=times, progress=False)
    beads = tc.simulate(system, duration, t_eval=times, truth="beads", beads=(4, 4, 14))
    during = times <= TRANSFER_LAW.duration
    for name in ("theta_1", "theta_2", "theta_3"):
        assert np.max(np.abs(beads[name] - design[name])[during]) < 1e-3, name
    assert np.max(np.abs(beads["theta_3"] - design["theta_3"])) < 4e-3
    work = [np.trapezoid(run["drive_power_3"], run.t) for run in (design, beads)]
    assert abs(work[1] / work[0] - 1.0) < 0.02
    assert abs(beads.tension_min.min() / design.tension_min.min() - 1.0) < 0.02
    final = dataclasses.replace(
        system,
        crawlers=(),
        tethers=tuple(dataclasses.replace(t, length=length, length_control="fixed", profile=None, alpha=None)
                      for t, length in zip(system.tethers, (10500.0, 9000.0, 1000.0), strict=True)),
    )  # fmt: skip
    check = crosscheck(final, beads=((4, 28, 4),)).to_dict()
    beads_modes = check["beads"]["modes"]  # one bead count: one table
    short = [
        [m["frequency_ratio"] for m in modes if m["kind"] == "in-plane libration" and m["tether"] == 3][0]
        for modes in (check["assumed_modes"]["modes"], beads_modes)
    ]
    assert 9.0 < short[0] < 10.5
    assert abs(short[1] / short[0] - 1.0) < 1.5e-3


def test_what_the_beads_do_not_take_of_crawlers_is_refused_naming_it():
    driven = tc.crawling(tc.presets.tecs(initial=None), 3, driven=True)
    with pytest.raises(InputError) as error:
        tc.simulate(driven, 10.0, initial={"crawler_3": 5.0}, truth="beads", beads=2)
    assert error.value.field == "initial.crawler[3]"
    with pytest.raises(InputError) as error:
        crosscheck(crawler_system(), beads=(2,), duration=10.0)
    assert error.value.field == "crawlers[1].body"  # a crawler moves the chain: no equilibrium to cross-check about
    assert rerun_beads(driven, 100.0) is not None  # a slack run is sent to the beads


class Odometer(tc.MeasuredController):
    input_names = ("thrust_3_x",)
    sample_time = 50.0
    sensors = (tc.Sensor("crawler_3"),)

    def update(self, t, y):
        return np.zeros(1)


class DriveStep(tc.SampledController):
    """The drive held at ``held`` [N], then ``step`` [N] more from 50 s."""

    input_names = ("drive_3",)
    sample_time = 10.0

    def __init__(self, held: float, step: float):
        self.held, self.step = held, step

    def compute(self, t, x):
        return np.array([self.held + (self.step if t >= 50.0 else 0.0)])
