"""Reeled (prescribed-length) tethers on the bead truth model (tethercontrol.truth.reeling and
reeled_run): births and absorptions keep mass and momentum, deployments and a retrieval follow the
design model, the lumped angular momentum converges in K, and what the reel cannot do is refused
naming the field. Tolerances stated next to the measured values."""

import dataclasses

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.errors import InputError
from tethercontrol.system.profiles import PaperEq32
from tethercontrol.truth import simulate_beads
from tethercontrol.truth.reeled_chain import ReeledChain
from tethercontrol.truth.reeled_run import reconfigure

ORBIT = tc.Orbit(radius=7000e3)
DURATION = 3500.0
TIMES = np.linspace(0.0, DURATION, 251)


def reeled(final_length: float, deployer: str = "lower", alpha: float | None = None) -> tc.TetheredSystem:
    """5000 kg and 500 kg on 1 km of 5 g/m tether, EA 5 kN, paid out (or in) to ``final_length`` by
    Eq. (32) in 3000 s (by ``deployer``, or shared as ``alpha`` of Eq. 1)."""
    base = tc.chain([5000.0, 500.0], [1000.0], 5e-3, 5e3, ORBIT)
    profile = PaperEq32(final_length=final_length, duration=3000.0)
    tether = dataclasses.replace(base.tethers[0], length_control="prescribed", profile=profile, deployer=deployer, alpha=alpha)
    return dataclasses.replace(base, tethers=(tether,))


def _momentum(chain: ReeledChain, x: np.ndarray) -> tuple[float, np.ndarray]:
    masses, _ = chain.configuration()
    n = chain.n_nodes
    return masses.sum(), masses @ x[3 * n :].reshape(n, 3)


@pytest.mark.parametrize(("final_length", "deployer"), [(3000.0, "lower"), (3000.0, "upper"), (600.0, "lower")])
def test_births_and_absorptions_keep_the_chains_mass_and_momentum(final_length, deployer):
    """At the first time the reel segment leaves [L0/2, 2 L0] (a birth paying out, an absorption
    reeling in), with random node velocities of 1 m/s: the chain's mass is the system's (to 1e-12
    relative) before and after, and its momentum is unchanged to 1e-12 of its size (measured 0 for
    the births, 3.6e-17 for the absorption: the new bead's place and velocity are the segment's, the
    absorbed bead's momentum goes where its mass goes)."""
    system = reeled(final_length, deployer)
    chain = ReeledChain(system, (4,))
    total = sum(b.mass for b in system.bodies) + system.tethers[0].density * system.tethers[0].length
    rng = np.random.default_rng(0)
    n = chain.n_nodes
    x = np.concatenate([np.linspace(0.0, 1000.0, 3 * n), rng.standard_normal(3 * n)])
    reel = chain.reels[0]
    times = np.linspace(0.0, 3000.0, 30001)
    lengths = system.tethers[0].profile.evaluate(times, 1000.0)[0] - reel.out * reel.piece
    t = float(times[np.flatnonzero((lengths < 0.5 * reel.piece) | (lengths > 2.0 * reel.piece))[0]])
    out = reel.out
    chain.update(t, x, np.zeros(0))
    mass_before, momentum_before = _momentum(chain, x)
    assert reconfigure(chain, x) == ""
    mass_after, momentum_after = _momentum(chain, x)
    assert reel.out == out + (1 if final_length > 1000.0 else -1)
    assert abs(mass_before - total) < 1e-12 * total and abs(mass_after - total) < 1e-12 * total
    assert np.max(np.abs(momentum_after - momentum_before)) < 1e-12 * np.max(np.abs(momentum_before))


