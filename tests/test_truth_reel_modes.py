"""The bead truth model's equilibrium and modes with tension reels (tethercontrol.truth.reel_linearisation):
the reeled chain's right-hand side in the turning frame, Hill's roots of a reel at constant tension,
the design model's length and libration modes, and the nonlinear reeled chain along its unstable
mode (with the kink of the mass in transit at rest). Tolerances stated next to the measured values."""

import dataclasses

import numpy as np
import pytest
import scipy.linalg

import tethercontrol as tc
from tethercontrol.errors import InputError
from tethercontrol.system.orbit import Orbit
from tethercontrol.truth import bead_equilibrium, bead_modes
from tethercontrol.truth.crosscheck import crosscheck
from tethercontrol.truth.modes import bead_state_matrix
from tethercontrol.truth.reel_linearisation import locked_nodes
from tethercontrol.truth.reeled_chain import ReeledChain
from tethercontrol.truth.reeled_run import ReeledRecord, advance, reel_key
from tethercontrol.truth.reeling import reel_function, reel_parameters
from tethercontrol.truth.result import integration_options

Z = np.array([0.0, 0.0, 1.0])


def light_retrieval(radius: float) -> tc.TetheredSystem:
    """The retrieval system (1e5 kg and 500 kg, 20 km on a tension reel at the station) with a tether
    of 2 g (1e-7 kg/m, a massless tether's limit) on a circular orbit of ``radius`` [m]."""
    base = tc.presets.retrieval_two_body()
    tether = dataclasses.replace(base.tethers[0], density=1e-7)
    return dataclasses.replace(base, tethers=(tether,), orbit=Orbit(radius=radius))


def reeled_derivative(reeled: ReeledChain, x: np.ndarray, rate: float, origin, thrust, tensions) -> np.ndarray:
    """[v; a] of the reeled chain's right-hand side in a frame turning at ``rate`` about z with the
    Earth's centre at -``origin``."""
    chain = reeled.current_chain()
    p = np.concatenate(
        [chain.parameters(0.0, rate, origin), reel_parameters(reeled.reels, reeled.n_nodes, reeled.n_segments), thrust, tensions]
    )
    return np.array(reel_function(reeled.n_nodes, *reel_key(reeled))(0.0, x, [], p, [])[0]).ravel()


def test_the_turning_frame_right_hand_side_is_the_inertial_one_seen_turning():
    """At a state near the retrieval system's equilibrium with random velocities (the reel paying out
    at 0.2 m/s at one, reeling in at the other) and random thrust, the reeled chain's accelerations
    in the frame turning at w equal the inertial ones less 2 w x v and w x (w x r), to 1e-8 m/s^2
    (measured 1.5e-9: the inertial chords are differences of Earth-centred positions, eps R = 1.5e-9 m,
    which EA / (L0 m) = 2e-3 1/s^2 turns into that). Leaving the turning frame out of the mass in
    transit would err by rho lambda' / 2 |w x (r_D - r_1)| / m_1 = 1.2e-4 m/s^2 on the first bead."""
    system = tc.presets.retrieval_two_body()
    eq = bead_equilibrium(system, 3)
    reeled = ReeledChain(system, eq.chain.beads)
    n, w, origin = reeled.n_nodes, eq.rate, eq.origin
    rng = np.random.default_rng(7)
    thrust, tensions = rng.normal(0.0, 0.5, 3 * system.n_bodies), [eq.reel_tensions[0]]
    for sign in (1.0, -1.0):
        r = eq.positions[locked_nodes(reeled, eq.chain)] + rng.normal(0.0, 1.0, (n, 3))
        v = rng.normal(0.0, 0.05, (n, 3))
        reel = reeled.reels[0]
        v[reel.first] += sign * 0.2 * (r[reel.first] - r[reel.deployer]) / np.linalg.norm(r[reel.first] - r[reel.deployer])
        stowed = list(reel.nodes[: reel.stowed])
        r[stowed], v[stowed] = r[reel.deployer], v[reel.deployer]  # stowed beads sit on their deployer
        turning = reeled_derivative(reeled, np.concatenate([r.ravel(), v.ravel()]), w, origin, thrust, tensions)
        absolute = r + origin
        inertial_v = v + w * np.cross(Z, absolute)
        inertial = reeled_derivative(
            reeled, np.concatenate([absolute.ravel(), inertial_v.ravel()]), 0.0, np.zeros(3), thrust, tensions
        )
        a = inertial[3 * n :].reshape(n, 3)
        seen = a - 2.0 * w * np.cross(Z, v) - w * np.cross(Z, w * np.cross(Z, absolute))
        assert np.abs(turning[3 * n :].reshape(n, 3) - seen).max() < 1e-8


