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
from tethercontrol.truth.reeled_run import ReeledChain, _reconfigure

ORBIT = tc.Orbit(radius=7000e3)
DURATION = 3500.0
TIMES = np.linspace(0.0, DURATION, 251)


def reeled(final_length: float, deployer: str = "lower") -> tc.TetheredSystem:
    """5000 kg and 500 kg on 1 km of 5 g/m tether, EA 5 kN, paid out (or in) to ``final_length`` by
    Eq. (32) in 3000 s."""
    base = tc.chain([5000.0, 500.0], [1000.0], 5e-3, 5e3, ORBIT)
    profile = PaperEq32(final_length=final_length, duration=3000.0)
    tether = dataclasses.replace(base.tethers[0], length_control="prescribed", profile=profile, deployer=deployer)
    return dataclasses.replace(base, tethers=(tether,))


def _momentum(chain: ReeledChain, x: np.ndarray, t: float) -> tuple[float, np.ndarray]:
    masses, _ = chain.configuration(t)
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
    t = next(float(s) for s in times if not 0.5 * reel.piece <= reel.reel_length(s) <= 2.0 * reel.piece)
    out = reel.out
    mass_before, momentum_before = _momentum(chain, x, t)
    assert _reconfigure(chain, x, t)
    mass_after, momentum_after = _momentum(chain, x, t)
    assert reel.out == out + (1 if final_length > 1000.0 else -1)
    assert abs(mass_before - total) < 1e-12 * total and abs(mass_after - total) < 1e-12 * total
    assert np.max(np.abs(momentum_after - momentum_before)) < 1e-12 * np.max(np.abs(momentum_before))


@pytest.mark.parametrize(("final_length", "deployer", "beads", "bound"), [
    (3000.0, "lower", 4, 1e-3), (3000.0, "upper", 8, 1e-3), (600.0, "lower", 4, 2e-4),
])  # fmt: skip
def test_a_reeled_tether_on_beads_follows_the_design_model(final_length, deployer, beads, bound):
    """Eq. (32) from 1 km to 3 km (paid out by either body) and to 600 m (reeled in) in 3000 s, then
    500 s more, from the stationkeeping equilibrium: the Coriolis force swings theta_1 to 0.545 /
    0.542 / 0.503 rad, and the beads follow the design model within ``bound`` (measured 5.4e-4 rad
    at K = 4 paid out by body 1, 6.6e-4 at K = 8 by body 2, 7.7e-5 at K = 4 reeled in; 5.1e-4 and
    5.8e-4 at K = 16, docs/truth-model.md). The unstretched length is the law's at every output, and
    the beads paid out end at 13 (from 4: 3000 m = 13 L0 + 2 L0) and 2 (600 m = 2 L0 + 1 L0)."""
    system = reeled(final_length, deployer)
    design = tc.simulate(system, DURATION, t_eval=TIMES, progress=False)
    run = simulate_beads(system, DURATION, beads, t_eval=TIMES)
    assert run.status == "completed"
    assert np.max(np.abs(design["theta_1"])) > 0.5
    assert np.max(np.abs(run["theta_1"] - design["theta_1"])) < bound
    law = system.tethers[0].profile.evaluate(TIMES, 1000.0)[0]
    np.testing.assert_allclose(run.lengths[:, 0], law, rtol=1e-12)
    if beads == 4:
        assert run["beads_out_1"][-1] == (13 if final_length > 1000.0 else 2)
    assert np.all(run.tension >= 0.0)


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
        ({"length_control": "tension", "profile": None}, {}, "tethers[1].length_control"),
        ({"alpha": 0.5}, {}, "tethers[1].alpha"),
        ({"profile": PaperEq32(final_length=200.0, duration=3000.0)}, {}, "tethers[1].profile"),
        ({}, {"method": "adams"}, "method"),
        ({}, {"rtol": 1e-9}, "rtol"),
        ({}, {}, "damped"),  # the system's damping ratio, below
    ],
)
def test_what_the_reel_cannot_do_is_refused_naming_it(changes, options, field):
    system = reeled(3000.0)
    system = dataclasses.replace(system, tethers=(dataclasses.replace(system.tethers[0], **changes),))
    if field == "damped":
        system = dataclasses.replace(system, structural_damping_ratio=0.01)
    with pytest.raises(InputError) as error:
        simulate_beads(system, 100.0, 4, **options)
    assert error.value.field == field


def test_a_controller_on_a_reeled_chain_is_refused_naming_the_reel():
    system = reeled(3000.0)
    with pytest.raises(InputError) as error:
        tc.simulate(system, 100.0, inputs={"thrust_2_y": 0.1}, truth="beads", beads=2)
    assert error.value.field == "tethers[1].length_control"