@pytest.mark.parametrize(("final_length", "deployer", "beads", "bound", "tension_bound"), [
    (3000.0, "lower", 4, 1e-3, 0.08), (3000.0, "upper", 8, 1e-3, 0.25), (600.0, "lower", 4, 2e-4, 0.08),
])  # fmt: skip
def test_a_reeled_tether_on_beads_follows_the_design_model(final_length, deployer, beads, bound, tension_bound):
    """Eq. (32) from 1 km to 3 km (paid out by either body) and to 600 m (reeled in) in 3000 s, then
    500 s more, from the stationkeeping equilibrium: the Coriolis force swings theta_1 to 0.545 /
    0.542 / 0.503 rad, and the beads follow the design model within ``bound`` (measured 5.4e-4 rad
    at K = 4 paid out by body 1, 6.6e-4 at K = 8 by body 2, 7.7e-5 at K = 4 reeled in; 5.0e-4 and
    5.7e-4 at K = 16, docs/truth-model.md), and the tension at the reel within ``tension_bound`` of
    about 1 N (measured 0.040, 0.156 and 0.045 N: a bead is born moving as the paid-out material
    does, so births excite no axial wave). The unstretched length is the law's at every output, and
    the beads paid out end at 13 (from 4: 3000 m = 13 L0 + 2 L0) and 2 (600 m = 2 L0 + 1 L0)."""
    system = reeled(final_length, deployer)
    design = tc.simulate(system, DURATION, t_eval=TIMES, progress=False)
    run = simulate_beads(system, DURATION, beads, t_eval=TIMES)
    assert run.status == "completed"
    assert np.max(np.abs(design["theta_1"])) > 0.5
    assert np.max(np.abs(run["theta_1"] - design["theta_1"])) < bound
    assert np.max(np.abs(run.tension[:, 0, 0] - design.tension[:, 0, 0])) < tension_bound
    law = system.tethers[0].profile.evaluate(TIMES, 1000.0)[0]
    np.testing.assert_allclose(run.lengths[:, 0], law, rtol=1e-12)
    if beads == 4:
        assert run["beads_out_1"][-1] == (13 if final_length > 1000.0 else 2)
    assert np.all(run.tension >= 0.0)


@pytest.mark.parametrize(("final_length", "alpha", "bound"), [(3000.0, 0.5, 1e-3), (1500.0, 1.5, 3e-4)])
def test_a_law_reeled_at_both_ends_follows_the_design_model(final_length, alpha, bound):
    """Eq. (1) with alpha other than 0 or 1: body 1 pays out alpha l' and body 2 takes in (alpha - 1)
    l'. The beads reel at both ends, the two parts meeting at the middle bead (K = 4). Paid out to
    3 km by both bodies (alpha 0.5) and to 1.5 km by body 1 while body 2 takes in half as much
    (alpha 1.5): theta_1 follows the design model within ``bound`` (measured 6.8e-4 and 1.3e-4 rad;
    at alpha 1, 5.4e-4), the unstretched length is the law's (1e-12 relative), and at the end each
    body has paid out its share: its node less its reel segment's half weighs m - rho share dl
    (1e-12 relative). Against alpha = 1 the beads move theta_1 as the design model does: the two
    models' changes differ by at most 2e-4 rad (measured 1.7e-4) of the 2.3e-3 the change reaches."""
    system = reeled(final_length, alpha=alpha)
    design = tc.simulate(system, DURATION, t_eval=TIMES, progress=False)
    run = simulate_beads(system, DURATION, 4, t_eval=TIMES)
    assert run.status == "completed"
    assert np.max(np.abs(run["theta_1"] - design["theta_1"])) < bound
    np.testing.assert_allclose(run.lengths[:, 0], system.tethers[0].profile.evaluate(TIMES, 1000.0)[0], rtol=1e-12)
    chain = ReeledChain(system, (4,))
    chain.update(3000.0, np.zeros(6 * chain.n_nodes), np.zeros(0))
    masses, _ = chain.configuration()
    paid = (final_length - 1000.0) * 5e-3
    for reel, body, share in zip(chain.reels, system.bodies, (alpha, 1.0 - alpha), strict=True):
        own = masses[reel.deployer] - 0.5 * 5e-3 * reel.reel_length
        assert abs(own - (body.mass - share * paid)) < 1e-12 * body.mass
    if alpha == 0.5:
        whole = reeled(final_length)
        change = run["theta_1"] - simulate_beads(whole, DURATION, 4, t_eval=TIMES)["theta_1"]
        expected = design["theta_1"] - tc.simulate(whole, DURATION, t_eval=TIMES, progress=False)["theta_1"]
        assert np.abs(change - expected).max() < 2e-4