def test_a_light_tether_on_a_reel_has_hills_roots():
    """A massless tether on a reel at constant tension, in Hill's equations: (s^2 - 3)(s^2 + 3) +
    4 s^2 = 0 in units of the orbital rate (the length and the in-plane libration coupled by
    Coriolis), s = +-1.26712 and +-2.36761 i, and the out-of-plane libration 2. The beads carry exact
    gravity's octupole term, of order l/R (-5.9e-3 on the real root at 6657 km): removed by
    Richardson in 1/R from radii 4 and 16 times that, they agree with the roots to 5e-5 (measured
    1.0e-5, 1e-6 and 1.5e-6; the light tether makes K immaterial, K = 4)."""
    roots = np.sqrt(np.roots([1.0, 4.0, -9.0]).astype(complex))
    growth, swing = float(roots.real.max()), float(np.abs(roots.imag).max())
    found = []
    for scale in (4.0, 16.0):
        table, _ = bead_modes(bead_equilibrium(light_retrieval(scale * 6657.0e3), 4))
        length = max(m.eigenvalue.real for m in table if m.kind == "length")
        in_plane = next(m.frequency_ratio for m in table if m.kind == "in-plane libration")
        out_of_plane = next(m.frequency_ratio for m in table if m.kind == "out-of-plane libration")
        found.append(np.array([length, in_plane, out_of_plane]))
    limit = (16.0 * found[1] - 4.0 * found[0]) / 12.0
    assert np.abs(limit / np.array([growth, swing, 2.0]) - 1.0).max() < 5e-5


@pytest.fixture(scope="module")
def tecs_reeled_check():
    return crosscheck(tc.presets.tecs_reeled(initial=None), (8,))


def test_tecs_on_its_reels_has_the_design_models_length_and_libration_modes(tecs_reeled_check):
    """TECS with its three tethers on tension reels: three statically unstable length modes (+-lambda,
    1.265, 1.281 and 1.688 Omega) in both models, the beads' (K = 8) within 1.5e-3 of the design
    model's (measured 1.3e-3, 6.6e-4, 4.9e-4) and the librations within 8e-4 (measured at most
    6.5e-4, the 8.4 Omega pair's octupole, as for TECS at fixed lengths; the others 1.1e-4)."""
    pairs = tecs_reeled_check.pairs
    lengths = [p for p in pairs if p["kind"] == "length"]
    assert len(lengths) == 6 and all(p["real"] for p in lengths)
    assert sorted(p["design"] > 0 for p in lengths) == [False] * 3 + [True] * 3
    assert max(abs(p["difference"][0]) for p in lengths) < 1.5e-3
    librations = [p for p in pairs if "libration" in p["kind"]]
    assert len(librations) == 6
    assert max(abs(p["difference"][0]) for p in librations) < 8e-4


