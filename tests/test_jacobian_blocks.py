"""IDAS's Jacobian blocks in the DAE's library (``jacF``, tethercontrol/sim/jacobian_blocks.py): the
blocks against central differences of the compiled DAE, with a continuous law and a rate-limited
actuator in it (so that d ode / d x is not the plain [[0, I], [0, 0]]), and a sampled loop run with
them against the same loop with CasADi's own Jacobian."""

import numpy as np
import pytest

import tethercontrol as tc
from tethercontrol.cases.circular import END_THRUSTERS
from tethercontrol.sim import integration
from tethercontrol.sim.integration import dae_function

NAMES_IN = ["t", "x", "z", "p", "u"]
NAMES_OUT = ["jac:ode:x", "jac:alg:x", "jac:ode:z", "jac:alg:z"]


@pytest.fixture(scope="module")
def tecs():
    model = tc.Model(tc.presets.tecs())
    return model, tc.linearize(model)


def test_the_blocks_are_the_derivatives_of_the_compiled_dae(tecs):
    """TECS under its continuous LQR on the end thrusters, a lag with a rate limit on thrust_1_y:
    each block at a perturbed state equals central differences of the compiled DAE's outputs (step
    1e-6 of each entry's scale): measured 1.9e-13 of the largest entry (the differences' own error);
    bound 1e-9."""
    model, lin = tecs
    controller = tc.controllers.lqr(lin, list(END_THRUSTERS))
    actuators = (tc.Actuator("thrust_1_y", 2.0, rate_limit=0.5),)
    dae = dae_function(model, controller, actuators)
    blocks = dae.compiled.factory("jacF", NAMES_IN, NAMES_OUT)
    rng = np.random.default_rng(0)
    x = np.concatenate([lin.state, [0.01]]) * (1.0 + 0.01 * rng.standard_normal(2 * model.n_q + 1))
    z = 1e-3 * rng.standard_normal(model.n_q)
    p = np.concatenate([[0.0], model.p, dae.parameters, dae.actuator_parameters])
    t, u = 100.0, lin.inputs

    def outputs(x, z):
        ode, alg, _, _ = dae.compiled(t, x, z, p, u)
        return np.concatenate([np.array(ode).ravel(), np.array(alg).ravel()])

    ode_x, alg_x, ode_z, alg_z = (np.array(block) for block in blocks(t, x, z, p, u))
    exact = np.block([[ode_x, ode_z], [alg_x, alg_z]])
    columns = []
    for k, value in enumerate(np.concatenate([x, z])):
        h = 1e-6 * max(1.0, abs(value))
        step = np.zeros(x.size + z.size)
        step[k] = h
        plus, minus = outputs(x + step[: x.size], z + step[x.size :]), outputs(x - step[: x.size], z - step[x.size :])
        columns.append((plus - minus) / (2.0 * h))
    differences = np.array(columns).T
    assert exact.shape == differences.shape
    assert np.abs(exact - differences).max() < 1e-9 * np.abs(exact).max()


def test_a_sampled_loop_runs_alike_with_casadis_own_jacobian(tecs, monkeypatch):
    """TECS under a sampled LQR at 1 Hz for 60 s from 0.02 rad: the run with the library's blocks and
    the run where CasADi builds its Jacobian from the forward derivative take the same steps and give
    the same states, bit for bit (measured: the same columns, summed alike)."""
    model, lin = tecs
    controller = tc.controllers.lqr(lin, list(END_THRUSTERS), sample_time=1.0)
    runs = []
    for blocks in (True, False):
        monkeypatch.setattr(integration, "JACOBIAN_BLOCKS", blocks)
        runs.append(tc.simulate(model, 60.0, {"theta_1": 0.02, "phi_1": 0.02}, controller=controller, progress=False))
    assert runs[0].stats["steps"] == runs[1].stats["steps"]
    np.testing.assert_array_equal(runs[0].state, runs[1].state)