def test_the_lumped_angular_momentum_converges_at_first_order_in_the_beads():
    """Paying out, the mass in transit is lumped at the reel segment's ends, so the chain's angular
    momentum about the Earth's centre (conserved by the physics: central gravity, internal reel
    forces) drifts by O(1/K) of the reel segment's share: over the 3000 s deployment 3.7e-8, 2.1e-8
    relative at K = 4, 8 (1.1e-8 at 16). Bound: each doubling of K at least 1.5x less (measured 1.74),
    and below 5e-8."""
    system = reeled(3000.0)
    drifts = []
    for beads in (4, 8):
        momentum = simulate_beads(system, DURATION, beads, t_eval=TIMES)["angular_momentum_z"]
        drifts.append((momentum.max() - momentum.min()) / abs(momentum[0]))
    assert drifts[0] < 5e-8 and drifts[0] / drifts[1] > 1.5


@pytest.mark.parametrize(
    ("changes", "options", "field"),
    [
        ({"alpha": 0.5, "length_control": "tension", "profile": None}, {}, "tethers[1].alpha"),
        ({"alpha": 3.0}, {}, "tethers[1].profile"),  # its part at body 2 would reel in 4 km of its 600 m
        ({"profile": PaperEq32(final_length=200.0, duration=3000.0)}, {}, "tethers[1].profile"),
        ({}, {"method": "rk4"}, "method"),
        ({}, {"method": "verlet"}, "method"),  # the system's damping ratio, below: Verlet is for undamped chains
    ],
)
def test_what_the_reel_cannot_do_is_refused_naming_it(changes, options, field):
    system = reeled(3000.0)
    system = dataclasses.replace(system, tethers=(dataclasses.replace(system.tethers[0], **changes),))
    if options.get("method") == "verlet":
        system = dataclasses.replace(system, structural_damping_ratio=0.01)
    with pytest.raises(InputError) as error:
        simulate_beads(system, 100.0, 4, **options)
    assert error.value.field == field


@pytest.mark.parametrize(("name", "bounds"), [("thrust_2_y", (1e-3, 1e-12)), ("thrust_2_z", (1e-3, 5e-4))])
def test_thrust_during_a_deployment_moves_both_models_alike(name, bounds):
    """0.5 N on body 2 throughout the 3 km deployment moves theta_1 by 0.34 rad (along track) or
    phi_1 by 0.31 rad (orbit normal) from the unthrusted run; the beads (K = 4) follow the design
    model within 1e-3 rad in theta_1 (measured 3.3e-4 and 5.5e-4) and 5e-4 in phi_1 (0 and 1.9e-4)."""
    system = reeled(3000.0)
    design = tc.simulate(system, DURATION, inputs={name: 0.5}, t_eval=TIMES, progress=False)
    beads = tc.simulate(system, DURATION, inputs={name: 0.5}, t_eval=TIMES, truth="beads", beads=4)
    moved = "theta_1" if name.endswith("y") else "phi_1"
    assert np.max(np.abs(design[moved] - tc.simulate(system, DURATION, t_eval=TIMES, progress=False)[moved])) > 0.3
    for column, bound in zip(("theta_1", "phi_1"), bounds, strict=True):
        assert np.max(np.abs(beads[column] - design[column])) < bound, column
    assert np.all(beads.inputs[:, beads.input_names.index(name)] == 0.5)


