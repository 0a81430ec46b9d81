"""The unperturbed bead chain in hand-written C (tethercontrol.truth.chain_kernel) against CasADi's
code of the same equations (dynamics.chain_functions): the right-hand side, the segment tensions and
the energy at states with slack and taut segments, damping and a turning frame; and Verlet through
the kernel against Verlet through CasADi's code. Plants: the soft dumbbell of test_truth_verlet
(1000 kg and 500 kg on 2 km, EA 1 kN) and TECS."""

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.truth import bead_chain
from tethercontrol.truth.chain_kernel import chain_kernel
from tethercontrol.truth.dynamics import chain_functions
from tethercontrol.truth.explicit import verlet
from tethercontrol.truth.integration import chain_right_hand_side
from tethercontrol.truth.simulate import prepared_run

from .test_truth_verlet import soft_dumbbell


def _kernel(nodes: int):
    kernel = chain_kernel(nodes)
    if kernel is None:
        pytest.skip("no C compiler")
    return kernel


def _states(chain, rng, samples: int) -> np.ndarray:
    """Random states near the chain's straight rest along x at 7000 km: each node moved by up to 2 m
    (so that some of the short segments are slack, the others taut), velocities near the orbit's."""
    n = chain.n_nodes
    rest = chain.parameters()[6 + n + (n - 1) :]  # the segments' unstretched lengths
    r = np.zeros((samples, n, 3))
    r[:, :, 0] = 7000e3 + np.concatenate([[0.0], np.cumsum(rest)]) + rng.uniform(-2.0, 2.0, (samples, n))
    r[:, :, 1:] = rng.uniform(-2.0, 2.0, (samples, n, 2))
    v = rng.normal(0.0, 0.5, (samples, n, 3)) + np.array([0.0, 7546.0, 0.0])
    return np.hstack([r.reshape(samples, -1), v.reshape(samples, -1)])


def _relative(a, b) -> float:
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / np.abs(np.asarray(b)).max())


@pytest.mark.parametrize("system", [soft_dumbbell(), tc.presets.tecs()], ids=["dumbbell", "tecs"])
def test_the_kernel_is_the_chains_own_equations(system):
    """At 20 random states (damping coefficient 0.3 s, frame rate 1e-3 rad/s, an origin offset), with
    slack and taut segments among them, the kernel equals CasADi's code to round-off of another order
    of operations: the accelerations to 1.3e-14 (dumbbell) and 7.8e-15 (TECS) of their largest, the
    tensions to 1.3e-16, the energy to the bit (dumbbell); bound 1e-13 for each. The velocities
    are copied."""
    chain = bead_chain(system, 6)
    kernel = _kernel(chain.n_nodes)
    functions = chain_functions(chain.n_nodes)
    p = chain.parameters(damping=0.3, rate=1e-3, origin=(1.5, -2.0, 3.0))
    states = _states(chain, np.random.default_rng(7), 20)
    tension, energy = kernel.outputs(states, p)
    assert (tension == 0.0).any() and (tension > 0.0).any()
    expected_tension = np.array(functions["tension"].map(20)(states.T, p)).reshape(20, chain.n_segments)
    assert _relative(tension, expected_tension) < 1e-13
    assert _relative(energy, np.array(functions["energy"].map(20)(states.T, p)).ravel()) < 1e-13
    expected = np.array(functions["ode"].map(20)(0.0, states.T, [], p, [])[0]).T
    got = np.array([kernel.derivative(x, p) for x in states])
    n = 3 * chain.n_nodes
    assert _relative(got[:, :n], expected[:, :n]) == 0.0  # the velocities, copied
    assert _relative(got[:, n:], expected[:, n:]) < 1e-13


def test_verlet_through_the_kernel_follows_verlet_through_casadis_code():
    """600 s of the soft dumbbell from theta_1 = 0.1 rad with 4 beads, the same 7,600 steps through
    both right-hand sides: the positions agree to 4.4e-15 of their largest (3e-8 m at 7000 km; bound
    1e-13) and the velocities to 1.4e-11 (1e-7 m/s; bound 1e-10). Round-off of the positions (1e-9 m
    at 7000 km) reaches the 0.4 kg beads through their 2.5 N/m segments at every step, in another
    order of operations in each code; the velocities, of which the beads' relative motion is a
    small part, carry it most."""
    start = prepared_run(soft_dumbbell(), 600.0, 4, {"theta_1": 0.1}, None, np.linspace(0.0, 600.0, 7))
    rhs = chain_right_hand_side(start.chain)
    assert rhs.plain
    p, rate = start.chain.parameters(), start.chain.highest_axial_rate()
    kernel = _kernel(start.chain.n_nodes)
    through_casadi, reached = verlet(rhs.name, rhs.key, rhs.build, start.x, p, start.outputs, rate)
    through_kernel, reached_kernel = verlet(rhs.name, rhs.key, rhs.build, start.x, p, start.outputs, rate, loop=kernel.loop)
    assert reached == reached_kernel == 6
    half = through_kernel.shape[1] // 2
    assert _relative(through_kernel[:, :half], through_casadi[:, :half]) < 1e-13  # positions
    assert _relative(through_kernel[:, half:], through_casadi[:, half:]) < 1e-10  # velocities


def test_a_kernel_that_does_not_compile_leaves_casadis_code(monkeypatch):
    """Where the kernel's C does not compile, a run says so (RuntimeWarning) and integrates through
    CasADi's code: the same steps, so the librations equal the kernel's run to round-off (measured
    1.2e-11 rad over 600 s; bound 1e-9)."""
    from tethercontrol.truth import chain_kernel as kernel_module
    from tethercontrol.truth import simulate_beads

    def fails(*args, **kwargs):
        raise RuntimeError("compiling tc_chain failed: no ifunc")

    times = np.linspace(0.0, 600.0, 61)
    with_kernel = simulate_beads(soft_dumbbell(), 600.0, beads=4, initial={"theta_1": 0.1}, t_eval=times)
    monkeypatch.setattr(kernel_module, "_KERNELS", {})
    monkeypatch.setattr(kernel_module, "compiled_source", fails)
    with pytest.warns(RuntimeWarning, match="did not compile"):
        without = simulate_beads(soft_dumbbell(), 600.0, beads=4, initial={"theta_1": 0.1}, t_eval=times)
    assert without.status == with_kernel.status == "completed"
    assert np.abs(without["theta_1"] - with_kernel["theta_1"]).max() < 1e-9