def growth_against_linearisation(beads: int, start: float, duration: float = 1500.0) -> float:
    """The retrieval system's beads started at their equilibrium plus ``start`` [m] along the fastest
    unstable mode of the linearisation and run by the reeled chain itself (CVODES Adams at rtol 1e-12,
    the reel holding its equilibrium tension and paying out or taking in): the mode's amplitude (the
    left eigenvector's projection, in the turning frame) after ``duration`` [s] over
    ``start`` exp(lambda t), less 1."""
    system = tc.presets.retrieval_two_body()
    eq = bead_equilibrium(system, beads)
    values, left, right = scipy.linalg.eig(bead_state_matrix(eq), left=True, right=True)
    k = int(np.argmax(values.real))
    n_locked = eq.chain.n_nodes
    mode, dual = right[:, k].real, left[:, k].real
    mode *= start / np.abs(mode[: 3 * n_locked]).max()
    reeled = ReeledChain(system, eq.chain.beads)
    reeled.integration = integration_options("adams", 1e-12, 1e-10, 0.0)
    node_of = locked_nodes(reeled, eq.chain)
    first = eq.state + mode
    r = first[: 3 * n_locked].reshape(-1, 3)[node_of] + eq.origin
    v = first[3 * n_locked :].reshape(-1, 3)[node_of] + eq.rate * np.cross(Z, r)
    x = np.concatenate([r.ravel(), v.ravel()])
    tensions = np.array([eq.reel_tensions[0]])
    reeled.update(0.0, x, tensions)
    end, message = advance(reeled, x, np.linspace(0.0, duration, 4), np.concatenate([np.zeros(6), tensions]),
                           lambda t: tensions, ReeledRecord(reeled, x, tensions), set())  # fmt: skip
    assert message == ""
    turn = eq.rate * duration
    back = np.array([[np.cos(turn), np.sin(turn), 0.0], [-np.sin(turn), np.cos(turn), 0.0], [0.0, 0.0, 1.0]])
    n = reeled.n_nodes
    r_end = end[: 3 * n].reshape(n, 3) @ back.T
    v_end = end[3 * n :].reshape(n, 3) @ back.T - eq.rate * np.cross(Z, r_end)
    own = [np.flatnonzero(node_of == node)[-1] for node in range(n_locked)]  # a locked node's reeled node
    state = np.concatenate([(r_end[own] - eq.origin).ravel(), v_end[own].ravel()])
    return float(dual @ (state - eq.state) / (dual @ mode) / np.exp(values[k].real * duration)) - 1.0


def test_the_reeled_chain_grows_along_its_unstable_mode_at_the_linearised_rate():
    """At rest the mass in transit changes course with the reel's direction: paid out it joins the
    first bead, reeled in the deployer, carrying w x (r_D - r_1) with it, so the right-hand side has a
    kink there and its derivative (CasADi's of fmax at 0) is the mean of the two sides. Run 1500 s
    (2.3 e-foldings) from +-1 m along the unstable mode, the retrieval system's beads (K = 2) grow
    1.9e-3 slower paying out and faster reeling in than exp(lambda t) (each within 2.5e-3), their
    mean within 2e-5 of it (measured 5.6e-6); the kink is the beads' own and closes with K: at K = 6
    within 6e-4 (measured 3.9e-4)."""
    out, back = growth_against_linearisation(2, 1.0), growth_against_linearisation(2, -1.0)
    assert -2.5e-3 < out < 0.0 < back < 2.5e-3
    assert abs(out + back) / 2.0 < 2e-5
    assert max(abs(growth_against_linearisation(6, side)) for side in (1.0, -1.0)) < 6e-4


def test_what_moves_the_chain_has_no_relative_equilibrium():
    """A length law, a crawler and a reel that the beads cannot hold are refused, naming the field."""
    with pytest.raises(InputError, match=r"tethers\[2\]\.profile"):
        bead_equilibrium(tc.presets.tecs_deployment(initial=None), 2)
    crawling = tc.crawling(tc.presets.tecs(initial=None), 3, driven=True)
    with pytest.raises(InputError, match=r"crawlers\[1\]\.body"):
        bead_equilibrium(crawling, 2)
    base = tc.presets.retrieval_two_body()
    halfway = dataclasses.replace(base, tethers=(dataclasses.replace(base.tethers[0], alpha=0.5),))
    with pytest.raises(InputError, match=r"tethers\[1\]\.alpha"):
        bead_equilibrium(halfway, 2)