def test_a_reel_on_a_tension_input_holds_its_segment_at_it():
    """The retrieval system's reel (20 km, tension_1 held at the equilibrium's 44.94 N) over 600 s
    from theta_1 = 0.02: the reel segment's tension is the input at every output to 1e-9 relative
    (the massless reel pays out what holds it there). The design model's input is the generalised
    force on its length, 3.5 % above its own tension at the reel (43.40 N), so the bead reel pulls
    harder: it reels in 155 m against the design model's 116 m."""
    system = tc.presets.retrieval_two_body()
    times = np.linspace(0.0, 600.0, 61)
    design = tc.simulate(system, 600.0, initial={"theta_1": 0.02}, t_eval=times, progress=False)
    beads = simulate_beads(system, 600.0, 4, initial={"theta_1": 0.02}, t_eval=times)
    held = design.inputs[0, design.input_names.index("tension_1")]
    np.testing.assert_allclose(beads.tension[:, 0, 0], held, rtol=1e-9)
    assert 0.03 < (held - design.tension[0, 0, 0]) / held < 0.04
    assert beads.lengths[-1, 0] < design.lengths[-1, 0] < 20000.0


def test_an_lqr_on_the_reel_tension_runs_on_the_beads_alike():
    """The sampled LQR on tension_1, thrust_2_y and thrust_2_z (T = 10 s) of the retrieval system,
    designed on the design model, from theta_1 = 0.05, phi_1 = 0.02 over 3000 s: on 2 beads with the
    tension reel theta_1 follows the design loop within 2e-4 rad (measured 6.7e-5) and phi_1 within
    1e-4 (measured 3.3e-5), both end near 1.5e-3 and 1.3e-3 rad, and the length is held within 0.1 m
    of 20 km (measured 0.010 m). The commanded tension differs by the 3.5 % above (44.9 N at the end
    on the beads, 45.0 N in the design model)."""
    system = tc.presets.retrieval_two_body()
    lqr = tc.controllers.lqr(tc.linearize(system), ["tension_1", "thrust_2_y", "thrust_2_z"], sample_time=10.0)
    times = np.linspace(0.0, 3000.0, 61)
    start = {"theta_1": 0.05, "phi_1": 0.02}
    design = tc.simulate(system, 3000.0, initial=start, controller=lqr, t_eval=times, progress=False)
    beads = tc.simulate(system, 3000.0, initial=start, controller=lqr, t_eval=times, truth="beads", beads=2)
    assert np.max(np.abs(beads["theta_1"] - design["theta_1"])) < 2e-4
    assert np.max(np.abs(beads["phi_1"] - design["phi_1"])) < 1e-4
    assert abs(beads["theta_1"][-1]) < 0.05 * 0.05
    assert abs(beads.lengths[-1, 0] - 20000.0) < 0.1


def test_the_sensors_of_a_reeled_chain_read_its_reels():
    """On the retrieval system's beads at the start (K = 4, the reel holding the equilibrium's input):
    ``reel_length_1`` reads the chain's unstretched length, ``tension_1_lower`` the reel's input
    (its segment is held there), ``los_theta_1`` the design model's value at the same state (the
    chord's angle, to 1e-12 rad), and ``reel_rate_1`` the reel segment's payout rate (0 at rest, to
    1e-9 m/s)."""
    from tethercontrol.analysis.sensors import output_model
    from tethercontrol.truth.reeled_plant import ReeledPlant
    from tethercontrol.truth.sensing import bead_outputs

    system = tc.presets.retrieval_two_body()
    model = tc.Model(system)
    plant = ReeledPlant(model, 100.0, 4, {"theta_1": 0.02}, None, {})
    names = ("reel_length_1", "tension_1_lower", "los_theta_1", "reel_rate_1")
    sensors = [tc.Sensor(name) for name in names]
    u = plant.setup.inputs
    y = bead_outputs(plant.reeled.as_chain(), sensors, 0.0, reeled=plant)(plant.x, u, 0.0)
    design = np.array(output_model(model, sensors)(plant.setup.x0, u, 0.0, 0.0)[0]).ravel()
    assert y[0] == pytest.approx(plant.reeled.reels[0].current, rel=1e-15)
    assert y[1] == pytest.approx(u[model.input_names.index("tension_1")], rel=1e-12)
    assert abs(y[2] - design[2]) < 1e-12
    assert abs(y[3]) < 1e-9


def test_an_output_feedback_lqr_on_the_reel_runs_on_the_beads():
    """The sampled LQR on tension_1, thrust_2_y and thrust_2_z (T = 10 s, tension weight 100 1/N^2)
    behind ``with_estimator`` (lines of sight 1e-4 rad, reel length 1 mm, range z 5 cm; seed 2), from
    theta_1 = 0.05, phi_1 = 0.02, over 6000 s on 2 beads: the loop completes, theta_1 stays within
    1e-2 rad over the last 3000 s (measured 5.3e-3 to 7.6e-3, where the design loop settles to
    1.3e-4) and the filter's error after 1000 s stays below 3e-3 rad (measured 1.7e-3) and 1e-2 m of
    length (measured 3.2e-3). The offset is the reel's: the bead reel holds the commanded tension at
    its exit, 1.53 N (3.5 %) above what holds the tether there (docs/truth-model.md, Reeling), and a
    proportional loop answers a constant force error with a constant state error. With the default
    tension weight (a 49 1/s reel pole) the same filter's loop diverges against the ideal reel: the
    run stops within 400 s (measured at 280 s), where the beads can no longer be fitted by the
    design model's shapes, while the design loop settles."""
    system = tc.presets.retrieval_two_body()
    lin = tc.linearize(system)
    lqr = tc.controllers.lqr(lin, ["tension_1", "thrust_2_y", "thrust_2_z"], sample_time=10.0, weights={"tension_1": 100.0})
    sensors = [tc.Sensor("los_theta_1", noise=1e-4), tc.Sensor("los_phi_1", noise=1e-4),
               tc.Sensor("reel_length_1", noise=1e-3), tc.Sensor("position_2_z", noise=0.05)]  # fmt: skip
    law = tc.controllers.with_estimator(lqr, lin, sensors)
    times = np.linspace(0.0, 6000.0, 121)
    beads = tc.simulate(system, 6000.0, initial={"theta_1": 0.05, "phi_1": 0.02}, controller=law, t_eval=times,
                        truth="beads", beads=2, seed=2)  # fmt: skip
    assert beads.status == "completed"
    assert np.max(np.abs(beads["theta_1"][times >= 3000.0])) < 1e-2
    late = times > 1000.0
    assert np.max(np.abs(beads["estimation_error_theta_1"][late])) < 3e-3
    assert np.max(np.abs(beads["estimation_error_length_1"][late])) < 1e-2
    fast = tc.controllers.with_estimator(
        tc.controllers.lqr(lin, ["tension_1", "thrust_2_y", "thrust_2_z"], sample_time=10.0), lin, sensors
    )
    with pytest.raises(tc.SimulationError, match=r"at t = \d+ s the design model's state of the beads"):
        tc.simulate(system, 400.0, initial={"theta_1": 0.05, "phi_1": 0.02}, controller=fast, t_eval=np.linspace(0.0, 400.0, 41),
                    truth="beads", beads=2, seed=2)  # fmt: skip


class ReelSchedule(tc.SampledController):
    """Reel tension and along-track thrust commands that depend on time alone (so that both models'
    actuators receive the same ones)."""

    input_names = ("tension_1", "thrust_2_y")
    sample_time = 10.0

    def compute(self, t, x):
        return np.array([44.94 + 2.0 * np.sin(2.0 * np.pi * t / 300.0), 0.2 * np.cos(t / 50.0)])


REEL_ACTUATORS = (tc.Actuator("tension_1", 0.5, rate_limit=0.02), tc.Actuator("thrust_2_y", 0.2, latency=5.0))
SECOND_ORDER_REEL = (
    tc.Actuator("tension_1", 0.5, rate_limit=0.02, acceleration_limit=2e-3),
    tc.Actuator("thrust_2_y", 0.2, acceleration_limit=1e-3, latency=5.0),
)


@pytest.mark.parametrize(
    "actuators, rtol, agreement", [(REEL_ACTUATORS, 1e-8, 1e-6), (SECOND_ORDER_REEL, 1e-10, 2e-8)], ids=["lags", "second_order"]
)
def test_actuators_on_a_reeled_chain_give_the_forces_the_design_model_integrates(actuators, rtol, agreement):
    """The retrieval system's reel behind a 0.5 rad/s lag limited to 0.02 N/s and thrust_2_y behind a
    5 s late 0.2 rad/s lag, a 600 s command schedule, outputs every 5 s (K = 2): the commands each
    actuator receives are the same to the bit, the forces equal the design simulator's integrated
    actuator states to 1e-6 N (measured 3.7e-7 N for the reel, 3.7e-8 N for the thruster), and the
    bead reel holds its segment at the lagged force to 1e-9 relative (measured 2.6e-12), up to
    1.56 N from the command: the reel follows the actuator, not the command. The same through
    second-order elements (acceleration limits 2e-3 and 1e-3 N/s^2, which change the forces by up to
    0.24 and 0.12 N against the lags), the design model at rtol 1e-10: forces within 2e-8 N (measured
    4.3e-9 and 2.1e-9; at rtol 1e-8, 2.2e-7 and 1.9e-6, the design run's error)."""
    system = tc.presets.retrieval_two_body()
    times = np.linspace(0.0, 600.0, 121)
    options = {"initial": {"theta_1": 0.02}, "controller": ReelSchedule(), "t_eval": times, "actuators": actuators}
    design = tc.simulate(system, 600.0, progress=False, rtol=rtol, atol=rtol, **options)
    beads = tc.simulate(system, 600.0, truth="beads", beads=2, **options)
    for actuator in actuators:
        name, k = actuator.input, design.input_names.index(actuator.input)
        np.testing.assert_array_equal(beads[f"command_{name}"], design[f"command_{name}"])
        assert np.max(np.abs(beads.inputs[:, k] - design.inputs[:, k])) < agreement, name
    k = beads.input_names.index("tension_1")
    assert np.max(np.abs(beads["command_tension_1"] - beads.inputs[:, k])) > 1.0  # the rate limit holds it back
    np.testing.assert_allclose(beads.tension[:, 0, 0], beads.inputs[:, k], rtol=1e-9)


def test_a_payout_that_goes_slack_in_the_design_model_runs_through_on_the_beads():
    """Paying out 300 m in 100 s (Eq. 32) outruns what the gravity gradient separates the bodies by:
    the design model's tether goes slack at 5.5 s and its run stops there (status "slack"). On 8
    beads the run goes on through the slack phase: the segments go slack and taut again (measured
    317 retightenings over 2000 s, undamped, 179 of them between two outputs 5 s apart at which the
    segment is taut: the Verlet loop's watch), each snap's peak far above the 1.59 N static tension.
    Every recorded phase is a segment in the chain at the time, slack at its ``slack_at`` sample (or
    taut there, a phase between two outputs) and taut at its ``taut_at`` (segments on the reel are
    neither)."""
    base = tc.chain([5000.0, 500.0], [1000.0], 5e-3, 5e3, ORBIT)
    profile = PaperEq32(final_length=1300.0, duration=100.0)
    system = dataclasses.replace(
        base, tethers=(dataclasses.replace(base.tethers[0], length_control="prescribed", profile=profile),)
    )
    times = np.linspace(0.0, 2000.0, 401)
    with pytest.warns(RuntimeWarning, match="slack"):
        design = tc.simulate(system, 2000.0, t_eval=times, progress=False)
    assert design.status == "slack" and design.t[-1] < 10.0
    beads = simulate_beads(system, 2000.0, 8, t_eval=times)
    assert beads.status == "completed"
    static = design.tension[0, 0, 0]
    assert len(beads.snap_loads) > 10
    assert max(snap["peak_tension"] for snap in beads.snap_loads) > 10.0 * static
    chain = beads.chain
    between = [snap for snap in beads.snap_loads if snap.get("between_outputs")]
    for snap in beads.snap_loads:
        m = int(chain.tether_segments(snap["tether"] - 1)[snap["segment"] - 1])
        seen = beads.segment_tension[list(beads.t).index(snap["slack_at"]), m]
        assert seen > 0.0 if snap in between else seen == 0.0  # a phase between two taut outputs, or seen
        assert beads.segment_tension[list(beads.t).index(snap["taut_at"]), m] > 0.0
    assert between and any("taut again" in text for _, text in beads.events)


def test_the_slack_message_of_a_reeled_system_points_to_the_beads(tmp_path, capsys):
    """``tethercontrol simulate`` of that payout exits 3 and names the command that runs it on the
    beads (a reeled system has no cross-check), which goes through to the end."""
    from tethercontrol import cli

    path = tmp_path / "payout.toml"
    path.write_text(
        'name = "payout"\n[orbit]\nradius = 7.0e6\n[[bodies]]\nmass = 5000.0\n[[bodies]]\nmass = 500.0\n'
        '[[tethers]]\nlength = 1000.0\ndensity = 5e-3\naxial_stiffness = 5e3\nlength_control = "prescribed"\n'
        '[tethers.profile]\nkind = "paper-eq32"\nfinal_length = 1300.0\nduration = 100.0\n'
    )
    assert cli.main(["simulate", str(path), "--duration", "300", "--no-progress"]) == cli.EXIT_SLACK
    hint = capsys.readouterr().err.split("tethercontrol simulate ")[1].split()
    assert hint[:2] == [str(path), "--beads"] and hint[3:5] == ["--duration", "300"]
    assert cli.main(["simulate", *hint[:5], "--no-progress"]) == 0
    assert "snap load" in capsys.readouterr().out


@pytest.mark.slow  # about 40 s from an empty cache: CVODES BDF and the reeled chain's sparse Jacobian compiled
def test_a_damped_deployment_runs_by_bdf_and_follows_the_design_model():
    """The 3 km deployment with 1 % structural damping (Kelvin-Voigt, c from the design model's first
    longitudinal mode; the reel segment's strain rate leaves out the payout itself) runs by CVODES
    BDF on 2 beads: theta_1 follows the damped design model within 1e-3 rad (measured 6.1e-4) and
    the stretch within 2 cm (measured 1.1 cm). The damping moves the beads' stretch by 5.9 mm from the
    undamped beads' (bound > 2 mm; the design model's own: 4.9 mm)."""
    system = dataclasses.replace(reeled(3000.0), structural_damping_ratio=0.01)
    design = tc.simulate(system, DURATION, t_eval=TIMES, progress=False)
    damped = simulate_beads(system, DURATION, 2, t_eval=TIMES)
    undamped = simulate_beads(system, DURATION, 2, t_eval=TIMES, damped=False)
    assert damped.status == "completed"
    assert np.max(np.abs(damped["theta_1"] - design["theta_1"])) < 1e-3
    assert np.max(np.abs(damped.stretch - design.stretch)) < 0.02
    assert np.max(np.abs(damped.stretch - undamped.stretch)) > 2e-3


@pytest.mark.slow  # about 35 s: TECS's design model in a 1 Hz loop and 6 beads on three reels
def test_tecs_on_three_tension_reels_runs_on_the_beads_alike():
    """TECS with every tether on a reel at its lower body (``tecs_reeled``), the sampled LQR on the
    three reel tensions (weight 100 1/N^2) and both end platforms' thrusters (T = 1 s), every libration
    from 0.02 rad, 600 s on 2 beads per tether: the in-plane librations follow the design loop within
    1e-3 rad (measured 2.0e-5, 5.0e-4 and 4.5e-4 for theta_1..3), phi_2 within 1e-4 (1.2e-5), and the
    three lengths end within 5 m of the design loop's (measured 0.42, 1.08 and 1.84 m of 10.5, 1 and
    9 km: the reels hold their exit tensions, docs/truth-model.md)."""
    system = tc.presets.tecs_reeled(initial=None)
    lin = tc.linearize(system)
    tensions = [name for name in lin.input_names if name.startswith("tension_")]
    thrusters = [f"thrust_{i}_{axis}" for i in (1, 4) for axis in "xyz"]
    lqr = tc.controllers.lqr(lin, tensions + thrusters, sample_time=1.0, weights=dict.fromkeys(tensions, 100.0))
    start = {f"{kind}_{j}": 0.02 for j in (1, 2, 3) for kind in ("theta", "phi")}
    times = np.linspace(0.0, 600.0, 61)
    design = tc.simulate(system, 600.0, initial=start, controller=lqr, t_eval=times, progress=False)
    beads = tc.simulate(system, 600.0, initial=start, controller=lqr, t_eval=times, truth="beads", beads=2)
    assert beads.status == "completed"
    for j in (1, 2, 3):
        assert np.max(np.abs(beads[f"theta_{j}"] - design[f"theta_{j}"])) < 1e-3
    assert np.max(np.abs(beads["phi_2"] - design["phi_2"])) < 1e-4
    assert np.max(np.abs(beads.lengths[-1] - design.lengths[-1])) < 5.0


def test_drag_during_a_deployment_acts_on_both_models_alike():
    """The 3 km deployment with 20 m^2 of drag (C_D 2.2) on the upper body in still air of
    2.2e-10 kg/m^3 at the orbit's altitude (scale height 60 km): the drag moves theta_1 by 0.191 rad
    in both models (the design model's generalised force on its prescribed orbit, the beads' on
    their own), the two effects equal within 3e-3 rad (measured 5.9e-4, 0.3 %) on 4 beads."""
    plain = reeled(3000.0)
    air = tc.Atmosphere(density=2.2e-10, altitude=plain.orbit.radius - plain.orbit.surface, scale_height=60e3, rotating=False)
    upper = dataclasses.replace(plain.bodies[1], drag_area=20.0)
    dragged = dataclasses.replace(plain, perturbations=tc.Perturbations(atmosphere=air), bodies=(plain.bodies[0], upper))
    effects = []
    for run in (
        lambda s: tc.simulate(s, DURATION, t_eval=TIMES, progress=False),
        lambda s: simulate_beads(s, DURATION, 4, t_eval=TIMES),
    ):
        effects.append(run(dragged)["theta_1"] - run(plain)["theta_1"])
    assert np.max(np.abs(effects[0])) > 0.15
    assert np.max(np.abs(effects[1] - effects[0])) < 3e-3


def test_the_forces_on_a_reeled_chain_add_up_with_its_stowed_beads():
    """At the start of the 3 km deployment (l' = 0), with 11 beads stowed on the deployer and a
    distributed load of q = (1, -2, 0.5) mN/m: summed over the nodes out of the reel, m a - m g is
    q times the active segments' length, to 1e-9 of it (measured 2.0e-12). The pulls are internal, the
    reel segment's on its stowed end included (it acts on the deployer), and the stowed segments
    carry no load."""
    from tethercontrol.truth.reeled_run import prepared_reels, reeled_parameters

    q = np.array([1e-3, -2e-3, 5e-4])
    system = reeled(3000.0)
    model = tc.Model(system)
    reeled_chain, x, setup = prepared_reels(model, 100.0, (4,), None, None, {"load": lambda r, v, t, tangent, tether: q})
    reel = reeled_chain.reels[0]
    assert reel.stowed == 11
    from tethercontrol.truth.reeling import reel_function

    key = tuple((r.deployer, r.profile, r.initial_length, r.density, r.stiffness) for r in reeled_chain.reels)
    owners = tuple(int(j) + 1 for j in reeled_chain.owner)
    body_nodes = tuple(int(k) for k in reeled_chain.body_nodes)
    function = reel_function(reeled_chain.n_nodes, body_nodes, key, False, 0, reeled_chain.load, owners)
    p = np.concatenate([reeled_parameters(reeled_chain), np.zeros(3 * system.n_bodies)])
    n = reeled_chain.n_nodes
    acceleration = np.array(function(0.0, x, [], p, [])[0]).ravel()[3 * n :].reshape(n, 3)
    r = x[: 3 * n].reshape(n, 3)
    gravity = -system.orbit.mu * r / np.linalg.norm(r, axis=1)[:, None] ** 3
    masses = reeled_chain.masses
    out = masses > 0.0
    total = np.sum(masses[out, None] * (acceleration[out] - gravity[out]), axis=0)
    active = reeled_chain.active_segments()
    length = np.sum(np.linalg.norm(r[1:] - r[:-1], axis=1)[active])
    assert np.max(np.abs(total - q * length)) < 1e-9 * np.max(np.abs(q * length))
